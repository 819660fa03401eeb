"""The checks of lesson 05: metrics."""

from __future__ import annotations

import numpy as np

from bodyimage_lite import metrics
from bodyimage_lite.checks.feedback import (
    Hint,
    _correct,
    _Exercise,
)


def _mask_cases(seed: int):
    """Hand-checkable and random (pred (N, h, w, 3), true (N, h, w)) masks shared by 5.1 and 5.2."""
    pred, true = np.zeros((1, 2, 2, 3), bool), np.zeros((1, 2, 2), bool)
    true[0, 0, :] = True  # 2 pixels = 6 components
    pred[0, 0, :, :] = True
    pred[0, 1, 0, 0] = True  # plus one channel of another pixel
    empty_p, empty_t = np.zeros((2, 2, 2, 3), bool), np.zeros((2, 2, 2), bool)
    empty_p[1, 0, 0, :2] = True
    empty_t[1, 0, :] = True
    rng = np.random.default_rng(seed)
    rand_p, rand_t = rng.random((4, 5, 6, 3)) < 0.4, rng.random((4, 5, 6)) < 0.4
    rand_p[3], rand_t[3] = False, False
    return [
        (
            "one 2 x 2 image (true: the top row; predicted: the top row and the red channel of pixel (1, 0))",
            pred,
            true,
        ),
        ("two 2 x 2 images, the first with no body and nothing predicted", empty_p, empty_t),
        ("a random batch of 4 images of 5 x 6 (the last one empty)", rand_p, rand_t),
    ]


def _per_sample(x: np.ndarray) -> np.ndarray:
    return x.reshape(len(x), -1).sum(axis=1).astype(np.float64)


def mask_match(student) -> None:
    """Check exercise 5.1: ``mask_match(pred_mask, true_mask)``.

    pred (N, h, w, 3) bool, true (N, h, w) bool -> (N,) IoU, the three channels separate components,
    1.0 where the union is empty. Reference: ``metrics.mask_match``.
    """
    ex = _Exercise("5.1")
    no_colour = Hint(
        "the true mask (N, h, w) has no colour axis, so it cannot broadcast against the prediction's "
        "(N, h, w, 3).",
        "give the true mask a last axis of length 1.",
    )
    for case, pred, true in _mask_cases(51):
        got = ex.call(student, (pred, true), case, error_hints=[("broadcast", no_colour)])
        expected = metrics.mask_match(pred, true)
        empty = _per_sample(pred | true[..., None]) == 0
        full = np.broadcast_to(true[..., None], pred.shape)
        one = Hint(
            "your IoU treats the three channels as one: R, G and B are components of their own, and "
            "the true mask holds for all three.",
            "give the true mask a last axis of length 1, so that it broadcasts over the prediction's channels.",
        )
        batch = np.full(len(pred), (pred & full).sum() / max((pred | full).sum(), 1))
        mistakes = [
            (metrics.mask_match(pred.any(axis=-1), true), one),
            (metrics.mask_match(pred.all(axis=-1), true), one),
            (
                np.where(empty, np.nan, expected),
                "where the union is empty the IoU is 1 (nothing to get wrong), not NaN.",
            ),
            (
                np.where(empty, 0.0, expected),
                "where the union is empty the IoU is 1 (nothing to get wrong), not 0.",
            ),
            (
                batch,
                "one IoU per sample: sum over each image's components (axes 1, 2, 3), not the whole batch.",
            ),
        ]
        shape_hints = {(): "return one IoU per sample, shape (N,), summing over axes 1, 2 and 3 only."}
        hints = {
            "shape_hints": shape_hints,
            "dtype_hint": "divide the intersection's count by the union's: floats.",
        }
        ex.compare(got, expected, case, "the IoU", mistakes=mistakes, dtype="float", **hints)
    _correct("mask_match gives each sample's IoU over its R, G and B components, and 1 for an empty union.")


def appearance_match(student) -> None:
    """Check exercise 5.2: ``appearance_match(s_hat, clean, pred_mask, true_mask)``.

    s_hat, clean (N, h, w, 3) float; masks as in 5.1 -> (N,) 1 - mean |s_hat - clean| over the
    intersection's components, 1.0 where it is empty. Reference: ``metrics.appearance_match``.
    """
    ex = _Exercise("5.2")
    rng = np.random.default_rng(52)
    for described, pred, true in _mask_cases(52):
        s_hat, clean, case = rng.random(pred.shape), rng.random(pred.shape), described
        if len(pred) == 1:
            s_hat[0] = [[[0.5, 0.5, 0.9], [0.2, 0.8, 0.1]], [[0.9, 0.9, 0.9], [0.9, 0.9, 0.9]]]
            clean[0] = [[[0.4, 0.8, 0.1], [0.1, 0.3, 0.6]], [[0.2, 0.2, 0.2], [0.2, 0.2, 0.2]]]
            case = (
                described[:-1]
                + "; |s_hat - clean| = (0.1, 0.3, 0.8), (0.1, 0.5, 0.5) on the top row, 0.7 below)"
            )
        got = ex.call(student, (s_hat, clean, pred, true), case)
        expected = metrics.appearance_match(s_hat, clean, pred, true)
        full = np.broadcast_to(true[..., None], pred.shape)
        inter, diff = pred & full, np.abs(s_hat - clean)
        empty = _per_sample(inter) == 0
        everywhere = np.ones(pred.shape, bool)
        not_inter = Hint(
            "average only over the components in both masks, their intersection (Eq. 6).",
            "combine the predicted mask and the true mask (with a colour axis) with a logical and.",
        )
        mistakes = [
            (metrics.appearance_match(s_hat, clean, everywhere, everywhere[..., 0]), not_inter),
            (metrics.appearance_match(s_hat, clean, pred, everywhere[..., 0]), not_inter),
            (metrics.appearance_match(s_hat, clean, everywhere, true), not_inter),
            (metrics.appearance_match(s_hat, clean, pred | full, everywhere[..., 0]), not_inter),
            (
                1 - _per_sample(np.where(inter, diff**2, 0)) / np.maximum(_per_sample(inter), 1) * ~empty,
                "use absolute differences, not squared ones.",
            ),
            (np.where(empty, np.nan, expected), "where the intersection is empty the match is 1, not NaN."),
            (np.where(empty, 0.0, expected), "where the intersection is empty the match is 1, not 0."),
        ]
        shape_hints = {(): "return one value per sample, shape (N,)."}
        ex.compare(
            got,
            expected,
            case,
            "the appearance match",
            mistakes=mistakes,
            dtype="float",
            shape_hints=shape_hints,
        )
    _correct(
        "appearance_match is 1 - mean |s_hat - clean| over each sample's intersection, 1 where it is empty."
    )
