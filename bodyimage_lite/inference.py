"""Running a trained network: predicted images and predicted errors from raw joint angles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from bodyimage_lite.config import ARM, ArmConfig, SettingError, arm_for
from bodyimage_lite.masks import body_mask
from bodyimage_lite.runs import latest_model, open_model, save_npz


def predict(
    model, motor_rad, batch_size: int = 500, device="cpu", clip: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Predicted image and error for motor states (N, n_joints) radians, in the model's joint order
    (``model.config.joints``; the paper's four arm joints for the shipped model), checked against the ranges.

    Returns ``s_hat``, ``e_hat``: (N, h, w, 3) float32, e_hat >= 0 (final ReLU); s_hat clipped
    to [0, 1] unless ``clip=False`` (the authors' evaluation uses it unclipped). No motor states (0, n_joints)
    give arrays of no images, (0, h, w, 3).
    """
    if int(batch_size) < 1:
        raise SettingError(f"batch_size must be at least 1 image; got {batch_size}", "batch_size")
    arm = arm_for(model.config.joints)
    m = arm.check_motor(motor_rad)
    unit = torch.from_numpy(arm.normalise(m))
    model.eval()
    h, w = model.config.height, model.config.width
    s_out, e_out = [np.empty((0, h, w, 3), np.float32)], [np.empty((0, h, w, 3), np.float32)]
    with torch.inference_mode():
        for i in range(0, len(unit), batch_size):
            s, e = model(unit[i : i + batch_size].to(device))
            s = s.float().clamp_(0, 1) if clip else s.float()
            s_out.append(s.permute(0, 2, 3, 1).cpu().numpy())
            e_out.append(e.float().permute(0, 2, 3, 1).cpu().numpy())
    return np.concatenate(s_out), np.concatenate(e_out)


def model_arm(model) -> ArmConfig:
    """The joints (names, ranges) a model's motor input means: ``model.config.joints`` (the
    paper's four arm joints for a model that does not record them)."""
    joints = getattr(getattr(model, "config", None), "joints", None)
    return ARM if joints is None else arm_for(joints)


def sweep_views(model, joint: str, n_steps: int = 9) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One joint swept over its whole sampling range from the reference posture (the middle of
    every range; normalised [0, ..., 0]), the others held: the motor states (n_steps, n_joints) rad
    in the model's joints, and s_hat, e_hat (n_steps, h, w, 3) for them (one pair of rows of Fig. 7)."""
    arm = model_arm(model)
    if joint not in arm.joint_names:
        raise SettingError(
            f"there is no joint {joint!r}; the model's joints are {', '.join(arm.joint_names)}", "joint"
        )
    unit = np.zeros((n_steps, arm.n_joints))
    unit[:, arm.joint_names.index(joint)] = np.linspace(-1, 1, n_steps)
    motor = arm.denormalise(unit)
    s_hat, e_hat = predict(model, motor)
    return motor, s_hat, e_hat


def joint_sweeps(model, n_steps: int = 9, joints=None) -> dict:
    """:func:`sweep_views` of each joint (default: all the model's), the numbers of Fig. 7:
    ``{joint: (motor, s_hat, e_hat)}`` in the order given."""
    return {j: sweep_views(model, j, n_steps) for j in (joints or model_arm(model).joint_names)}


def predict_file(model_name, motor_file, out, batch_size: int = 500) -> dict:
    """Predict for the joint angles in a ``.npy`` file (N, n_joints) rad (the model's joints); write ``out`` (.npz) atomically.

    The file holds ``motor``, ``s_hat``, ``e_hat`` (N, h, w, 3) float32, ``threshold`` (NaN when
    the model has none stored) and, with a threshold, ``mask`` (N, h, w, 3) bool. Returns the arrays.
    """
    motor_file = Path(motor_file)
    if not motor_file.exists():
        raise SettingError(f"the motor file {motor_file} does not exist", "motor")
    try:
        motor = np.load(motor_file, allow_pickle=False)
    except Exception as e:
        raise SettingError(f"{motor_file} is not a readable .npy file: {e}", "motor") from None
    model, t, _ = open_model(model_name, need_threshold=False)
    joints = model.config.joints
    if motor.ndim != 2 or motor.shape[1] != len(joints) or not np.issubdtype(motor.dtype, np.number):
        raise SettingError(
            f"the motor file must hold numbers of shape (N, {len(joints)}), joint angles in radians "
            f"({', '.join(joints)}); {motor_file} holds {motor.dtype} of shape {motor.shape}",
            "motor",
        )
    if not len(motor):
        raise SettingError(
            f"{motor_file} holds no postures (shape {motor.shape}): give at least one row of {len(joints)} "
            "joint angles in radians",
            "motor",
        )
    try:
        s_hat, e_hat = predict(model, motor, batch_size=batch_size)
    except SettingError:
        raise
    except ValueError as e:  # a NaN, or an angle outside its joint's range (ArmConfig.check_motor)
        raise SettingError(f"{motor_file}: {e}", "motor") from None
    arrays = {"motor": motor.astype(np.float64), "s_hat": s_hat, "e_hat": e_hat}
    arrays["threshold"] = np.float64(np.nan if t is None else t)
    if t is not None:
        arrays["mask"] = body_mask(e_hat, t)
    save_npz(out, **arrays)
    return arrays


def run_errors(run, motor) -> np.ndarray:
    """The predicted errors e_hat of a run folder's latest weights (:func:`bodyimage_lite.runs.latest_model`)
    at motor states (N, n_joints) rad. Returns (N, h, w, 3) float32, >= 0."""
    return predict(latest_model(run), motor)[1]
