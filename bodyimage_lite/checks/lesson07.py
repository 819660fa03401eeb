"""The checks of lesson 07: what counts as body."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from bodyimage_lite.checks.feedback import (
    Hint,
    _correct,
    _Exercise,
)


def object_share(student) -> None:
    """Check exercise 7.1: ``object_share(pred_mask, object_coverage)`` -> float in [0, 1]."""
    ex = _Exercise("7.1")
    cov = np.zeros((2, 4, 4), np.float32)
    cov[0, 0, :2] = 1.0
    cov[1, 3, 3] = 0.4  # under half covered: not an object pixel
    pred = np.zeros((2, 4, 4, 3), bool)
    pred[0, 0, 0] = True
    pred[0, 0, 1, 0] = True
    pred[1, 3, 3] = True
    rng = np.random.default_rng(71)
    big_cov = rng.uniform(0, 1, (6, 10, 12)).astype(np.float32) * (rng.uniform(size=(6, 10, 12)) < 0.3)
    big_pred = rng.uniform(size=(6, 10, 12, 3)) < 0.4
    cases = [
        ("two object pixels, one taken in all channels and one in one channel", pred, cov, 4 / 6),
        ("a random case", big_pred, big_cov, None),
    ]
    for case, p, c, known in cases:
        obj = np.broadcast_to((c >= 0.5)[..., None], p.shape)
        expected = known if known is not None else float((obj & p).sum() / obj.sum())
        got = ex.call(student, (p, c), case)
        pixels = (c >= 0.5) & p.any(-1)
        mistakes = [
            (
                float(pixels.sum() / max((c >= 0.5).sum(), 1)),
                "count R, G and B as separate components, not pixels.",
            ),
            (
                float(((c > 0)[..., None] & p).sum() / max(3 * (c > 0).sum(), 1)),
                "an object pixel is one at least half covered (coverage >= 0.5), not any coverage.",
            ),
            (float((obj & p).sum() / max(p.sum(), 1)), "divide by the object's components, not the mask's."),
            (
                float(np.mean([(o & q).sum() / o.sum() for o, q in zip(obj, p) if o.sum()])),
                "pool the components of all samples, then divide once: a mean of per-sample shares "
                "weighs a sample with a small object as much as one with a large object.",
            ),
        ]
        ex.compare(got, expected, case, "the share", mistakes=mistakes, rtol=1e-9)
    _correct("object_share counts the object's components inside the body mask.")


def touching_samples(student) -> None:
    """Check exercise 7.2: ``touching_samples(arm_coverage, object_coverage)`` -> (N,) bool."""
    ex = _Exercise("7.2")
    arm = np.zeros((3, 5, 5), np.float32)
    arm[:, 2, 2] = 0.3
    obj = np.zeros((3, 5, 5), np.float32)
    obj[0, 2, 3] = 1.0  # beside the arm
    obj[1, 3, 3] = 1.0  # diagonal: not a 4-neighbour
    obj[2, 0, 0] = 1.0  # far away
    rng = np.random.default_rng(72)
    big_arm = (rng.uniform(size=(8, 9, 9)) < 0.1).astype(np.float32)
    big_obj = (rng.uniform(size=(8, 9, 9)) < 0.05).astype(np.float32)
    # An arm in one sample, an object at the same place in the next; an arm in the top row, an object
    # in the bottom row: neither touches (the samples are separate images; the image does not wrap).
    apart = np.zeros((4, 5, 5), np.float32)
    apart[0, 2, 2] = apart[2, 0, 2] = 1.0
    apart_obj = np.zeros((4, 5, 5), np.float32)
    apart_obj[1, 2, 2] = apart_obj[2, 4, 2] = apart_obj[3, 2, 2] = 1.0
    four = ndimage.generate_binary_structure(2, 1)[None]
    for case, a, o in (
        ("an object beside, diagonal to and far from one arm pixel", arm, obj),
        (
            "an arm and an object in neighbouring samples, and across the image's top and bottom edges",
            apart,
            apart_obj,
        ),
        ("random arms and objects", big_arm, big_obj),
    ):
        expected = ((o > 0) & ndimage.binary_dilation(a > 0, four)).any((1, 2))
        got = ex.call(student, (a, o), case)
        eight = ((o > 0) & ndimage.binary_dilation(a > 0, np.ones((1, 3, 3), bool))).any((1, 2))
        overlap = ((o > 0) & (a > 0)).any((1, 2))
        stack = ((o > 0) & ndimage.binary_dilation(a > 0)).any((1, 2))  # scipy's default: a 3-D cross
        m = a > 0
        rolled = m | np.roll(m, 1, 1) | np.roll(m, -1, 1) | np.roll(m, 1, 2) | np.roll(m, -1, 2)
        wrapped = ((o > 0) & rolled).any((1, 2))
        mistakes = [
            (eight, "diagonal pixels are not 4-neighbours: grow the arm up, down, left and right only."),
            (overlap, "an object beside the arm touches it too: grow the arm by one pixel first."),
            (
                stack,
                Hint(
                    "grow the arm within each image only: on an (N, h, w) stack scipy's default structure "
                    "also grows it into the samples before and after.",
                    "give the dilation a cross one sample deep, of shape (1, 3, 3).",
                ),
            ),
            (
                wrapped,
                "np.roll wraps around the image's edges: a pixel in the top row is not beside one in the "
                "bottom row (pad the image, or dilate with scipy).",
            ),
        ]
        ex.compare(got, expected, case, "the touching samples", mistakes=mistakes, dtype="bool")
    _correct("touching_samples finds the samples where the object touches the arm.")
