"""The checks of lesson 04: the threshold."""

from __future__ import annotations

import functools
import math

import numpy as np
from sklearn.mixture import GaussianMixture

from bodyimage_lite.checks.feedback import Case, Hint, Result, _correct, _Exercise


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


@functools.lru_cache(maxsize=64)
def _crossing(weights: tuple, means: tuple, stds: tuple) -> float | None:
    """:func:`_scan_crossing` of a case, computed once (the check runs again and again in a class)."""
    return _scan_crossing(weights, means, stds)


def _reference(weights, means, stds) -> float | None:
    return _crossing(*(tuple(np.asarray(a, np.float64).ravel().tolist()) for a in (weights, means, stds)))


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


def _between(roots, means) -> float:
    """The first of ``roots`` between the two means, NaN when none is (a mistake's answer)."""
    lo, hi = sorted(np.asarray(means, np.float64).ravel())
    inside = [r for r in roots if lo <= r <= hi]
    return inside[0] if inside else float("nan")


def _nth_root(n: int):
    """A mistake's answer: always the n-th root of the quadratic, whether between the means or not."""
    return lambda w, m, s: (_quadratic_roots(w, m, s) or [float("nan")])[n]


_OTHER_ROOT = Hint(
    "the quadratic has two roots, and only one lies between the means: take that one.",
    "the choice of the root: test which one lies between the two means.",
)
_STDS = Hint(
    "the stds matter: each Gaussian's exponent divides the squared distance by twice the variance.",
    "the exponent of each Gaussian.",
)
_WEIGHTS = Hint(
    "the weights matter: the heavier component pushes T towards the lighter one's mean.",
    "the constant term of the quadratic: the log of the ratio of the weights.",
)


@functools.lru_cache(maxsize=1)
def _threshold_cases() -> list[Case]:
    """The cases of exercise 4.1, made once: hand-checkable pairs first, then random ones."""
    rng = np.random.default_rng(41)
    rand = (np.r_[0.35, 0.65], rng.uniform(0.0, 1.0, 2) + np.r_[0.0, 0.6], rng.uniform(0.05, 0.2, 2))
    # more pairs: means either side of 0 or both negative, stds from narrow to wide, either one wider
    more = []
    while len(more) < 6:
        w = rng.uniform(0.15, 0.85)
        m, s = rng.uniform(-1.0, 1.0, 2), rng.uniform(0.05, 0.6, 2)
        if abs(m[0] - m[1]) > 0.3 and _scan_crossing([w, 1 - w], m, s) is not None:
            more.append((np.r_[w, 1 - w], m, s))
    params = [
        (
            # the larger root is then outside the means: "take the larger root" is caught here
            "weights (0.5, 0.5), means (0, 1), stds (0.5, 0.1): the narrow component has the higher mean",
            ([0.5, 0.5], [0.0, 1.0], [0.5, 0.1]),
        ),
        (
            "weights (0.7, 0.3), means (0.2, 0.03), stds (0.06, 0.01): the high component first",
            ([0.7, 0.3], [0.2, 0.03], [0.06, 0.01]),
        ),
        # equal stds after the general case: the T^2 terms cancel and the equation is linear (a = 0)
        (
            "weights (0.5, 0.5), means (0, 1), stds (0.2, 0.2): equal stds, so the equation is linear in T",
            ([0.5, 0.5], [0.0, 1.0], [0.2, 0.2]),
        ),
        (
            "weights (0.8, 0.2), means (0, 1), stds (0.25, 0.25): equal stds, so the equation is linear in T",
            ([0.8, 0.2], [0.0, 1.0], [0.25, 0.25]),
        ),
        (
            "weights (0.3, 0.7), means (1, 0), stds (0.3, 0.3): equal stds, the high component first",
            ([0.3, 0.7], [1.0, 0.0], [0.3, 0.3]),
        ),
        (
            "a random pair: weights ({:.4g}, {:.4g}), means ({:.4g}, {:.4g}), stds ({:.4g}, {:.4g})".format(
                *np.concatenate(rand)
            ),
            rand,
        ),
    ]
    params += [
        (
            "another random pair: weights ({:.4g}, {:.4g}), means ({:.4g}, {:.4g}), stds ({:.4g}, {:.4g})".format(
                *np.concatenate(p)
            ),
            p,
        )
        for p in more
    ]
    return [Case(text, tuple(np.asarray(a, np.float64) for a in p)) for text, p in params]


