"""The checks of lesson 04: the threshold."""

from __future__ import annotations

import functools
import math

import numpy as np
from sklearn.mixture import GaussianMixture

from bodyimage_lite.checks.feedback import (
    Hint,
    _correct,
    _Exercise,
)


def _scan_crossing(weights, means, stds, n: int = 200_001) -> float | None:
    """Brute force: scan a fine grid between the means for where the weighted log-densities cross."""
    w, m, s = (np.asarray(a, np.float64).ravel() for a in (weights, means, stds))
    lo, hi = np.argsort(m)
    x = np.linspace(m[lo], m[hi], n)[:, None]
    logp = np.log(w) - np.log(s) - 0.5 * ((x - m) / s) ** 2  # (n, 2)
    d = logp[:, lo] - logp[:, hi]  # > 0 where the low component wins
    change = np.nonzero((d[:-1] > 0) & (d[1:] <= 0))[0]
    if change.size == 0:
        return None
    i = change[0]
    return float(x[i, 0] - d[i] * (x[i + 1, 0] - x[i, 0]) / (d[i + 1] - d[i]))


def _quadratic_roots(weights, means, stds, normalised: bool = True) -> list[float]:
    """All real T where w1 N(T; m1, s1) = w2 N(T; m2, s2); ``normalised=False`` drops the 1/s factors."""
    (w1, w2), (m1, m2), (s1, s2) = (np.asarray(a, np.float64).ravel() for a in (weights, means, stds))
    a = 1 / (2 * s2**2) - 1 / (2 * s1**2)
    b = m1 / s1**2 - m2 / s2**2
    c = (
        m2**2 / (2 * s2**2)
        - m1**2 / (2 * s1**2)
        + math.log(w1 / w2)
        + (math.log(s2 / s1) if normalised else 0.0)
    )
    if abs(a) < 1e-12 * (abs(b) + abs(c) + 1e-300):
        return [-c / b] if b != 0 else []
    disc = b * b - 4 * a * c
    if disc < 0:
        return []
    return [(-b - math.sqrt(disc)) / (2 * a), (-b + math.sqrt(disc)) / (2 * a)]


def equal_posterior_threshold(student) -> None:
    """Check exercise 4.1: ``equal_posterior_threshold(weights, means, stds)``.

    Two components (arrays of 2, any order) -> float T between the means where
    w1 N(T; m1, s1) = w2 N(T; m2, s2). Compared with a brute-force scan between the means.
    """
    ex = _Exercise("4.1")
    imprecise = 0.0  # the largest deviation a grid search left, as a share of the means' distance
    rng = np.random.default_rng(41)
    rand = (np.r_[0.35, 0.65], rng.uniform(0.0, 1.0, 2) + np.r_[0.0, 0.6], rng.uniform(0.05, 0.2, 2))
    cases = [
        ("weights (0.5, 0.5), means (0, 1), stds (0.2, 0.2)", ([0.5, 0.5], [0.0, 1.0], [0.2, 0.2])),
        ("weights (0.8, 0.2), means (0, 1), stds (0.25, 0.25)", ([0.8, 0.2], [0.0, 1.0], [0.25, 0.25])),
        (
            "weights (0.7, 0.3), means (0.2, 0.03), stds (0.06, 0.01): the high component first",
            ([0.7, 0.3], [0.2, 0.03], [0.06, 0.01]),
        ),
        (
            # the larger root is then outside the means: "take the larger root" is caught here
            "weights (0.5, 0.5), means (0, 1), stds (0.5, 0.1): the narrow component has the higher mean",
            ([0.5, 0.5], [0.0, 1.0], [0.5, 0.1]),
        ),
        (
            "a random pair: weights ({:.4g}, {:.4g}), means ({:.4g}, {:.4g}), stds ({:.4g}, {:.4g})".format(
                *np.concatenate(rand)
            ),
            rand,
        ),
    ]
    for case, params in cases:
        w, m, s = (np.asarray(a, np.float64) for a in params)
        got = ex.call(student, (w, m, s), case)
        expected = _scan_crossing(w, m, s)
        lo, hi = sorted(m)
        equal_w = [0.5, 0.5]
        mistakes = [
            (r, "the quadratic's other root lies outside the means: take the one between them.")
            for r in _quadratic_roots(w, m, s)
            if not lo <= r <= hi
        ]
        mistakes += [
            (r, "the weights matter: the heavier component pushes T towards the lighter one's mean.")
            for r in _quadratic_roots(equal_w, m, s)
        ]
        mistakes += [
            (r, "the Gaussian density has a factor 1 / std in front: a wider component is also lower.")
            for r in _quadratic_roots(w, m, s, normalised=False)
        ]
        mistakes += [
            (r, "the stds matter: each Gaussian's exponent is -(T - mean)^2 / (2 std^2).")
            for r in _quadratic_roots(w, m, np.ones(2))
        ]
        mistakes += [
            (
                (lo + hi) / 2,
                "T is the midpoint of the means only when the weights and the stds are equal: "
                "solve w1 N(T; m1, s1) = w2 N(T; m2, s2).",
            )
        ]
        # A grid search (the authors' code scans 1000 points) is right to within its step: accepted,
        # and said so below, where the closed form would be exact.
        try:
            off = abs(float(got) - expected) if np.ndim(got) == 0 else np.inf
        except (TypeError, ValueError):
            off = np.inf  # not a number: compare() says what came back
        if 1e-6 * (hi - lo) < off <= (hi - lo) / 500:
            imprecise = max(imprecise, off / (hi - lo))
            continue
        ex.compare(got, expected, case, "T", mistakes=mistakes, rtol=0.0, atol=1e-6 * (hi - lo))
    if imprecise:
        _correct(
            "equal_posterior_threshold finds the crossing, to within "
            f"{imprecise:.1e} of the distance between the means: the precision of a grid search. "
            "The closed form (the quadratic) gives it exactly; a finer grid or a root finder gets closer."
        )
        return
    _correct(
        "equal_posterior_threshold finds the point between the means where the weighted densities are equal."
    )


