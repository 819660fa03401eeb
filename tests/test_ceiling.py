"""The data's ceiling: e* and the median from K composites of one render, scored like a model."""

import json

import numpy as np
import pytest

from bodyimage_lite.experiments import ceiling


def test_dispersion_is_the_median_and_the_mean_absolute_deviation_around_it():
    stack = np.array([0.0, 0.2, 0.4, 1.0], np.float32).reshape(4, 1)
    median, e_star = ceiling.dispersion(stack)
    assert median[0] == pytest.approx(0.3)  # numpy's median of an even count: the middle two's mean
    assert e_star[0] == pytest.approx((0.3 + 0.1 + 0.1 + 0.7) / 4)


@pytest.fixture(scope="module")
def paper_pipeline():
    return ceiling.ceiling_samples(4, 3, k=6, backgrounds="photos", pipeline="paper", progress=False)


def test_the_body_is_exactly_predictable_and_the_world_is_not(paper_pipeline):
    ds, median, e_star = paper_pipeline
    body = ds.coverage >= 1.0
    assert body.any() and (~body).any()
    assert np.all(e_star[body] == 0.0)  # the same render under every background
    np.testing.assert_allclose(median[body], ds.clean[body] / 255.0, atol=1e-6)
    assert e_star[~body].min() > 0.0  # photos vary at every world component


def test_nearest_neighbour_data_allow_a_perfect_mask(paper_pipeline):
    ds, median, e_star = paper_pipeline
    curve = ceiling.ceiling_curve(ds, median, e_star, [1e-6, 10.0])
    assert curve["mean"][0] == 1.0  # no mixed pixels: e* <= 0 is exactly the body
    everything = (~ds.true_mask()).sum((1, 2)) / ds.true_mask()[0].size
    assert curve["mean"][1] == pytest.approx(np.mean(1 - everything))  # T huge: all is "body"


def test_area_averaged_outlines_mix_and_the_map_is_a_share(tmp_path):
    r = ceiling.run_ceiling(tmp_path, n_postures=3, k=4, seed=1, model_threshold=0.09, progress=False)
    assert set(r["kit"]["table"]) == {"0.020", "0.056", "0.090", "0.120"}
    assert all(0.0 <= v <= 1.0 for v in r["kit"]["table"].values())
    shares = r["world_predictable_share"]
    assert 0.0 <= shares["0.090"] <= shares["0.150"] <= 1.0
    ds, _, e_star = ceiling.ceiling_samples(3, 1, k=4, progress=False)
    mixed = (ds.coverage > 0) & (ds.coverage < 1)
    assert mixed.any() and e_star[mixed].max() > 0  # outline components mix arm and world
    assert json.loads((tmp_path / "ceiling.json").read_text())["settings"]["k"] == 4
    assert (tmp_path / "ceiling.png").stat().st_size > 10_000
