"""The checks of lesson 08: how much babbling."""

from __future__ import annotations

import numpy as np

from bodyimage_lite.checks.feedback import Case, Hint, Maybe, Result, _correct, _Exercise, _fmt
from bodyimage_lite.config import ARM
from bodyimage_lite.experiments import sample_efficiency
from bodyimage_lite.variance import knn_conditional_variance


def _knn_var_at(train_motor, images, query, k, ranges, scale=1 / 255, ddof=1, axis=1, skip=0, std=False):
    """Brute-force kNN variance at other postures, each joint mapped by ``ranges``, in float64 (the
    reference, and with other arguments the mistakes: ``skip`` nearest neighbours left out, ``std``
    the standard deviation instead)."""
    lo, hi = np.asarray(ranges, np.float64).T

    def norm(m):
        return 2 * (np.asarray(m, np.float64) - lo) / (hi - lo) - 1

    dist = np.linalg.norm(norm(query)[:, None] - norm(train_motor)[None], axis=-1)
    idx = np.argsort(dist, axis=1, kind="stable")[:, skip : k + skip]
    spread = (images[idx].astype(np.float64) * scale).var(axis=axis, ddof=ddof)
    return np.sqrt(spread) if std else spread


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
    Reference: the same in float64 (``variance.knn_conditional_variance(..., at=query_motor,
    ranges=ranges) <= threshold`` computes it in float32).
    """
    ex = _Exercise("8.1")
    ranges_hint = Hint(
        "map each joint to minus one to one by its range first, the training and the query postures "
        "alike; then take the k nearest.",
        "the postures you measure distances between: each joint shifted by its range's low end and "
        "scaled by the range's width.",
    )
    reversed_hint = Hint(
        "the comparison is reversed: the body is where the variance is LOW, at most the threshold.",
        "the direction of the comparison with the threshold.",
    )
    var = _knn_var_at
    mistakes = [
        (
            lambda m, i, q, k, r, t: var(m, i, q, k, r, scale=1.0) <= t,
            Hint(
                "the images are uint8, 0 to 255: scale them to 0 to 1 before taking the variance, so that "
                "it is in the threshold's units.",
                "the images' scale, before the variance: one 255th.",
            ),
        ),
        (
            lambda m, i, q, k, r, t: var(m, i, q, k, r, ddof=0) <= t,
            Hint(
                "that is the population variance; use the sample variance, as in lesson 01.",
                "the degrees of freedom of the variance: ddof=1.",
            ),
        ),
        (
            lambda m, i, q, k, r, t: var(m, i, q, k, r, std=True) <= t,
            Hint(
                "the threshold is on the variance, not on the standard deviation.",
                "the statistic of the neighbours' images: their variance.",
            ),
        ),
        (
            lambda m, i, q, k, r, t: var(m, i, q, k, r, skip=1) <= t,
            Hint(
                "a new posture is not one of the training postures: its nearest training posture is a "
                "neighbour like the others, none is left out as in lesson 01's itself.",
                "the slice of the sorted neighbours: the first k.",
            ),
        ),
        (lambda m, i, q, k, r, t: var(m, i, q, k, [(-1.0, 1.0)] * m.shape[1]) <= t, ranges_hint),
        (lambda m, i, q, k, r, t: var(m, i, q, k, list(zip(m.min(0), m.max(0)))) <= t, ranges_hint),
        (
            lambda m, i, q, k, r, t: var(m, i, q, k, r) < t,
            Hint(
                "a component whose variance equals the threshold is body too: at most, not below.",
                "the comparison: strict where it should include equality.",
            ),
        ),
        (lambda m, i, q, k, r, t: var(m, i, q, k, r) > t, reversed_hint),
        (lambda m, i, q, k, r, t: var(m, i, q, k, r) >= t, reversed_hint),
        (
            lambda m, i, q, k, r, t: var(m, i, q, k, r, axis=0) <= t,
            Hint(
                "take the variance over the k neighbours of each query, not over the queries.",
                "the axis you reduce: the neighbours' axis, the second of the neighbour images.",
            ),
        ),
        (
            lambda m, i, q, k, r, t: (var(m, i, q, k, r) <= t).all(-1),
            Hint(
                "keep the last axis: R, G and B are separate components.",
                "the last step: no reduction over the channels.",
            ),
        ),
    ]
    ex.check(
        student,
        [Case(text, tuple(args)) for text, *args in _knn_mask_cases()],
        lambda m, i, q, k, r, t: var(m, i, q, k, r) <= t,
        Result("the body mask", "bool"),
        mistakes,
    )
    _correct(
        "knn_body_mask finds each new posture's k nearest training postures and calls body the components "
        "whose variance over their images is at most T."
    )


def _reach_cases() -> list[Case]:
    """The cases of exercise 8.2; hand-checkable first, then the lesson's grid and a random curve."""
    n4 = np.array([1000, 2000, 4000, 8000])
    up = np.array([0.2, 0.4, 0.6, 0.8])
    rng = np.random.default_rng(82)
    n_r = 2 ** np.arange(7, 14)
    m_r = np.sort(rng.uniform(0.05, 0.9, len(n_r)))
    m_r[0] = np.nan
    lesson = np.array([250, 1000, 4000, 16000])  # the lesson's grid: n grows 4-fold
    return [
        Case("n = 1000, 2000, 4000, 8000 with mask matches 0.2, 0.4, 0.6, 0.8 and target 0.5", (n4, up, 0.5)),
        Case("the same curve, target 0.4 (reached exactly at 2000)", (n4, up, 0.4)),
        Case("the same curve, target 0.9 (never reached)", (n4, up, 0.9)),
        Case("the same curve, target 0.1 (already reached at 1000)", (n4, up, 0.1)),
        Case("the same curve, target 0.2 (reached exactly at 1000)", (n4, up, 0.2)),
        Case("the same curve, target 0.8 (reached exactly at the last point, 8000)", (n4, up, 0.8)),
        Case(
            "n = 1000, 2000, 4000, 8000 with mask matches 0.2, 0.6, 0.5, 0.8 (not monotone) and target 0.55",
            (n4, np.array([0.2, 0.6, 0.5, 0.8]), 0.55),
        ),
        Case(
            "n = 1000, 2000, 4000 with mask matches NaN (no body mode), 0.8, 0.9 and target 0.4",
            (n4[:3], np.array([np.nan, 0.8, 0.9]), 0.4),
        ),
        Case(
            "the lesson's n = 250, 1000, 4000, 16000 with mask matches NaN, 0.3, 0.5, 0.7 and target 0.6",
            (lesson, np.array([np.nan, 0.3, 0.5, 0.7]), 0.6),
        ),
        Case(
            f"a random curve over n = 128 ... 8192 (NaN first), target {_fmt(float(np.nanmean(m_r)))}",
            (n_r, m_r, float(np.nanmean(m_r))),
        ),
    ]


