import numpy as np
import pytest

from bodyimage_lite.threshold import ThresholdError, fit_threshold


def _errors(rng, body=0.15, n=60_000, world=((0.2, 0.05, 1.0),)):
    """A body mode near 0.03 plus world modes given as (mean, std, relative weight)."""
    nb = int(n * body)
    parts = [np.abs(rng.normal(0.03, 0.008, nb))]
    total = sum(w for _, _, w in world)
    for mean, std, w in world:
        parts.append(np.abs(rng.normal(mean, std, int((n - nb) * w / total))))
    return np.concatenate(parts)


def test_paper_procedure_on_a_clear_bimodal_histogram(rng):
    e = _errors(rng)
    r = fit_threshold(e, "gmm")
    assert r.body_mode_ok
    assert 0.04 < r.threshold < 0.12
    assert r.weights[0] == pytest.approx(0.15, abs=0.03)
    # At T the two posteriors are equal, and T lies between the means.
    post = r.posteriors(np.array([r.threshold]))
    assert post[0, 0] == pytest.approx(0.5, abs=0.01)
    assert r.means[0] < r.threshold < r.means[1]


def test_lumpy_background_fools_the_raw_gmm_and_is_detected(rng):
    """SPEC's pitfall: the background in two lumps, the small body mode swallowed."""
    e = _errors(rng, body=0.08, world=((0.16, 0.03, 1.0), (0.29, 0.05, 1.0)))
    raw = fit_threshold(e, "gmm")
    assert not raw.body_mode_ok and raw.threshold > 0.15
    log = fit_threshold(e, "gmm-log")
    assert log.body_mode_ok and log.threshold < 0.1
    auto = fit_threshold(e, "auto")
    assert auto.method == "gmm-log" and "gmm-log used instead" in auto.diagnosis


def test_no_two_modes_is_said_plainly(rng):
    e = np.abs(rng.normal(0.2, 0.05, 50_000))
    with pytest.raises(ThresholdError, match="Train longer"):
        fit_threshold(e, "auto")


def test_bad_input(rng):
    with pytest.raises(ValueError, match="must be one of"):
        fit_threshold(np.ones(100), "otsu")
    with pytest.raises(ValueError, match="finite"):
        fit_threshold(np.array([np.nan] * 20), "gmm")