@functools.lru_cache(maxsize=1)
def _gmm_cases() -> list[tuple[str, np.ndarray, float, float, float | None]]:
    """(description, errors, reference T, midpoint of the fitted means, T with the variances taken
    for standard deviations) for the 4.2 check, computed once."""
    rng = np.random.default_rng(42)
    specs = [
        (
            "3000 errors in a flat array: 20 % N(0.03, 0.01), 80 % N(0.2, 0.06)",
            (3000,),
            0.2,
            (0.03, 0.01),
            (0.2, 0.06),
        ),
        (
            "errors of shape (10, 6, 8, 3): 30 % N(0.05, 0.02), 70 % N(0.3, 0.08)",
            (10, 6, 8, 3),
            0.3,
            (0.05, 0.02),
            (0.3, 0.08),
        ),
    ]
    out = []
    for case, shape, body, (m1, s1), (m2, s2) in specs:
        n = int(np.prod(shape))
        n_body = round(body * n)
        e = np.r_[rng.normal(m1, s1, n_body), rng.normal(m2, s2, n - n_body)]
        e = np.clip(rng.permutation(e), 0.0, None).reshape(shape)
        gmm = GaussianMixture(n_components=2, n_init=5, random_state=0).fit(e.reshape(-1, 1))
        means = gmm.means_.ravel()
        t = _scan_crossing(gmm.weights_, means, np.sqrt(gmm.covariances_.ravel()))
        t_var = _scan_crossing(gmm.weights_, means, gmm.covariances_.ravel())
        out.append((case, e, t, float(means.mean()), t_var))
    return out


def gmm_threshold(student) -> None:
    """Check exercise 4.2: ``gmm_threshold(errors)``.

    errors any shape -> T: ``GaussianMixture(n_components=2, n_init=5, random_state=0)`` on
    errors.reshape(-1, 1), then the equal-posterior point; compared with the same fit and a scan, within 2e-3.
    """
    ex = _Exercise("4.2")
    shape_hint = Hint(
        "GaussianMixture wants a 2-D array: one sample per row, one feature per column.",
        "make the flat errors one column, N rows of 1 value, before you fit.",
    )
    for case, errors, expected, midpoint, t_var in _gmm_cases():
        got = ex.call(
            student,
            (errors,),
            case,
            error_hints=[("2D array", shape_hint), ("dim", shape_hint), ("n_samples", shape_hint)],
        )
        mistakes = [
            (midpoint, "T is where the two weighted densities are equal, not the midpoint of the means."),
        ]
        if t_var is not None:
            mistakes.append(
                (
                    t_var,
                    "covariances_ holds variances (one number a component here): the standard deviation "
                    "is their square root.",
                )
            )
        ex.compare(got, expected, case, "T", mistakes=mistakes, rtol=0.0, atol=2e-3)
    _correct(
        f"gmm_threshold finds the paper's threshold (T = {_gmm_cases()[0][2]:.4g} on the first test errors)."
    )
