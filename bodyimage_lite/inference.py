"""Running a trained network: predicted images, predicted errors, masks, from raw joint angles."""
from __future__ import annotations

import numpy as np
import torch

from .config import ARM


def predict(model, motor_rad, batch_size: int = 500, device="cpu") -> tuple[np.ndarray, np.ndarray]:
    """Predicted image and error for motor states (N, 4) radians (paper order, checked against the ranges).

    Returns ``s_hat``, ``e_hat``: (N, h, w, 3) float32, s_hat clipped to [0, 1], e_hat >= 0.
    """
    m = ARM.check_motor(motor_rad)
    unit = torch.from_numpy(ARM.normalise(m))
    model.eval()
    s_out, e_out = [], []
    with torch.inference_mode():
        for i in range(0, len(unit), batch_size):
            s, e = model(unit[i:i + batch_size].to(device))
            s_out.append(s.float().clamp_(0, 1).permute(0, 2, 3, 1).cpu().numpy())
            e_out.append(e.float().permute(0, 2, 3, 1).cpu().numpy())
    return np.concatenate(s_out), np.concatenate(e_out)


def predict_error_map(model, motor_rad, **kw) -> np.ndarray:
    """Only the predicted error, (N, h, w, 3) float32."""
    return predict(model, motor_rad, **kw)[1]


def body_mask(e_hat: np.ndarray, threshold: float) -> np.ndarray:
    """The paper's mask: a component (pixel and channel) is body where e_hat <= T; same shape, bool."""
    return np.asarray(e_hat) <= threshold


def threshold_states(train_motor: np.ndarray, n_states: int = 100, seed: int = 0) -> np.ndarray:
    """The ``n_states`` random training motor states (radians) whose errors the GMM is fitted to."""
    rng = np.random.default_rng(seed)
    n = min(n_states, len(train_motor))
    return train_motor[rng.choice(len(train_motor), n, replace=False)]