def equal_posterior_threshold(student) -> None:
    """Check exercise 4.1: ``equal_posterior_threshold(weights, means, stds)``.

    Two components (arrays of 2, any order) -> float T between the means where
    w1 N(T; m1, s1) = w2 N(T; m2, s2). Compared with a brute-force scan between the means; a grid
    search (within 1/500 of the distance between the means) passes with a note on its precision.
    """
    ex = _Exercise("4.1")
    cases = _threshold_cases()
    spans = [float(np.ptp(c.args[1])) for c in cases]
    mistakes = [
        (_nth_root(0), _OTHER_ROOT),
        (_nth_root(-1), _OTHER_ROOT),
        (lambda w, m, s: min(_quadratic_roots(w, m, s) or [float("nan")]), _OTHER_ROOT),
        (lambda w, m, s: max(_quadratic_roots(w, m, s) or [float("nan")]), _OTHER_ROOT),
        (lambda w, m, s: _between(_quadratic_roots([0.5, 0.5], m, s), m), _WEIGHTS),
        (lambda w, m, s: _between(_quadratic_roots(w[::-1], m, s), m), _WEIGHTS),
        (
            lambda w, m, s: _between(_quadratic_roots(w, m, s, normalised=False), m),
            Hint(
                "the Gaussian density has a factor one over the std in front: a wider component is also lower.",
                "the constant term of the quadratic: the log of the ratio of the stds belongs there too.",
            ),
        ),
        (lambda w, m, s: _between(_quadratic_roots(w, m, np.ones(2)), m), _STDS),
        (lambda w, m, s: (_quadratic_roots(w, m, np.ones(2)) or [float("nan")])[0], _STDS),
        (
            lambda w, m, s: float(np.mean(m)),
            Hint(
                "T is the midpoint of the means only when the weights and the stds are equal: solve for "
                "where the two weighted densities are equal.",
                "the equation: set the two weighted densities equal and solve the quadratic in T.",
            ),
        ),
    ]
    # A grid search (the authors' code scans 1000 points) is right to within its step: accepted,
    # and said so below, where the closed form would be exact.
    grid = [Result("T", rtol=0.0, atol=span / 500) for span in spans]
    got = ex.check(student, cases, _reference, grid, mistakes)
    imprecise = 0.0  # the largest deviation left, as a share of the means' distance
    for g, c, span in zip(got, cases, spans, strict=True):
        exact = Result("T", rtol=0.0, atol=1e-6 * span, cond=1e3)
        arr, _, eps = exact.read(g, 0.0)
        expected = np.asarray(_reference(*c.args))
        if not exact.close(arr, expected, eps):
            imprecise = max(imprecise, float(abs(arr - expected)) / span)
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


def _fit(errors: np.ndarray):
    """The kit's fit of 4.2: (weights, means, variances), float64."""
    gmm = GaussianMixture(n_components=2, n_init=5, random_state=0).fit(np.reshape(errors, (-1, 1)))
    return gmm.weights_, gmm.means_.ravel(), gmm.covariances_.ravel()


@functools.lru_cache(maxsize=1)
def _gmm_cases() -> list[tuple[str, np.ndarray, dict[str, float]]]:
    """(description, errors, answers) for the 4.2 check, computed once; ``answers``: the reference T
    ("right"), the midpoint of the fitted means ("midpoint"), T with the variances taken for standard
    deviations ("variances"), T with the weights dropped ("no weights")."""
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
        w, m, v = _fit(e)
        answers = {
            "right": _scan_crossing(w, m, np.sqrt(v)),
            "midpoint": float(m.mean()),
            "variances": _scan_crossing(w, m, v),
            "no weights": _scan_crossing(np.full(2, 0.5), m, np.sqrt(v)),
        }
        out.append((case, e, {k: float("nan") if a is None else a for k, a in answers.items()}))
    return out


def _answer(key: str):
    """The cached answer ``key`` of the 4.2 case whose errors have this shape."""
    return lambda errors: next(a[key] for _, e, a in _gmm_cases() if e.shape == np.shape(errors))


def gmm_threshold(student) -> None:
    """Check exercise 4.2: ``gmm_threshold(errors)``.

    errors any shape -> T: ``GaussianMixture(n_components=2, n_init=5, random_state=0)`` on
    errors.reshape(-1, 1), then the equal-posterior point; compared with the same fit and a scan, within 2e-3.
    """
    ex = _Exercise("4.2")
    shape_hint = Hint(
        "the mixture model wants a 2-D array: one sample per row, one feature per column.",
        "the array you fit: the flat errors as one column, N rows of 1 value.",
    )
    mistakes = [
        (lambda e: GaussianMixture(n_components=2, n_init=5, random_state=0).fit(e), shape_hint),
        (lambda e: GaussianMixture(n_components=2, n_init=5, random_state=0).fit(np.ravel(e)), shape_hint),
        (
            _answer("midpoint"),
            Hint(
                "T is where the two weighted densities are equal, not the midpoint of the means.",
                "the last step: solve 4.1's equation with the fitted weights, means and stds.",
            ),
        ),
        (
            _answer("variances"),
            Hint(
                "the mixture's covariances are variances, one number a component here: the standard "
                "deviation is their square root.",
                "the stds you pass on: the square roots of the covariances.",
            ),
        ),
        (_answer("no weights"), _WEIGHTS),
    ]
    cases = [Case(case, (errors,)) for case, errors, _ in _gmm_cases()]
    ex.check(student, cases, _answer("right"), Result("T", rtol=0.0, atol=2e-3), mistakes)
    _correct(
        f"gmm_threshold finds the paper's threshold (T = {_gmm_cases()[0][2]['right']:.4g} on the first test errors)."
    )
