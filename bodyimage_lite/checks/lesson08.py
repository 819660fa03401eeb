"""The checks of lesson 08: how much babbling."""

from __future__ import annotations

import numpy as np

from bodyimage_lite.checks.feedback import (
    Hint,
    _correct,
    _Exercise,
    _fmt,
    _kind,
)
from bodyimage_lite.config import ARM
from bodyimage_lite.experiments import sample_efficiency
from bodyimage_lite.variance import knn_conditional_variance

_LOG_STEP = (
    "with f the fraction of the way from m0 to the target, n = 2 ** (log2 n0 + f (log2 n1 - log2 n0))."
)


def _knn_var_at(train_motor, images, query, k, ranges, scale=1 / 255, ddof=1, axis=1):
    """Brute-force kNN variance at other postures, each joint mapped by ``ranges`` (for the mistakes)."""
    lo, hi = np.asarray(ranges, np.float64).T

    def norm(m):
        return 2 * (np.asarray(m, np.float64) - lo) / (hi - lo) - 1

    dist = np.linalg.norm(norm(query)[:, None] - norm(train_motor)[None], axis=-1)
    idx = np.argsort(dist, axis=1, kind="stable")[:, :k]
    return (images[idx].astype(np.float64) * scale).var(axis=axis, ddof=ddof)


def _knn_mask_cases():
    """(description, train_motor, train_images, query_motor, k, ranges, threshold) for exercise 8.1."""
    imgs_a = np.array(
        [
            [[[10, 20, 30], [200, 0, 50]]],
            [[[10, 20, 30], [100, 0, 50]]],
            [[[0, 0, 0], [255, 255, 7]]],
            [[[90, 60, 30], [0, 0, 7]]],
        ],
        np.uint8,
    )
    case_a = (
        "4 training postures 0, 0.1, 0.5, 1 rad (range [0, 1]) with 1 x 2 images, queries 0.04 and 0.9 "
        "rad, k=2, threshold 0 (body only where both neighbours' images agree exactly)",
        np.array([[0.0], [0.1], [0.5], [1.0]]),
        imgs_a,
        np.array([[0.04], [0.9]]),
        2,
        [(0.0, 1.0)],
        0.0,
    )
    rng = np.random.default_rng(81)
    base = rng.integers(0, 50, (2, 2, 3))
    d_b = np.array([[[0, 10, 40], [200, 0, 10]], [[40, 40, 0], [10, 200, 0]]])
    d_c = np.array([[[10, 0, 0], [0, 40, 200]], [[0, 10, 40], [200, 0, 10]]])
    imgs_b = np.stack([base, base + d_b, base + d_c, rng.integers(0, 256, (2, 2, 3))]).astype(np.uint8)
    case_b = (
        "4 training postures (0, 0.25), (0.4, 0.25), (0, 0.35), (-1.5, 0.05) rad of joints with ranges "
        "[-2, 2] and [0, 0.5] rad, 2 x 2 images, queries (0, 0.27) and (0.35, 0.32) rad, k=2, threshold 0.01",
        np.array([[0.0, 0.25], [0.4, 0.25], [0.0, 0.35], [-1.5, 0.05]]),
        imgs_b,
        np.array([[0.0, 0.27], [0.35, 0.32]]),
        2,
        [(-2.0, 2.0), (0.0, 0.5)],
        0.01,
    )

    lo, hi = np.transpose(ARM.joint_ranges)
    motor, query = rng.uniform(lo, hi, (40, 4)), rng.uniform(lo, hi, (7, 4))
    imgs_c = rng.integers(0, 256, (40, 4, 5, 3)).astype(np.uint8)
    var = np.unique(knn_conditional_variance(motor, imgs_c, 5, ranges=ARM.joint_ranges, at=query))
    mid = len(var) // 2
    gap = int(np.argmax(np.diff(var[mid - 20 : mid + 20]))) + mid - 20  # a T far from every variance
    case_c = (
        "a random case (40 training postures of Pepper's arm, 4 x 5 images, 7 queries, k=5, "
        f"threshold {_fmt((var[gap] + var[gap + 1]) / 2)})",
        motor,
        imgs_c,
        query,
        5,
        list(ARM.joint_ranges),
        float((var[gap] + var[gap + 1]) / 2),
    )
    return [case_a, case_b, case_c]


