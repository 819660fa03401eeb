"""The masks the kit compares and the pixel rules behind them, each rule written once.

- :func:`body_mask`, the paper's mask (Sec. III-C): a component (pixel and channel) is body where the
  predicted error is at most the threshold, ê <= T (lesson 01's and the kNN estimates of the
  variance use the same rule);
- :func:`true_mask`, the kit's ground truth: an output pixel is body where the simulator's body
  segmentation covers at least half of it (docs/metrics.md; the authors' protocol is
  ``metrics.authors_ground_truth``); :func:`segment_coverage` and :func:`segment_true_mask` make the
  coverage and the truth of one render's segmentation at the network's size, as the data sets do;
- :func:`object_pixels`: the pixels of a scenario's object (a held tool, a distractor), those it covers
  at least half of;
- :func:`fully_covered`: the pixels the body covers wholly (the interior, without the outline).

Plain numpy (and :mod:`bodyimage_lite.pixels` for the area average); the data synthesis, the metrics,
the evaluation, the analyses, the figures, the explorer, the experiments and the lessons call these.
"""

from __future__ import annotations

import numpy as np

from bodyimage_lite.pixels import area_coverage

# An output pixel is body when at least this share of it is covered by the body (kit protocol).
TRUE_MASK_COVERAGE = 0.5
# A pixel is a scenario object's when at least this share of it is the object's: the body's rule.
OBJECT_COVERAGE = TRUE_MASK_COVERAGE
# A pixel is wholly covered at this share. No tolerance is needed: pixels.area_coverage counts a
# block's body pixels exactly (k / 16 at 60x80, k / (fh * fw) for blocks of powers of two, exact in
# float32), and its float path (other sizes) gives exactly 1.0 for a block that is all body; the next
# share below 1 at 60x80 is 15/16, so ">= 0.99" and ">= 1.0" pick the same pixels there.
FULL_COVERAGE = 1.0


def body_mask(e_hat, threshold: float) -> np.ndarray:
    """The paper's mask: body where ``e_hat <= threshold``. ``e_hat`` any shape (the predicted errors
    (..., h, w, 3) in image units, or an estimate of the conditional variance), the same shape, bool."""
    return np.asarray(e_hat) <= threshold


def true_mask(coverage, min_coverage: float = TRUE_MASK_COVERAGE) -> np.ndarray:
    """The ground truth: body where ``coverage >= min_coverage``. ``coverage`` (..., h, w) float in
    [0, 1], the share of each output pixel the body covers; same shape, bool."""
    return np.asarray(coverage) >= min_coverage


def segment_coverage(segment: np.ndarray, size=(60, 80)) -> np.ndarray:
    """The share of each output pixel that one render's segmentation covers, as the data sets store
    it (``coverage``): ``segment`` (H, W) bool at the camera's size (240x320: the robot's pixels, or
    an object's), area-averaged to ``size`` (h, w); (h, w) float32 in [0, 1]."""
    return area_coverage(np.asarray(segment, bool), size)


def segment_true_mask(segment: np.ndarray, size=(60, 80)) -> np.ndarray:
    """The ground truth of one render: ``segment`` (H, W) bool, the robot's pixels in the camera's
    segmentation, to (h, w) bool at ``size``: :func:`true_mask` of :func:`segment_coverage`, the
    truth a data set of that posture holds (``Dataset.true_mask``)."""
    return true_mask(segment_coverage(segment, size))


def object_pixels(object_coverage, min_coverage: float = OBJECT_COVERAGE) -> np.ndarray:
    """A scenario object's pixels: where ``object_coverage >= min_coverage``. ``object_coverage``
    (..., h, w) float in [0, 1], the object's share of each pixel (``Dataset.extra_coverage[name]``);
    same shape, bool."""
    return np.asarray(object_coverage) >= min_coverage


def fully_covered(coverage) -> np.ndarray:
    """The pixels wholly covered, ``coverage >= FULL_COVERAGE`` (1.0; no tolerance, see
    :data:`FULL_COVERAGE`). ``coverage`` (..., h, w) float in [0, 1] (the body's or an object's);
    same shape, bool. The outline is ``(coverage > 0) & ~fully_covered(coverage)``."""
    return np.asarray(coverage) >= FULL_COVERAGE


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
