"""The checks of lesson 01: variance reasoning (Eq. 1)."""

from __future__ import annotations

import numpy as np

from bodyimage_lite.checks.feedback import (
    Hint,
    _correct,
    _Exercise,
)
from bodyimage_lite.variance import knn_conditional_variance


def _knn_var(
    motor: np.ndarray, sensors: np.ndarray, k: int, ddof: int = 1, skip_self: bool = False, axis: int = 1
):
    """Brute-force kNN variance (for the typical mistakes; the reference is the package's)."""
    dist = np.linalg.norm(motor[:, None, :] - motor[None, :, :], axis=-1)
    order = np.argsort(dist, axis=1, kind="stable")
    idx = order[:, 1 : k + 1] if skip_self else order[:, :k]
    return sensors[idx].var(axis=axis, ddof=ddof)


def knn_variance(student) -> None:
    """Check exercise 1.1: ``knn_variance(motor, sensors, k)``.

    motor (N, d) float in [-1, 1], sensors (N, S) float -> (N, S): the sample variance (ddof=1) of each
    component over the k nearest samples in motor space (Euclidean), each sample one of its own k.
    Reference: ``variance.knn_conditional_variance(motor, sensors, k=k, ranges=[(-1, 1)] * d)``.
    """
    ex = _Exercise("1.1")
    motor = np.array([[-1.0], [-0.9], [0.9], [1.0]])
    sensors = np.array([[0.0, 1.0, 5.0], [2.0, 1.0, 5.0], [10.0, 3.0, 6.0], [14.0, 5.0, 9.0]])
    rng = np.random.default_rng(11)
    cases = [
        (
            "the 4-sample example (motor [-1, -0.9, 0.9, 1], sensors [[0, 1, 5], [2, 1, 5], [10, 3, 6], "
            "[14, 5, 9]], k=2)",
            motor,
            sensors,
            2,
        ),
        ("the same 4 samples with k=4 (every sample is a neighbour of every sample)", motor, sensors, 4),
        (
            "a random case (40 samples, 3 joints, 4 sensor components, k=5)",
            rng.uniform(-1, 1, (40, 3)),
            rng.normal(0.5, 0.2, (40, 4)),
            5,
        ),
    ]
    axis_hint = Hint(
        "take the variance over the k neighbours of each sample, not over its sensor components.",
        "index the sensors with the neighbours' indices, shape (N, k, S), and reduce the neighbours' axis, 1.",
    )
    sorted_hint = Hint(
        "the neighbours must be which samples are nearest, their indices: sorting the distances "
        "themselves loses which samples they belong to.",
        "take the indices that would sort each row of distances (numpy's argsort).",
    )
    for case, m, s, k in cases:
        got = ex.call(student, (m, s, k), case, error_hints=[("integer", sorted_hint)])
        expected = knn_conditional_variance(m, s, k=k, ranges=[(-1.0, 1.0)] * m.shape[1])
        (n, c), all_var = s.shape, s.var(axis=0, ddof=1)
        mistakes = [
            (
                expected * (k - 1) / k,
                "that is the population variance (ddof=0); Eq. 1 is estimated with the "
                "sample variance, ddof=1 (divide by k - 1).",
            ),
            (
                _knn_var(m, s, k, skip_self=True) if k < n else None,
                "each sample counts itself as one of its k neighbours (its distance to itself is 0).",
            ),
            (
                np.broadcast_to(all_var, s.shape),
                "that is the variance over all samples; take it over each "
                "sample's k nearest neighbours only.",
            ),
            (_knn_var(m, s, k, axis=2) if k == c else None, axis_hint),
        ]
        shape_hints = {
            (n, k): axis_hint,
            (k, c): axis_hint,
            (n,): axis_hint,
            (c,): "return one variance per sample and component, (N, S), over each sample's neighbours.",
        }
        ex.compare(
            got,
            expected,
            case,
            "the variance",
            mistakes=mistakes,
            rtol=1e-4,
            atol=1e-6,
            dtype="float",
            shape_hints=shape_hints,
        )
    _correct(
        "knn_variance gives the sample variance of each component over each sample's k nearest motor "
        "states, itself included."
    )


def body_from_variance(student) -> None:
    """Check exercise 1.2: ``body_from_variance(variance, threshold)``.

    variance (N, S) -> (S,) bool: body where the component's mean variance over the samples is <= threshold.
    """
    ex = _Exercise("1.2")
    hand = np.array([[0.01, 0.125, 0.5, 0.0], [0.02, 0.375, 0.6, 0.5], [0.03, 0.25, 0.7, 0.1]])
    rng = np.random.default_rng(12)
    rand = rng.gamma(2.0, 0.02, (50, 20)) * rng.uniform(0.2, 3.0, 20)
    cases = [
        ("the 3 x 4 example (column means 0.02, 0.25, 0.6, 0.2) with threshold 0.25", hand, 0.25),
        (
            "a random case (50 samples, 20 components) with the median column mean as threshold",
            rand,
            float(np.median(rand.mean(axis=0))),
        ),
    ]
    for case, v, t in cases:
        got = ex.call(student, (v, t), case)
        mean = v.mean(axis=0)
        expected = mean <= t
        reversed_hint = (
            "the comparison is reversed: the body is where the variance is LOW, mean <= threshold."
        )
        average_hint = Hint(
            "average the variance over the samples first, then compare the averages with the threshold.",
            "the samples are axis 0 of variance (N, S): one mean per component.",
        )
        mistakes = [
            (mean < t, "use <=: a component whose mean variance equals the threshold is body."),
            (mean >= t, reversed_hint),
            (mean > t, reversed_hint),
            ((v <= t).all(axis=0), average_hint),
            ((v <= t).any(axis=0), average_hint),
        ]
        shape_hints = {v.shape: average_hint, (len(v),): "average over axis 0 (the samples), not axis 1."}
        ex.compare(
            got,
            expected,
            case,
            "the body mask",
            mistakes=mistakes,
            dtype="bool",
            shape_hints=shape_hints,
            dtype_hint="compare the mean variance with the threshold: that gives bools.",
        )
    _correct(
        "body_from_variance marks a component as body where its mean conditional variance is at most "
        "the threshold."
    )


def samples_needed(student) -> None:
    """Check exercise 1.3: ``samples_needed(n_ref, d_ref, d)`` -> n_ref ** (d / d_ref), a float."""
    ex = _Exercise("1.3")
    cases = [(100, 2, 4), (8000, 4, 6), (350, 3, 5)]
    for n, d_ref, d in cases:
        case = f"n_ref={n}, d_ref={d_ref}, d={d}"
        got = ex.call(student, (n, d_ref, d), case)
        mistakes = [
            (
                n * d / d_ref,
                "the neighbour distance scales as n ** (-1 / d): keeping it equal between d_ref and d "
                "gives a power of n_ref, not a product.",
            ),
            (
                n ** (d_ref / d),
                "the exponent is upside down: more joints must need more samples, not fewer.",
            ),
            (n**d / d_ref, "mind the brackets: the whole ratio of the dimensions is the exponent."),
        ]
        ex.compare(got, n ** (d / d_ref), case, "the number of samples", mistakes=mistakes, rtol=1e-9)
    _correct("samples_needed grows as n_ref ** (d / d_ref): each extra joint multiplies the data needed.")
