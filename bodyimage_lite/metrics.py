"""The paper's two measures, per sample, with R, G and B treated as separate components.

- mask match: IoU of the predicted 3-channel mask and the ground-truth body mask repeated
  over 3 channels; 1 when the union is empty (no arm and none predicted).
- appearance match: 1 - mean |s_hat - s| over the components in the intersection, s being
  the image before composition (arm over green); 1 when the intersection is empty.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bodyimage_lite.masks import body_mask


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


def appearance_match(
    pred_image: np.ndarray, true_image: np.ndarray, pred_mask: np.ndarray, true_mask: np.ndarray
) -> np.ndarray:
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


@dataclass
class Scores:
    """Per-sample measures on a test set and what they were computed from.

    s_hat, e_hat (N, h, w, 3) float32; pred_mask (N, h, w, 3) bool; true_mask (N, h, w) bool;
    clean (N, h, w, 3) float32 in [0, 1]; mask_match, appearance_match (N,) float; threshold T.
    """

    s_hat: np.ndarray
    e_hat: np.ndarray
    pred_mask: np.ndarray
    true_mask: np.ndarray
    clean: np.ndarray
    mask_match: np.ndarray
    appearance_match: np.ndarray
    threshold: float

    @property
    def arm_visible(self) -> np.ndarray:
        """(N,) bool: samples whose ground truth holds some body."""
        return self.true_mask.any((1, 2))

    def summary(self) -> dict:
        """The headline numbers in the layout of ``metrics.json`` (see ``report.results_table``)."""
        vis = self.arm_visible
        return {
            "threshold": self.threshold,
            "n_test": len(self.mask_match),
            "mask_match": summarise(self.mask_match),
            "appearance_match": summarise(self.appearance_match),
            "mask_match_arm_visible": summarise(self.mask_match[vis]) if vis.any() else None,
        }


PROTOCOLS = ("kit", "authors")


def authors_ground_truth(test_ds) -> np.ndarray:
    """The authors' ground truth (``test_network.py``): body = not exactly the wall's green in the
    clean 60x80 frame, (N, h, w) bool. The wall's colour is read off the background pixels.

    On a ``pipeline="paper"`` data set (nearest-neighbour frames) this is exactly the
    segmentation; on the kit's area-averaged frames every pixel the arm touches at all counts.
    """
    clean = np.asarray(test_ds.clean)
    wall = clean[test_ds.coverage == 0]
    if not len(wall):
        raise ValueError("no background pixel in the test set: the wall's green cannot be read off")
    colours, counts = np.unique(wall.reshape(-1, 3), axis=0, return_counts=True)
    return (clean != colours[np.argmax(counts)]).any(-1)


def score_predictions(s_hat, e_hat, threshold: float, test_ds, protocol: str = "kit") -> Scores:
    """The paper's two measures for every test sample, from predictions (N, h, w, 3) and T.

    ``protocol``: ``kit`` (ground truth: pixels at least half covered by the body, from the
    segmentation) or ``authors`` (:func:`authors_ground_truth`; pass s_hat unclipped, as they did).
    """
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol must be one of {', '.join(PROTOCOLS)}; got {protocol!r}")
    pred = body_mask(e_hat, threshold)
    true = test_ds.true_mask() if protocol == "kit" else authors_ground_truth(test_ds)
    clean = test_ds.clean.astype(np.float32) / 255.0
    return Scores(
        s_hat,
        e_hat,
        pred,
        true,
        clean,
        mask_match(pred, true),
        appearance_match(s_hat, clean, pred, true),
        float(threshold),
    )


def mask_match_vs_threshold(e_hat, true_mask, thresholds) -> dict:
    """Mean and std of the mask match (IoU, :func:`bodyimage_lite.metrics.mask_match`) at each threshold.

    e_hat (N, h, w, 3) float predicted errors; true_mask (N, h, w) bool ground truth; thresholds
    (n_T,) float. It needs ground truth, so it is for insight only: T itself never comes from it.
    Returns {"threshold", "mean", "std"}, (n_T,) float arrays.
    """
    ts = np.asarray(thresholds, np.float64).ravel()
    scores = np.stack([mask_match(body_mask(e_hat, t), true_mask) for t in ts])  # (n_T, N)
    return {"threshold": ts, "mean": scores.mean(1), "std": scores.std(1)}
