"""The learning-rate and alpha schedules of a training run (paper, Sec. III; docs/losses.md).

The LR falls linearly from ``lr_start`` to ``lr_end`` over the run (or along half a cosine, the
kit's option; after an optional linear warm-up); alpha, the weight of L_err, rises linearly from 0 to 1 over the first ``alpha_fraction``.
Plain arithmetic on a :class:`bodyimage_lite.config.TrainConfig`; the training loop and the figures
both read it here.
"""

from __future__ import annotations

import math

import numpy as np

from bodyimage_lite.config import TrainConfig, profile


def lr_at(cfg: TrainConfig, it: int) -> float:
    """Learning rate at iteration ``it`` (0-based): from lr_start to lr_end, linear (the paper's) or,
    with ``lr_shape="cosine"``, along half a cosine; after a linear warm-up from 0 over the first
    ``warmup_fraction`` of the run when that is > 0."""
    warm = round(cfg.warmup_fraction * cfg.iterations)
    if it < warm:
        return cfg.lr_start * (it + 1) / warm
    frac = (it - warm) / max(cfg.iterations - warm - 1, 1)
    if cfg.lr_shape == "cosine":
        frac = 0.5 * (1.0 - math.cos(math.pi * frac))
    return cfg.lr_start + (cfg.lr_end - cfg.lr_start) * frac


def alpha_at(cfg: TrainConfig, it: int) -> float:
    """Weight of L_err at iteration ``it``: linear 0 -> 1 over the first alpha_fraction of the run."""
    ramp = max(cfg.alpha_fraction * cfg.iterations, 1.0)
    return float(min(1.0, it / ramp))


def schedule_curves(cfg: TrainConfig | None = None, n_points: int = 200) -> dict:
    """The LR and alpha schedules of a profile: {"iteration", "lr", "alpha"}, (n_points,) arrays."""
    cfg = cfg or profile("paper")
    its = np.unique(np.linspace(0, cfg.iterations - 1, n_points).round().astype(int))
    return {
        "iteration": its,
        "lr": np.array([lr_at(cfg, i) for i in its]),
        "alpha": np.array([alpha_at(cfg, i) for i in its]),
    }
