"""The checks of lesson 05: metrics."""

from __future__ import annotations

import numpy as np

from bodyimage_lite import metrics
from bodyimage_lite.checks.feedback import Case, Hint, Result, _correct, _Exercise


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
    # little body in much background, as in the lesson's images: the pixel accuracy is far from the IoU
    small_p, small_t = rng.random((3, 6, 4, 3)) < 0.1, rng.random((3, 6, 4)) < 0.1
    one_p, one_t = np.zeros((1, 2, 2, 3), bool), np.zeros((1, 2, 2), bool)
    one_p[0, 0, 1, 1] = True  # a union of one component: IoU 0
    return [
        (
            "one 2 x 2 image (true: the top row; predicted: the top row and the red channel of pixel (1, 0))",
            pred,
            true,
        ),
        ("two 2 x 2 images, the first with no body and nothing predicted", empty_p, empty_t),
        ("a random batch of 4 images of 5 x 6 (the last one empty)", rand_p, rand_t),
        ("a random batch of 3 images of 6 x 4, each with a little body", small_p, small_t),
        (
            "one 2 x 2 image with no body and one predicted component (the green of pixel (0, 1))",
            one_p,
            one_t,
        ),
    ]


def _per_sample(x: np.ndarray) -> np.ndarray:
    return x.reshape(len(x), -1).sum(axis=1).astype(np.float64)


def _three(pred: np.ndarray, true: np.ndarray) -> np.ndarray:
    """The true mask repeated over the prediction's 3 channels."""
    return np.broadcast_to(true[..., None], pred.shape)