def _reach(n, match, target, log=True, nan=0.0, interpolate="log", first_index=True, last=False, none=None):
    """:func:`sample_efficiency.samples_to_reach` and its typical mistakes: ``log=False`` interpolates
    in n; ``nan``: what a NaN counts as (None: dropped); ``interpolate``: "log", "unit step" (the step
    in log2 n taken as 1), "none" (the first n reached), "before" (the point before it);
    ``first_index=False``: interpolates from index -1 when the first point reaches the target;
    ``last``: the last crossing; ``none``: what comes back when no point reaches the target."""
    n, m = np.asarray(n, np.float64), np.asarray(match, np.float64)
    if nan is None:
        n, m = n[~np.isnan(m)], m[~np.isnan(m)]
    elif not np.isnan(nan):
        m = np.nan_to_num(m, nan=nan)
    hit = np.flatnonzero(m >= target)
    if last:
        ups = np.flatnonzero((m[1:] >= target) & (m[:-1] < target)) + 1
        hit = ups[-1:] if ups.size else hit
    if not hit.size:
        return none
    i = int(hit[0])
    if i == 0 and first_index:
        return float(n[0])
    if interpolate == "none":
        return float(n[i])
    if interpolate == "before":
        return float(n[i - 1])
    f = (target - m[i - 1]) / (m[i] - m[i - 1])
    if not log:
        return float(n[i - 1] + f * (n[i] - n[i - 1]))
    step = 1.0 if interpolate == "unit step" else np.log2(n[i]) - np.log2(n[i - 1])
    return float(2 ** (np.log2(n[i - 1]) + f * step))


def samples_to_reach(student) -> None:
    """Check exercise 8.2: ``samples_to_reach(n, match, target)`` -> float or None.

    The first point at or above ``target`` (NaN counting as 0), interpolated linearly in log2(n)
    from the point before it; n[0] when the first point reaches it; None when none does.
    Reference: ``experiments.sample_efficiency.samples_to_reach``.
    """
    ex = _Exercise("8.2")
    interpolate = Hint(
        "interpolate between the last point below the target and the first at or above it, linearly "
        "in the logarithm of n to base 2, the plot's x axis.",
        "the value you return: the point the line between those two points reaches at the target.",
    )
    nan_hint = Hint(
        "a run with no body mode, NaN, counts as a mask match of 0, as the plot draws it.",
        "the NaNs: replace them by 0 before comparing with the target; numpy has a function for it.",
    )
    none_hint = Hint(
        "return None when the curve never reaches the target.",
        "the value returned when no point reaches it.",
    )
    mistakes = [
        (
            lambda n, m, t: _reach(n, m, t, log=False),
            Hint(
                "interpolate on the logarithmic scale of n, base 2, the plot's x axis, not in n itself.",
                "where you interpolate: between the logs of the two n, then back with a power of 2.",
            ),
        ),
        (
            lambda n, m, t: _reach(n, m, t, interpolate="unit step"),
            Hint(
                "the step between two points on the logarithmic scale is not always 1: the lesson's n grow 4-fold.",
                "the step you scale by the fraction: the difference of the two logs.",
            ),
        ),
        (lambda n, m, t: _reach(n, m, t, interpolate="none"), interpolate),
        (lambda n, m, t: _reach(n, m, t, interpolate="before"), interpolate),
        (lambda n, m, t: _reach(n, m, t, nan=np.nan), nan_hint),
        (lambda n, m, t: _reach(n, m, t, nan=None), nan_hint),
        (lambda n, m, t: _reach(n, m, t, none=0.0), none_hint),
        (lambda n, m, t: _reach(n, m, t, none=np.nan), none_hint),
        (
            lambda n, m, t: _reach(n, m, t, last=True),
            Hint(
                "the fewest samples: the FIRST point at or above the target, not the last crossing.",
                "which crossing you take: the first.",
            ),
        ),
        (
            lambda n, m, t: _reach(n, m, t, first_index=False),
            Hint(
                "when the first point already reaches the target, there is no point before it: the answer "
                "is its n.",
                "the case of the first index: return the first n.",
            ),
        ),
    ]
    ex.check(
        student,
        _reach_cases(),
        sample_efficiency.samples_to_reach,
        Maybe(Result("the number of samples", rtol=1e-9, cond=100), "no point reaches the target"),
        mistakes,
    )
    _correct(
        "samples_to_reach finds where a curve first reaches the target, interpolated on the log2 scale of n."
    )
