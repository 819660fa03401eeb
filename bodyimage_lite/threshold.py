"""Finding the body: a 2-component GMM on predicted errors, and the threshold T between its modes.

The paper's procedure (Sec. III-C; docs/threshold.md): all predicted error components e_hat of
100 random training motor states, ``GaussianMixture(n_components=2, n_init=5)``, and T at the
point between the two means where both posteriors are equal, found here in closed form. A
component (pixel and channel) is body where e_hat <= T.

A pitfall measured while the kit was built: when the background's errors are lumpy, the raw GMM
may split the background in two and swallow the small body mode. :func:`check_body_mode` tells a
body mode (a minority, far below the upper mean, compact) without any ground truth; the
log-domain GMM (``gmm-log``, on log(e_hat + eps)) is the fallback. :func:`fit_threshold` is the
only place that rule lives.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from sklearn.mixture import GaussianMixture

from bodyimage_lite.config import SettingError, ThresholdConfig
from bodyimage_lite.formatting import percent
from bodyimage_lite.inference import predict
from bodyimage_lite.subsets import random_subset

METHODS = ("auto", "gmm", "gmm-log")
FITTED = ("gmm", "gmm-log")


class ThresholdError(RuntimeError):
    """No usable threshold in the predicted errors; the message says what was found and what to try."""


def gmm_crossing(weights, means, stds) -> float | None:
    """Where the weighted densities of two 1-D Gaussians are equal, between their means.

    Solves w1 N(x; m1, s1) = w2 N(x; m2, s2) in closed form: taking logs gives the quadratic
    a x^2 + b x + c = 0 with a = 1/(2 s2^2) - 1/(2 s1^2), b = m1/s1^2 - m2/s2^2,
    c = m2^2/(2 s2^2) - m1^2/(2 s1^2) + log(w1/s1) - log(w2/s2) (linear when s1 = s2).
    Components in any order; returns the first x between the means where the lower component
    stops winning, or None when it does not win even at its own mean (no crossing there).
    """
    order = np.argsort(np.asarray(means, np.float64))
    (w1, w2), (m1, m2), (s1, s2) = (np.asarray(v, np.float64)[order] for v in (weights, means, stds))

    def low_minus_high(x):  # log-density difference: > 0 where the low component wins
        return (np.log(w1 / s1) - (x - m1) ** 2 / (2 * s1**2)) - (
            np.log(w2 / s2) - (x - m2) ** 2 / (2 * s2**2)
        )

    if not m1 < m2 or low_minus_high(m1) <= 0:
        return None
    a = 1 / (2 * s2**2) - 1 / (2 * s1**2)
    b = m1 / s1**2 - m2 / s2**2
    c = m2**2 / (2 * s2**2) - m1**2 / (2 * s1**2) + np.log(w1 / s1) - np.log(w2 / s2)
    if abs(a) < 1e-12 * max(abs(b), 1e-300):
        roots = np.array([-c / b]) if b != 0 else np.array([])
    else:
        disc = b * b - 4 * a * c
        if disc < 0:
            return None
        q = -0.5 * (b + np.copysign(np.sqrt(disc), b))  # the numerically stable pair of roots
        roots = np.array([q / a, c / q] if q != 0 else [0.0])
    inside = np.sort(roots[(roots > m1) & (roots <= m2)])
    return float(inside[0]) if inside.size else None


def check_body_mode(weights, means, stds, to_err=lambda v: v) -> tuple[bool, str]:
    """Is the low component a body mode? A minority, far below the upper mean, and compact.

    ``weights``, ``means``, ``stds``: the two components sorted low to high, in the fitted domain
    (raw or log); ``to_err`` maps a fitted-domain value back to an error. Compact: the low mode's
    mean + 2 std stays below the upper mean (it does not reach into the world mode).
    """
    m_low, m_high = (float(to_err(v)) for v in means)
    problems = []
    if weights[0] >= 0.5:
        problems.append(
            f"the low mode holds {percent(weights[0], 0)} of the components (a body is a minority)"
        )
    if m_high < 2.0 * max(m_low, 1e-6):
        problems.append(f"its mean {m_low:.3f} is not far below the upper mean {m_high:.3f}")
    if means[0] + 2 * stds[0] >= means[1]:
        problems.append("it spreads into the upper mode")
    if problems:
        return False, "no body mode: " + "; ".join(problems)
    return True, f"body mode: {percent(weights[0], 0)} of components, mean {m_low:.3f} against {m_high:.3f}"


@dataclass
class GMMFit:
    """One 2-component mixture fitted to the errors (raw, ``gmm``) or their log (``gmm-log``).

    ``weights``, ``means``, ``stds`` (2,) in the fitted domain, sorted low (body) to high (world);
    ``threshold``: T in error units, or None when the mixture has no crossing between its means.
    """

    method: str
    weights: np.ndarray
    means: np.ndarray
    stds: np.ndarray
    threshold: float | None
    body_mode_ok: bool
    diagnosis: str
    log_eps: float = 1e-3

    def to_domain(self, errors) -> np.ndarray:
        """Errors to the fitted domain (identity, or log(e + eps) for gmm-log)."""
        e = np.asarray(errors, np.float64)
        return np.log(np.maximum(e, 0) + self.log_eps) if self.method == "gmm-log" else e

    def from_domain(self, x):
        """Fitted-domain values (e.g. :attr:`means`) back to errors."""
        return np.exp(x) - self.log_eps if self.method == "gmm-log" else x

    def _weighted(self, errors) -> np.ndarray:
        """(n, 2) weighted component densities in the fitted domain."""
        x = self.to_domain(errors).reshape(-1, 1)
        z = (x - self.means) / self.stds
        return self.weights * np.exp(-0.5 * z**2) / (self.stds * np.sqrt(2 * np.pi))

    def posteriors(self, errors) -> np.ndarray:
        """(n, 2) posterior of the low (body) and high (world) component at each error value."""
        p = self._weighted(errors)
        return p / np.maximum(p.sum(1, keepdims=True), 1e-300)

    def density(self, errors) -> np.ndarray:
        """Mixture density at ``errors`` per unit of error (change of variables for gmm-log)."""
        p = self._weighted(errors).sum(1)
        e = np.asarray(errors, np.float64).ravel()
        return p / (np.maximum(e, 0) + self.log_eps) if self.method == "gmm-log" else p

    def as_dict(self) -> dict:
        return {
            "threshold": None if self.threshold is None else float(self.threshold),
            "method": self.method,
            "means": self.means.tolist(),
            "stds": self.stds.tolist(),
            "weights": self.weights.tolist(),
            "body_mode_ok": bool(self.body_mode_ok),
            "diagnosis": self.diagnosis,
        }


@dataclass
class ThresholdChoice:
    """What :func:`fit_threshold` found: both mixtures, the one used, and why."""

    method: str
    fits: dict[str, GMMFit]
    reason: str
    config: ThresholdConfig = field(default_factory=ThresholdConfig)

    @property
    def fit(self) -> GMMFit:
        """The mixture the threshold comes from."""
        return self.fits[self.method]

    @property
    def threshold(self) -> float:
        return float(self.fit.threshold)

    def as_dict(self) -> dict:
        """The record stored as ``threshold.json`` (the chosen fit's fields, the reason, both fits)."""
        record = self.fit.as_dict()
        record.update(
            reason=self.reason,
            fits={m: f.as_dict() for m, f in self.fits.items()},
            n_states=self.config.n_states,
            seed=self.config.seed,
        )
        return record


def _subsample(e: np.ndarray, cfg: ThresholdConfig) -> np.ndarray:
    """At most ``cfg.max_values`` of the flat errors ``e``, a seeded draw (the GMMs' input)."""
    if e.size > cfg.max_values:
        e = e[random_subset(e.size, cfg.max_values, cfg.seed)]
    return e


def _mixture(x: np.ndarray, k: int, cfg: ThresholdConfig):
    """A ``k``-component GMM on the values ``x`` (``cfg.n_init`` starts, ``cfg.seed``): (weights, means,
    stds) by increasing mean, and the fitted GaussianMixture."""
    gmm = GaussianMixture(n_components=k, n_init=cfg.n_init, random_state=cfg.seed).fit(x.reshape(-1, 1))
    order = np.argsort(gmm.means_.ravel())
    return gmm.weights_[order], gmm.means_.ravel()[order], np.sqrt(gmm.covariances_.ravel()[order]), gmm


def fit_gmm(errors, method: str = "gmm", cfg: ThresholdConfig = ThresholdConfig()) -> GMMFit:
    """Fit a 2-component GMM to predicted errors (any shape, >= 0) in the raw or log domain."""
    if method not in FITTED:
        raise ValueError(f"a mixture is fitted as 'gmm' or 'gmm-log'; got {method!r}")
    e = np.asarray(errors, np.float64).ravel()
    if e.size < 10 or not np.isfinite(e).all():
        raise ValueError("fitting a threshold needs at least 10 finite predicted error values")
    e = _subsample(e, cfg)
    x = np.log(np.maximum(e, 0) + cfg.log_eps) if method == "gmm-log" else e
    weights, means, stds, _ = _mixture(x, 2, cfg)
    fit = GMMFit(method, weights, means, stds, None, False, "", cfg.log_eps)
    fit.body_mode_ok, fit.diagnosis = check_body_mode(weights, means, stds, fit.from_domain)
    t = gmm_crossing(weights, means, stds)
    if t is None:
        fit.body_mode_ok = False
        fit.diagnosis = (
            f"no point between the means {np.round(fit.from_domain(means), 3)} where the posteriors are equal"
        )
    else:
        fit.threshold = float(fit.from_domain(t))
    return fit


def component_fits(errors, ks=(2, 3, 4), cfg: ThresholdConfig = ThresholdConfig()) -> list[dict]:
    """GMMs of ``k`` components for each k in ``ks``, on the same errors and subsample as
    :func:`fit_gmm` (raw domain, ``cfg.n_init`` starts, ``cfg.seed``): what a mixture of more than
    two components does with the errors (lesson 04, Think! 4.2). Each: {"k", "means", "weights",
    "stds" (lists, by increasing mean), "bic", "lowest_crossing": where the two lowest components'
    weighted densities are equal (:func:`gmm_crossing`), or None}. Not a threshold rule: T stays
    :func:`fit_threshold`'s."""
    bad = [k for k in ks if int(k) < 1]
    if bad:
        raise SettingError(f"k must be numbers of mixture components of at least 1; got {bad[0]}", "k")
    x = _subsample(np.asarray(errors, np.float64).ravel(), cfg)
    out = []
    for k in ks:
        weights, means, stds, gmm = _mixture(x, int(k), cfg)
        crossing = gmm_crossing(weights[:2], means[:2], stds[:2]) if k >= 2 else None
        out.append(
            {
                "k": int(k),
                "means": means.tolist(),
                "weights": weights.tolist(),
                "stds": stds.tolist(),
                "bic": float(gmm.bic(x.reshape(-1, 1))),
                "lowest_crossing": crossing,
            }
        )
    return out


def fit_threshold(
    errors, cfg: ThresholdConfig = ThresholdConfig(), method: str | None = None
) -> ThresholdChoice:
    """The threshold rule: fit both mixtures to the errors and choose T (``method`` overrides cfg's).

    ``auto``: the paper's raw GMM when its low component is a body mode, else the log-domain GMM
    when its is; with ``cfg.require_body_mode=False`` (a stand-in model that has not learnt yet)
    then the first mixture that has a crossing at all. ``gmm`` / ``gmm-log``: that mixture, when
    it has a crossing. Raises ThresholdError saying what each mixture found otherwise.
    """
    method = cfg.method if method is None else method
    if method not in METHODS:
        raise ValueError(f"threshold method must be one of {', '.join(METHODS)}; got {method!r}")
    fits = {m: fit_gmm(errors, m, cfg) for m in FITTED}
    found = "; ".join(f"{m}: {f.diagnosis}" for m, f in fits.items())
    if method != "auto":
        if fits[method].threshold is None:
            raise ThresholdError(
                f"the {method} mixture has no threshold ({fits[method].diagnosis}). {_ADVICE}"
            )
        return ThresholdChoice(method, fits, f"{method} asked for; {fits[method].diagnosis}", cfg)
    for m in FITTED:
        if fits[m].body_mode_ok:
            why = (
                "the paper's raw GMM found a body mode"
                if m == "gmm"
                else "only the log-domain GMM found a body mode"
            )
            return ThresholdChoice(m, fits, f"{why} ({found})", cfg)
    if not cfg.require_body_mode:
        for m in FITTED:
            if fits[m].threshold is not None:
                return ThresholdChoice(m, fits, f"no body mode yet, {m}'s crossing used ({found})", cfg)
    raise ThresholdError(f"neither GMM found a body mode in the predicted errors ({found}). {_ADVICE}")


_ADVICE = (
    "Train longer (a bigger profile, or use the pretrained model) or use more varied backgrounds, "
    "so that the background's error rises above the body's."
)


def threshold_states(train_motor: np.ndarray, n_states: int = 100, seed: int = 0) -> np.ndarray:
    """The ``n_states`` random training motor states (N, n_joints) rad whose errors the GMM is fitted to."""
    return train_motor[random_subset(len(train_motor), n_states, seed)]


def threshold_for_model(model, train_motor, cfg: ThresholdConfig = ThresholdConfig(), method=None):
    """The paper's procedure end to end: errors of ``cfg.n_states`` training motor states, then
    :func:`fit_threshold`. Returns (ThresholdChoice, the errors used, (n, h, w, 3) float32)."""
    _, errors = predict(model, threshold_states(train_motor, cfg.n_states, cfg.seed))
    return fit_threshold(errors, cfg, method), errors