def _iou_parts(pred: np.ndarray, true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each sample's intersection and union counts (R, G and B separate)."""
    full = _three(pred, true)
    return _per_sample(pred & full), _per_sample(pred | full)


_ONE = Hint(
    "your IoU treats the three channels as one: R, G and B are components of their own, and "
    "the true mask holds for all three.",
    "the prediction's channel axis: keep it, and give the true mask one of length 1 instead.",
)


def mask_match(student) -> None:
    """Check exercise 5.1: ``mask_match(pred_mask, true_mask)``.

    pred (N, h, w, 3) bool, true (N, h, w) bool -> (N,) IoU, the three channels separate components,
    1.0 where the union is empty. Reference: ``metrics.mask_match``.
    """
    ex = _Exercise("5.1")
    cases = [Case(text, (pred, true)) for text, pred, true in _mask_cases(51)]

    def empty_as(value):
        def iou(p, t):
            inter, union = _iou_parts(p, t)
            return np.where(union > 0, inter / np.maximum(union, 1), value)

        return iou

    mistakes = [
        (lambda p, t: metrics.mask_match(p.any(axis=-1), t), _ONE),
        (lambda p, t: metrics.mask_match(p.all(axis=-1), t), _ONE),
        (
            empty_as(np.nan),
            Hint(
                "where the union is empty the IoU is 1, nothing to get wrong, not NaN.",
                "the value for an empty union.",
            ),
        ),
        (
            empty_as(0.0),
            Hint(
                "where the union is empty the IoU is 1, nothing to get wrong, not 0.",
                "the value for an empty union.",
            ),
        ),
        (
            lambda p, t: np.mean(p == _three(p, t), axis=(1, 2, 3)),
            Hint(
                "that is the pixel accuracy, the share of components where the masks agree, counting the "
                "many where both say background; the IoU counts only where at least one says body.",
                "the denominator: the union of the two masks, not every component.",
            ),
        ),
        (
            lambda p, t: np.full(len(p), (p & _three(p, t)).sum() / max((p | _three(p, t)).sum(), 1)),
            Hint(
                "one IoU per sample: count each image's components on its own, not the whole batch's.",
                "the axes you sum over: every axis but the first.",
            ),
        ),
        (
            lambda p, t: float((p & _three(p, t)).sum() / max((p | _three(p, t)).sum(), 1)),
            Hint(
                "one IoU per sample: the result has one value for each image.",
                "the axes you sum over: every axis but the first.",
            ),
        ),
        (
            lambda p, t: (p & t).sum(axis=(1, 2, 3)),
            Hint(
                "the true mask has no colour axis, so it cannot broadcast against the prediction's three "
                "channels.",
                "the true mask's shape: give it a last axis of length 1.",
            ),
        ),
        (
            lambda p, t: np.where(
                _iou_parts(p, t)[1] > 0, _iou_parts(p, t)[0] // np.maximum(_iou_parts(p, t)[1], 1), 1
            ),
            Hint("the IoU is a fraction: divide as floats, not integers.", "the division."),
        ),
    ]
    ex.check(student, cases, metrics.mask_match, Result("the IoU", "float", cond=30), mistakes)
    _correct("mask_match gives each sample's IoU over its R, G and B components, and 1 for an empty union.")


def _appearance(s_hat, clean, inter, empty=1.0, power=1):
    """1 - mean |s_hat - clean| ** power over ``inter``, ``empty`` where it has no component."""
    n = _per_sample(inter)
    total = _per_sample(np.where(inter, np.abs(s_hat - clean) ** power, 0.0))
    return np.where(n > 0, 1.0 - total / np.maximum(n, 1), empty)


def appearance_match(student) -> None:
    """Check exercise 5.2: ``appearance_match(s_hat, clean, pred_mask, true_mask)``.

    s_hat, clean (N, h, w, 3) float; masks as in 5.1 -> (N,) 1 - mean |s_hat - clean| over the
    intersection's components, 1.0 where it is empty. Reference: ``metrics.appearance_match``.
    """
    ex = _Exercise("5.2")
    rng = np.random.default_rng(52)
    cases = []
    for described, pred, true in _mask_cases(52):
        s_hat, clean, case = rng.random(pred.shape), rng.random(pred.shape), described
        if len(pred) == 1:
            s_hat[0] = [[[0.5, 0.5, 0.9], [0.2, 0.8, 0.1]], [[0.9, 0.9, 0.9], [0.9, 0.9, 0.9]]]
            clean[0] = [[[0.4, 0.8, 0.1], [0.1, 0.3, 0.6]], [[0.2, 0.2, 0.2], [0.2, 0.2, 0.2]]]
            case = (
                described[:-1]
                + "; |s_hat - clean| = (0.1, 0.3, 0.8), (0.1, 0.5, 0.5) on the top row, 0.7 below)"
            )
        cases.append(Case(case, (s_hat, clean, pred, true)))
    not_inter = Hint(
        "average only over the components in both masks, their intersection, Eq. 6.",
        "the mask you average over: the logical and of the predicted mask and the true mask.",
    )
    every = lambda p: np.ones(p.shape, bool)  # noqa: E731
    mistakes = [
        (lambda sh, c, p, t: _appearance(sh, c, every(p)), not_inter),
        (lambda sh, c, p, t: _appearance(sh, c, p), not_inter),
        (lambda sh, c, p, t: _appearance(sh, c, _three(p, t)), not_inter),
        (lambda sh, c, p, t: _appearance(sh, c, p | _three(p, t)), not_inter),
        (
            lambda sh, c, p, t: _appearance(sh, c, p & _three(p, t), power=2),
            Hint("use absolute differences, not squared ones.", "the power of the difference: none."),
        ),
        (
            lambda sh, c, p, t: _appearance(sh, c, p & _three(p, t), empty=np.nan),
            Hint(
                "where the intersection is empty the match is 1, not NaN.",
                "the value for an empty intersection.",
            ),
        ),
        (
            lambda sh, c, p, t: _appearance(sh, c, p & _three(p, t), empty=0.0),
            Hint(
                "where the intersection is empty the match is 1, not 0.",
                "the value for an empty intersection.",
            ),
        ),
        (
            lambda sh, c, p, t: 1 - np.abs(sh - c)[p & _three(p, t)].mean(),
            Hint(
                "one value per sample: average over each image's intersection on its own.",
                "the axes you average over: every axis but the first.",
            ),
        ),
    ]
    ex.check(
        student,
        cases,
        metrics.appearance_match,
        Result("the appearance match", "float", cond=100),
        mistakes,
    )
    _correct(
        "appearance_match is 1 - mean |s_hat - clean| over each sample's intersection, 1 where it is empty."
    )
