import numpy as np
import pytest

from bodyimage_lite.config import ThresholdConfig
from bodyimage_lite.threshold import ThresholdError, component_fits, fit_gmm, fit_threshold, gmm_crossing


def _errors(rng, body=0.15, n=60_000, world=((0.2, 0.05, 1.0),)):
    """A body mode near 0.03 plus world modes given as (mean, std, relative weight)."""
    nb = int(n * body)
    parts = [np.abs(rng.normal(0.03, 0.008, nb))]
    total = sum(w for _, _, w in world)
    for mean, std, w in world:
        parts.append(np.abs(rng.normal(mean, std, int((n - nb) * w / total))))
    return np.concatenate(parts)


def _scan(weights, means, stds, n=2_000_001):
    """Brute force: the first grid point between the means where the low component stops winning."""
    order = np.argsort(means)
    w, m, s = (np.asarray(v, float)[order] for v in (weights, means, stds))
    x = np.linspace(m[0], m[1], n)
    logp = np.log(w) - np.log(s) - (x[:, None] - m) ** 2 / (2 * s**2)
    d = logp[:, 0] - logp[:, 1]
    change = np.nonzero((d[:-1] > 0) & (d[1:] <= 0))[0]
    return None if change.size == 0 else x[change[0]]


@pytest.mark.parametrize(
    "weights, means, stds",
    [
        ((0.5, 0.5), (0.0, 1.0), (0.2, 0.2)),  # equal: the midpoint (the linear case)
        ((0.15, 0.85), (0.03, 0.2), (0.008, 0.05)),  # a small, narrow body mode
        ((0.85, 0.15), (0.2, 0.03), (0.05, 0.008)),  # the same, given high to low
        ((0.3, 0.7), (-3.5, -1.6), (0.4, 0.6)),  # log domain
        ((0.05, 0.95), (0.02, 0.2), (0.05, 0.01)),  # a wide low mode beside a narrow high one
    ],
)
def test_closed_form_crossing_matches_a_brute_force_scan(weights, means, stds):
    t = gmm_crossing(weights, means, stds)
    ref = _scan(weights, means, stds)
    assert t is not None and ref is not None
    assert t == pytest.approx(ref, abs=(max(means) - min(means)) * 1e-5)
    if weights[0] == weights[1] and stds[0] == stds[1]:
        assert t == pytest.approx(np.mean(means))


def test_no_crossing_when_the_low_component_never_wins():
    args = (0.01, 0.99), (0.0, 0.1), (0.1, 0.2)  # the wide, heavy upper mode wins even at 0
    assert gmm_crossing(*args) is None and _scan(*args) is None


def test_paper_procedure_on_a_clear_bimodal_histogram(rng):
    r = fit_gmm(_errors(rng), "gmm")
    assert r.body_mode_ok
    assert 0.04 < r.threshold < 0.12
    assert r.weights[0] == pytest.approx(0.15, abs=0.03)
    # At T the two posteriors are equal, and T lies between the means.
    post = r.posteriors(np.array([r.threshold]))
    assert post[0, 0] == pytest.approx(0.5, abs=1e-6)
    assert r.means[0] < r.threshold < r.means[1]


def test_lumpy_background_fools_the_raw_gmm_and_is_detected(rng):
    """The pitfall in docs/threshold.md: the background in two lumps, the small body mode swallowed."""
    e = _errors(rng, body=0.08, world=((0.16, 0.03, 1.0), (0.29, 0.05, 1.0)))
    choice = fit_threshold(e)
    raw, log = choice.fits["gmm"], choice.fits["gmm-log"]
    assert not raw.body_mode_ok and raw.threshold > 0.15
    assert log.body_mode_ok and log.threshold < 0.1
    assert choice.method == "gmm-log" and "only the log-domain GMM" in choice.reason
    assert choice.threshold == log.threshold
    assert fit_threshold(e, method="gmm").threshold == raw.threshold  # asked for: used anyway


def test_no_two_modes_is_said_plainly_unless_a_stand_in_is_allowed(rng):
    e = np.abs(rng.normal(0.2, 0.05, 50_000))
    with pytest.raises(ThresholdError, match="Train longer"):
        fit_threshold(e)
    lenient = fit_threshold(e, ThresholdConfig(require_body_mode=False))
    assert "no body mode yet" in lenient.reason


def test_the_record_holds_both_fits_and_why(rng):
    record = fit_threshold(_errors(rng)).as_dict()
    assert set(record["fits"]) == {"gmm", "gmm-log"} and record["method"] == "gmm"
    assert "paper's raw GMM found a body mode" in record["reason"] and record["n_states"] == 100


def test_bad_input(rng):
    with pytest.raises(ValueError, match="must be one of"):
        fit_threshold(np.ones(100), method="otsu")
    with pytest.raises(ValueError, match="finite"):
        fit_threshold(np.array([np.nan] * 20))


def test_component_fits_recover_a_known_mixture_and_its_lowest_crossing():
    rng = np.random.default_rng(0)
    errors = np.concatenate(
        [rng.normal(0.02, 0.005, 2000), rng.normal(0.12, 0.01, 3000), rng.normal(0.2, 0.01, 5000)]
    )
    two, three = component_fits(np.abs(errors), ks=(2, 3))
    np.testing.assert_allclose(three["means"], [0.02, 0.12, 0.2], atol=2e-3)
    np.testing.assert_allclose(three["weights"], [0.2, 0.3, 0.5], atol=0.01)
    assert three["bic"] < two["bic"]  # three components describe three modes better
    # the lowest crossing: between the body-like mode and the next one, as gmm_crossing puts it
    want = gmm_crossing(three["weights"][:2], three["means"][:2], three["stds"][:2])
    assert three["lowest_crossing"] == pytest.approx(want) and 0.02 < want < 0.12