def knn_body_mask(student) -> None:
    """Check exercise 8.1: ``knn_body_mask(train_motor, train_images, query_motor, k, ranges, threshold)``.

    -> (Q, h, w, 3) bool: each joint mapped to [-1, 1] by its range, the k nearest training postures
    of each query, the sample variance (ddof=1) of their images in [0, 1] units, body where <= T.
    Reference: ``variance.knn_conditional_variance(..., at=query_motor, ranges=ranges) <= threshold``.
    """
    ex = _Exercise("8.1")
    axis_hint = Hint(
        "take the variance over the k neighbours of each query, not over the queries.",
        "reduce axis 1 of the (Q, k, h, w, 3) neighbour images.",
    )
    ranges_hint = Hint(
        "map each joint to [-1, 1] by its range first, the training and the query postures alike; then "
        "take the k nearest.",
        "a joint of range (lo, hi) maps to 2 * (m - lo) / (hi - lo) - 1.",
    )
    for case, motor, imgs, query, k, ranges, t in _knn_mask_cases():
        got = ex.call(student, (motor, imgs, query, k, ranges, t), case)
        var = knn_conditional_variance(motor, imgs, k, ranges=ranges, at=query)
        expected = var <= t
        var64 = _knn_var_at(motor, imgs, query, k, ranges)
        data_range = list(zip(motor.min(0), motor.max(0)))
        d = motor.shape[1]
        mistakes = [
            (
                _knn_var_at(motor, imgs, query, k, ranges, scale=1.0) <= t,
                "the images are uint8 (0-255): scale them to [0, 1] (divide by 255) before taking the "
                "variance, so that it is in the threshold's units.",
            ),
            (
                var64 * (k - 1) / k <= t,
                "that is the population variance (ddof=0); use the sample variance, ddof=1, as in lesson 01.",
            ),
            (_knn_var_at(motor, imgs, query, k, [(-1.0, 1.0)] * d) <= t, ranges_hint),
            (_knn_var_at(motor, imgs, query, k, data_range) <= t, ranges_hint),
            (var64 < t, "use <=: a component whose variance equals the threshold is body."),
            (var64 > t, "the comparison is reversed: the body is where the variance is LOW, <= threshold."),
            (
                _knn_var_at(motor, imgs, query, k, ranges, axis=0) <= t if len(query) == k else None,
                axis_hint,
            ),
        ]
        q, h, w, c = expected.shape
        shape_hints = {
            (q, h, w): "keep the last axis: R, G and B are separate components, (Q, h, w, 3).",
            imgs.shape: "one mask per query posture, from its k nearest training postures: (Q, h, w, 3).",
            (k, h, w, c): axis_hint,
        }
        ex.compare(
            got,
            expected,
            case,
            "the body mask",
            mistakes=mistakes,
            dtype="bool",
            shape_hints=shape_hints,
            dtype_hint="compare the variance with the threshold: that gives bools.",
        )
    _correct(
        "knn_body_mask finds each new posture's k nearest training postures and calls body the components "
        "whose variance over their images is at most T."
    )


