"""The paper's two measures, per sample, with R, G and B treated as separate components.

- mask match: IoU of the predicted 3-channel mask and the ground-truth body mask repeated
  over 3 channels; 1 when the union is empty (no arm and none predicted).
- appearance match: 1 - mean |s_hat - s| over the components in the intersection, s being
  the image before composition (arm over green); 1 when the intersection is empty.
"""
from __future__ import annotations

import numpy as np


def _three_channels(mask: np.ndarray, like: np.ndarray) -> np.ndarray:
    """Repeat an (N, h, w) pixel mask over the channels of ``like`` (N, h, w, 3)."""
    full = mask[..., None] if mask.ndim == like.ndim - 1 else mask
    if full.shape[:-1] != like.shape[:-1]:
        raise ValueError(f"mask shapes differ: predicted {like.shape}, ground truth {mask.shape}")
    return np.broadcast_to(full, like.shape)


def mask_match(pred_mask: np.ndarray, true_mask: np.ndarray) -> np.ndarray:
    """IoU per sample. pred_mask (N, h, w, 3) bool; true_mask (N, h, w) or (N, h, w, 3) bool -> (N,) float."""
    pred = np.asarray(pred_mask, bool)
    true = _three_channels(np.asarray(true_mask, bool), pred)
    axes = tuple(range(1, pred.ndim))
    inter = (pred & true).sum(axes)
    union = (pred | true).sum(axes)
    return np.where(union > 0, inter / np.maximum(union, 1), 1.0)


def appearance_match(pred_image: np.ndarray, true_image: np.ndarray, pred_mask: np.ndarray,
                     true_mask: np.ndarray) -> np.ndarray:
    """1 - mean |s_hat - s| over the mask intersection, per sample.

    pred_image, true_image (N, h, w, 3) float in [0, 1]; masks as in :func:`mask_match` -> (N,) float.
    """
    pred = np.asarray(pred_mask, bool)
    inter = pred & _three_channels(np.asarray(true_mask, bool), pred)
    axes = tuple(range(1, pred.ndim))
    diff = np.abs(np.asarray(pred_image, np.float64) - np.asarray(true_image, np.float64))
    n = inter.sum(axes)
    total = np.where(inter, diff, 0.0).sum(axes)
    return np.where(n > 0, 1.0 - total / np.maximum(n, 1), 1.0)


def summarise(values: np.ndarray) -> dict:
    """{'mean', 'std', 'n'} of a per-sample array (population std, as numpy's default)."""
    v = np.asarray(values, np.float64)
    return {"mean": float(v.mean()), "std": float(v.std()), "n": int(v.size)}
