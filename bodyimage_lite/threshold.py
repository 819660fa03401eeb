"""Finding the body: a 2-component GMM on predicted errors, and the threshold T between its modes.

The paper's procedure (the authors' code): all predicted error components e_hat of 100 random
training motor states, a ``GaussianMixture(n_components=2, n_init=5)``, and T at the point
between the two means where both posteriors are equal. A component is body if e_hat <= T.

A measured pitfall (SPEC): when the background errors are lumpy, the raw GMM may split the
background in two and swallow the small body mode (T = 0.23, mask match 17 %). A body mode is a
minority of components with a mean far below the upper one and a compact spread; we check that
without any ground truth (:func:`check_body_mode`). ``gmm-log`` fits the mixture to log(e_hat + eps) instead.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

METHODS = ("gmm", "gmm-log", "auto")


class ThresholdError(RuntimeError):
    """No method found a body mode in the predicted errors; the message says what to try."""


@dataclass
class ThresholdResult:
    """T and the fitted mixture, in the error domain (means/stds of the fitted domain kept too)."""

    threshold: float
    method: str
    means: np.ndarray  # component means in the fitted domain (raw or log), sorted low to high
    stds: np.ndarray
    weights: np.ndarray
    body_mode_ok: bool
    diagnosis: str
    gmm: object = field(repr=False, default=None)
    log_eps: float = 1e-3

    def to_domain(self, errors: np.ndarray) -> np.ndarray:
        e = np.asarray(errors, np.float64)
        return np.log(np.maximum(e, 0) + self.log_eps) if self.method == "gmm-log" else e

    def from_domain(self, x):
        return np.exp(x) - self.log_eps if self.method == "gmm-log" else x

    def posteriors(self, errors: np.ndarray) -> np.ndarray:
        """(n, 2) posterior of the low (body) and high (world) component at each error value."""
        x = self.to_domain(errors).reshape(-1, 1)
        post = self.gmm.predict_proba(x)
        return post[:, np.argsort(self.gmm.means_.ravel())]

    def density(self, errors: np.ndarray) -> np.ndarray:
        """Mixture density at ``errors``, per unit of error (change of variables for gmm-log)."""
        e = np.asarray(errors, np.float64)
        p = np.exp(self.gmm.score_samples(self.to_domain(e).reshape(-1, 1)))
        return p / (np.maximum(e, 0) + self.log_eps) if self.method == "gmm-log" else p

    def as_dict(self) -> dict:
        return {"threshold": float(self.threshold), "method": self.method, "means": self.means.tolist(),
                "stds": self.stds.tolist(), "weights": self.weights.tolist(),
                "body_mode_ok": bool(self.body_mode_ok), "diagnosis": self.diagnosis}


def _equal_posterior_point(gmm, lo: float, hi: float, n: int = 20001) -> float | None:
    """Where the weighted densities of the two components cross between their means, or None."""
    x = np.linspace(lo, hi, n)
    order = np.argsort(gmm.means_.ravel())
    logp = gmm._estimate_weighted_log_prob(x.reshape(-1, 1))[:, order]
    d = logp[:, 0] - logp[:, 1]  # > 0 where the low component wins
    change = np.nonzero((d[:-1] > 0) & (d[1:] <= 0))[0]
    if change.size == 0:
        return None
    i = change[0]
    return float(x[i] - d[i] * (x[i + 1] - x[i]) / (d[i + 1] - d[i]))


def check_body_mode(weights, means, stds, to_err=lambda v: v) -> tuple[bool, str]:
    """Is the low component a body mode? A minority, far below the upper mean, and compact.

    ``weights``, ``means``, ``stds``: the two components sorted low to high, in the fitted domain
    (raw or log); ``to_err`` maps a fitted-domain value back to an error. Compact means the low
    mode's mean + 2 std stays below the upper mean: it does not reach into the world mode.
    """
    w_low = weights[0]
    m_low, m_high = (float(to_err(v)) for v in means)
    problems = []
    if w_low >= 0.5:
        problems.append(f"the low mode holds {w_low:.0%} of the components (a body is a minority)")
    if m_high < 2.0 * max(m_low, 1e-6):
        problems.append(f"its mean {m_low:.3f} is not far below the upper mean {m_high:.3f}")
    if means[0] + 2 * stds[0] >= means[1]:
        problems.append("it spreads into the upper mode")
    if problems:
        return False, "no body mode: " + "; ".join(problems)
    return True, f"body mode: {w_low:.0%} of components, mean {m_low:.3f} against {m_high:.3f}"


def choose_auto(results: dict, failures: dict | None = None) -> str:
    """What ``auto`` uses among fitted {method: ThresholdResult}: the paper's ``gmm`` when it found a
    body mode, else ``gmm-log`` when it did; else a ThresholdError saying what each found."""
    for m in ("gmm", "gmm-log"):
        if m in results and results[m].body_mode_ok:
            return m
    found = [f"  {m}: {r.diagnosis}" for m, r in results.items()]
    found += [f"  {m}: {msg}" for m, msg in (failures or {}).items()]
    raise ThresholdError(
        "neither GMM found a body mode in the predicted errors.\n" + "\n".join(found) + "\nTrain longer "
        "(a bigger profile or the pretrained model) or use more varied backgrounds, so that the "
        "background's error rises above the body's."
    )


def fit_threshold(errors: np.ndarray, method: str = "gmm", n_init: int = 5, seed: int = 0,
                  log_eps: float = 1e-3, max_values: int = 200_000) -> ThresholdResult:
    """Fit a 2-component GMM to predicted errors (any shape, float >= 0) and return T.

    ``method``: ``gmm`` (the paper's, raw errors), ``gmm-log`` (log errors) or ``auto`` (the
    paper's when it finds a body mode, else gmm-log). Raises ThresholdError when the chosen
    method finds no crossing, or (auto) when neither finds a body mode.
    ``max_values``: a seeded random subset keeps the fit to a few seconds (1.44 M values for 100
    states at 60x80x3); the fitted means move by well under 1e-3.
    """
    from sklearn.mixture import GaussianMixture

    if method not in METHODS:
        raise ValueError(f"threshold method must be one of {', '.join(METHODS)}; got {method!r}")
    if method == "auto":
        results, failures = {}, {}
        for m in ("gmm", "gmm-log"):
            try:
                results[m] = fit_threshold(errors, m, n_init, seed, log_eps, max_values)
            except ThresholdError as err:
                failures[m] = str(err)
            if results.get("gmm") is not None and results["gmm"].body_mode_ok:
                break  # the paper's procedure found the body: no need for the log fit
        chosen = results[choose_auto(results, failures)]
        if chosen.method == "gmm-log" and "gmm" in results:
            chosen.diagnosis += f" (the paper's raw GMM found {results['gmm'].diagnosis}; gmm-log used instead)"
        return chosen
    e = np.asarray(errors, np.float64).ravel()
    if e.size < 10 or not np.isfinite(e).all():
        raise ValueError("fit_threshold needs at least 10 finite predicted error values")
    rng = np.random.default_rng(seed)
    if e.size > max_values:
        e = rng.choice(e, max_values, replace=False)
    x = np.log(np.maximum(e, 0) + log_eps) if method == "gmm-log" else e
    gmm = GaussianMixture(n_components=2, n_init=n_init, random_state=seed).fit(x.reshape(-1, 1))
    order = np.argsort(gmm.means_.ravel())
    means = gmm.means_.ravel()[order]
    stds = np.sqrt(gmm.covariances_.ravel()[order])
    weights = gmm.weights_[order]
    to_err = (lambda v: np.exp(v) - log_eps) if method == "gmm-log" else (lambda v: v)
    ok, diagnosis = check_body_mode(weights, means, stds, to_err)
    t = _equal_posterior_point(gmm, means[0], means[1])
    if t is None:
        raise ThresholdError(
            f"the {method} mixture has no point between its means where both posteriors are equal "
            f"(means {to_err(means)}); the errors are not bimodal. Train longer or use more varied backgrounds."
        )
    return ThresholdResult(float(to_err(t)), method, means, stds, weights, ok, diagnosis, gmm, log_eps)
