"""Where and why the masks fail: the analyses behind the README's and lesson 05's limits.

All take :class:`bodyimage_lite.metrics.Scores` (per-sample predictions, masks and measures).
"""

from __future__ import annotations

import numpy as np

from .metrics import Scores


def boundary_band(true_mask: np.ndarray, width: int = 1) -> np.ndarray:
    """Pixels within ``width`` pixels of the edge of the body, (N, h, w) bool (inside or outside)."""
    from scipy import ndimage

    m = np.asarray(true_mask, bool)
    st = np.zeros((1, 3, 3), bool)
    st[0] = ndimage.generate_binary_structure(2, 1)
    grown = ndimage.binary_dilation(m, st, iterations=width)
    shrunk = ndimage.binary_erosion(m, st, iterations=width, border_value=1)
    return grown & ~shrunk


def where_masks_fail(ev: Scores, width: int = 1) -> dict:
    """Where the wrong mask components are: on the body's edge, inside it, or out in the world.

    Returns fractions of all wrong components (pred != true, R, G, B counted separately):
    "edge" (within ``width`` px of the true boundary), "body_interior" (missed inside the body),
    "world" (extra, far from the body), and "edge_area": the share of all components that are
    edge, for comparison. Also the counts "missed" and "extra".
    """
    true3 = np.broadcast_to(ev.true_mask[..., None], ev.pred_mask.shape)
    wrong = ev.pred_mask != true3
    edge = np.broadcast_to(boundary_band(ev.true_mask, width)[..., None], wrong.shape)
    n = max(int(wrong.sum()), 1)
    return {
        "edge": float((wrong & edge).sum() / n),
        "body_interior": float((wrong & ~edge & true3).sum() / n),
        "world": float((wrong & ~edge & ~true3).sum() / n),
        "edge_area": float(edge.mean()),
        "missed": int((true3 & ~ev.pred_mask).sum()),
        "extra": int((~true3 & ev.pred_mask).sum()),
    }


def error_rate_map(ev: Scores) -> np.ndarray:
    """How often each pixel's mask is wrong over the test set (any channel), (h, w) float in [0, 1]."""
    true3 = np.broadcast_to(ev.true_mask[..., None], ev.pred_mask.shape)
    return (ev.pred_mask != true3).any(-1).mean(0)


def mask_match_by_arm_size(ev: Scores, bins=(0, 0.01, 0.05, 0.1, 0.2, 1.0)) -> list[dict]:
    """Mean mask match by the fraction of the image the arm covers: small arms are the hard cases.

    Rows {"from", "to", "n", "mask_match"} (mask_match NaN for an empty bin); samples with no
    arm at all are a row of their own (from = to = 0).
    """
    area = ev.true_mask.mean((1, 2))
    edges = [(0.0, 0.0, area == 0)] + [
        (lo, hi, (area > lo) & (area <= hi)) for lo, hi in zip(bins[:-1], bins[1:])
    ]
    return [
        {
            "from": lo,
            "to": hi,
            "n": int(sel.sum()),
            "mask_match": float(ev.mask_match[sel].mean()) if sel.any() else float("nan"),
        }
        for lo, hi, sel in edges
    ]
