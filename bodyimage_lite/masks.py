"""The two masks the kit compares, each rule written once.

- :func:`body_mask`, the paper's mask (Sec. III-C): a component (pixel and channel) is body where the
  predicted error is at most the threshold, ê <= T;
- :func:`true_mask`, the kit's ground truth: an output pixel is body where the simulator's body
  segmentation covers at least half of it (docs/metrics.md; the authors' protocol is
  ``metrics.authors_ground_truth``).

Plain numpy; every other module (training, metrics, figures, the explorer, the experiments) calls
these two.
"""

from __future__ import annotations

import numpy as np

# An output pixel is body when at least this share of it is covered by the body (kit protocol).
TRUE_MASK_COVERAGE = 0.5


def body_mask(e_hat, threshold: float) -> np.ndarray:
    """The paper's mask: body where ``e_hat <= threshold``. Same shape as ``e_hat`` (any), bool."""
    return np.asarray(e_hat) <= threshold


def true_mask(coverage, min_coverage: float = TRUE_MASK_COVERAGE) -> np.ndarray:
    """The ground truth: body where ``coverage >= min_coverage``. ``coverage`` (..., h, w) float in
    [0, 1], the share of each output pixel the body covers; same shape, bool."""
    return np.asarray(coverage) >= min_coverage


def masked_on_white(image: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """An image with the components a mask leaves out shown white: ``image`` (..., 3) float in
    [0, 1], ``mask`` bool of the same shape (or broadcastable); (..., 3) float in [0, 1]."""
    return np.where(mask, image, 1.0)


# The codes of :func:`pixel_agreement`, 0-3, and their colours in every picture (Fig. 6 of the paper):
# correct in the world (dark), correct on the body (light), missed (blue), extra (red).
AGREEMENT = ("correct: world", "correct: body", "missed", "extra")
AGREEMENT_COLOURS = ("#202020", "#e0e0e0", "#2f6fd6", "#d63a2f")


def pixel_agreement(true_mask: np.ndarray, pred_mask: np.ndarray) -> np.ndarray:
    """Each pixel's agreement of the predicted and the true mask, (N, h, w) uint8 codes of :data:`AGREEMENT`.

    true_mask (N, h, w) bool; pred_mask (N, h, w, 3) bool (R, G, B components). 0: world, no
    component predicted; 1: body, all three predicted; 2 (missed): body, at least one component
    not predicted; 3 (extra): world, at least one component predicted.
    """
    true = np.asarray(true_mask, bool)
    pred = np.asarray(pred_mask, bool)
    code = np.zeros(true.shape, np.uint8)
    code[true & pred.all(-1)] = 1
    code[true & ~pred.all(-1)] = 2
    code[~true & pred.any(-1)] = 3
    return code
