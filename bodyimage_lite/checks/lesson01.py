"""The checks of lesson 01: variance reasoning (Eq. 1)."""

from __future__ import annotations

import numpy as np

from bodyimage_lite.checks.feedback import Case, Hint, Result, _correct, _Exercise
from bodyimage_lite.variance import knn_conditional_variance


def _knn_var(
    motor: np.ndarray,
    sensors: np.ndarray,
    k: int,
    ddof: int = 1,
    skip_self: bool = False,
    axis: int = 1,
    sort_values: bool = False,
):
    """Brute-force kNN variance (for the typical mistakes; the reference is the package's).

    ``sort_values``: index with the sorted distances themselves instead of their order (raises, as
    the student's code does)."""
    dist = np.linalg.norm(motor[:, None, :] - motor[None, :, :], axis=-1)
    order = np.sort(dist, axis=1) if sort_values else np.argsort(dist, axis=1, kind="stable")
    idx = order[:, 1 : k + 1] if skip_self else order[:, :k]
    return sensors[idx].var(axis=axis, ddof=ddof)


_AXIS = Hint(
    "take the variance over the k neighbours of each sample, not over its sensor components.",
    "the axis you reduce: the neighbours' axis of the N by k by S neighbour array.",
)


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
        Case(
            "the 4-sample example (motor [-1, -0.9, 0.9, 1], sensors [[0, 1, 5], [2, 1, 5], [10, 3, 6], "
            "[14, 5, 9]], k=2)",
            (motor, sensors, 2),
        ),
        Case(
            "the same 4 samples with k=4 (every sample is a neighbour of every sample)", (motor, sensors, 4)
        ),
        Case(
            "the same 4 samples with k=3 (3 sensor components)",
            (motor, sensors, 3),
        ),
        Case(
            "a random case (40 samples, 3 joints, 4 sensor components, k=5)",
            (rng.uniform(-1, 1, (40, 3)), rng.normal(0.5, 0.2, (40, 4)), 5),
        ),
    ]
    mistakes = [
        (
            lambda m, s, k: _knn_var(m, s, k, ddof=0),
            Hint(
                "that is the population variance; Eq. 1 is estimated with the sample variance, which "
                "divides by one less than the number of neighbours.",
                "the degrees of freedom of the variance: ddof=1.",
            ),
        ),
        (
            lambda m, s, k: _knn_var(m, s, k, skip_self=True),
            Hint(
                "each sample counts itself as one of its k neighbours: its distance to itself is 0.",
                "the slice of the sorted neighbours: it starts at the first one, the sample itself.",
            ),
        ),
        (
            lambda m, s, k: np.broadcast_to(s.var(axis=0, ddof=1), s.shape),
            Hint(
                "that is the variance over all samples; take it over each sample's k nearest neighbours only.",
                "the array you take the variance of: the sensors of each sample's neighbours.",
            ),
        ),
        (lambda m, s, k: _knn_var(m, s, k, axis=2), _AXIS),
        (lambda m, s, k: _knn_var(m, s, k, axis=0), _AXIS),
        (
            lambda m, s, k: _knn_var(m, s, k, sort_values=True),
            Hint(
                "the neighbours must be which samples are nearest, their indices: sorting the distances "
                "themselves loses which samples they belong to.",
                "the sort: numpy's argsort gives the order, sort gives the values.",
            ),
        ),
    ]
    ex.check(
        student,
        cases,
        lambda m, s, k: knn_conditional_variance(m, s, k=k, ranges=[(-1.0, 1.0)] * m.shape[1]),
        Result("the variance", "float", rtol=1e-6, atol=1e-9, cond=1e3),
        mistakes,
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
    square = rng.gamma(2.0, 0.02, (6, 6))
    cases = [
        Case("the 3 x 4 example (column means 0.02, 0.25, 0.6, 0.2) with threshold 0.25", (hand, 0.25)),
        Case(
            "a random case (50 samples, 20 components) with the median column mean as threshold",
            (rand, float(np.median(rand.mean(axis=0)))),
        ),
        Case(
            "a random 6 x 6 case with the median column mean as threshold",
            (square, float(np.median(square.mean(axis=0)))),
        ),
    ]
    reversed_hint = Hint(
        "the comparison is reversed: the body is where the variance is LOW, at most the threshold.",
        "the direction of the comparison with the threshold.",
    )
    average = Hint(
        "average the variance over the samples first, then compare the averages with the threshold.",
        "the samples are axis 0 of the variance, N by S: one mean per component.",
    )
    mistakes = [
        (
            lambda v, t: v.mean(axis=0) < t,
            Hint(
                "a component whose mean variance equals the threshold is body too: at most, not below.",
                "the comparison: strict where it should include equality.",
            ),
        ),
        (lambda v, t: v.mean(axis=0) >= t, reversed_hint),
        (lambda v, t: v.mean(axis=0) > t, reversed_hint),
        (lambda v, t: v <= t, average),
        (lambda v, t: (v <= t).all(axis=0), average),
        (lambda v, t: (v <= t).any(axis=0), average),
        (
            lambda v, t: v.mean(axis=1) <= t,
            Hint(
                "average over the samples, the first axis, not over the components.",
                "the axis of the mean: 0, the samples.",
            ),
        ),
    ]
    ex.check(
        student,
        cases,
        lambda v, t: v.mean(axis=0) <= t,
        Result("the body mask", "bool"),
        mistakes,
    )
    _correct(
        "body_from_variance marks a component as body where its mean conditional variance is at most "
        "the threshold."
    )


def samples_needed(student) -> None:
    """Check exercise 1.3: ``samples_needed(n_ref, d_ref, d)`` -> n_ref ** (d / d_ref), a float."""
    ex = _Exercise("1.3")
    cases = [
        Case(f"n_ref={n}, d_ref={d_ref}, d={d}", (n, d_ref, d))
        for n, d_ref, d in [(100, 2, 4), (8000, 4, 6), (350, 3, 5), (50, 3, 2)]
    ]
    mistakes = [
        (
            lambda n, dr, d: n * d / dr,
            Hint(
                "the neighbour distance scales as a power of n: keeping it equal between the two "
                "numbers of dimensions gives a power of the reference number of samples, not a product.",
                "the operation between n_ref and the ratio of the dimensions: a power.",
            ),
        ),
        (
            lambda n, dr, d: n ** (dr / d),
            Hint(
                "the exponent is upside down: more joints must need more samples, not fewer.",
                "the ratio in the exponent: d over d_ref.",
            ),
        ),
        (
            lambda n, dr, d: n**d / dr,
            Hint(
                "mind the order of operations: the whole ratio of the dimensions is the exponent.",
                "the brackets around the exponent.",
            ),
        ),
    ]
    # rtol: the power is well conditioned (relative error d / d_ref times that of n_ref, i.e. none)
    ex.check(
        student,
        cases,
        lambda n, dr, d: n ** (d / dr),
        Result("the number of samples", rtol=1e-9, cond=30),
        mistakes,
    )
    _correct("samples_needed grows as n_ref ** (d / d_ref): each extra joint multiplies the data needed.")