def _reach_cases():
    """(description, n, match, target) for exercise 8.2; hand-checkable first, then a random curve."""
    n4 = np.array([1000, 2000, 4000, 8000])
    up = np.array([0.2, 0.4, 0.6, 0.8])
    rng = np.random.default_rng(82)
    n_r = 2 ** np.arange(7, 14)
    m_r = np.sort(rng.uniform(0.05, 0.9, len(n_r)))
    m_r[0] = np.nan
    return [
        ("n = 1000, 2000, 4000, 8000 with mask matches 0.2, 0.4, 0.6, 0.8 and target 0.5", n4, up, 0.5),
        ("the same curve, target 0.4 (reached exactly at 2000)", n4, up, 0.4),
        ("the same curve, target 0.9 (never reached)", n4, up, 0.9),
        ("the same curve, target 0.1 (already reached at 1000)", n4, up, 0.1),
        (
            "n = 1000, 2000, 4000, 8000 with mask matches 0.2, 0.6, 0.5, 0.8 (not monotone) and target 0.55",
            n4,
            np.array([0.2, 0.6, 0.5, 0.8]),
            0.55,
        ),
        (
            "n = 1000, 2000, 4000 with mask matches NaN (no body mode), 0.8, 0.9 and target 0.4",
            n4[:3],
            np.array([np.nan, 0.8, 0.9]),
            0.4,
        ),
        (
            f"a random curve over n = 128 ... 8192 (NaN first), target {_fmt(float(np.nanmean(m_r)))}",
            n_r,
            m_r,
            float(np.nanmean(m_r)),
        ),
    ]


def samples_to_reach(student) -> None:
    """Check exercise 8.2: ``samples_to_reach(n, match, target)`` -> float or None.

    The first point at or above ``target`` (NaN counting as 0), interpolated linearly in log2(n)
    from the point before it; n[0] when the first point reaches it; None when none does.
    Reference: ``experiments.sample_efficiency.samples_to_reach``.
    """
    ex = _Exercise("8.2")
    interpolate = Hint(
        "interpolate between the last point below the target and the first at or above it, linearly "
        "in log2(n) (the plot's x axis).",
        _LOG_STEP,
    )
    for case, n, match, target in _reach_cases():
        got = ex.call(student, (n, match, target), case)
        expected = sample_efficiency.samples_to_reach(n, match, target)
        if expected is None:
            if got is not None:
                ex.fail(
                    f"on {case} it returned {_fmt(got) if np.isscalar(got) else _kind(got)}, but no point "
                    "reaches the target. Hint: return None when the curve never reaches it."
                )
            continue
        if got is None:
            ex.fail(
                f"on {case} it returned None, but the curve reaches the target: expected {_fmt(expected)}."
            )
        m0 = np.nan_to_num(match, nan=0.0)
        i = int(np.flatnonzero(m0 >= target)[0])
        mistakes = []
        if np.isnan(match).any():
            kept = ~np.isnan(match)
            nan_hint = Hint(
                "a run with no body mode (NaN) counts as a mask match of 0, as the plot draws it.",
                "replace the NaNs by 0 before comparing with the target (numpy has a function for it).",
            )
            mistakes += [
                (np.nan, nan_hint),
                (sample_efficiency.samples_to_reach(n[kept], match[kept], target), nan_hint),
            ]
        mistakes += [(float(n[i]), interpolate), (float(n[i - 1]) if i else None, interpolate)]
        if i:
            f = (target - m0[i - 1]) / (m0[i] - m0[i - 1])
            log_hint = Hint("interpolate on a log2 scale (the plot's x axis), not in n.", _LOG_STEP)
            mistakes.append((n[i - 1] + f * (n[i] - n[i - 1]), log_hint))
        last = np.flatnonzero((m0[1:] >= target) & (m0[:-1] < target))
        if last.size > 1:
            mistakes.append(
                (
                    sample_efficiency.samples_to_reach(n[last[-1] :], match[last[-1] :], target),
                    "the fewest samples: the FIRST point at or above the target, not the last crossing.",
                )
            )

        def diagnose(arr, i=i):
            if i == 0:
                return "when the first point already reaches the target, return n[0]."
            return None

        ex.compare(
            got, expected, case, "the number of samples", mistakes=mistakes, rtol=1e-6, diagnose=diagnose
        )
    _correct(
        "samples_to_reach finds where a curve first reaches the target, interpolated on the log2 scale of n."
    )
