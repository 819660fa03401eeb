"""Helpers lesson 01 (variance reasoning) adds to the package: a kNN-variance function at a few
samples (variance.local_knn_variance) and the variance-map figure (figures.variance_maps_figure)."""

import matplotlib
import numpy as np
import pytest

from bodyimage_lite import figures, variance


def _brute_force(motor, sensors, k):
    """A student's plain solution: all pairwise distances, the k smallest, ddof=1."""
    dist = np.linalg.norm(motor[:, None, :] - motor[None, :, :], axis=-1)
    nearest = np.argsort(dist, axis=1, kind="stable")[:, :k]
    return sensors[nearest].var(axis=1, ddof=1)


@pytest.mark.parametrize("k", [2, 5, 12])
def test_local_knn_variance_equals_the_estimate_over_all_samples(k):
    rng = np.random.default_rng(0)
    motor = rng.uniform([-1, -1, 0, -1], [1, 0, 1, 1], (600, 4))
    images = rng.integers(0, 256, (600, 4, 5, 3), np.uint8)
    query = np.array([3, 50, 599])
    got = variance.local_knn_variance(_brute_force, motor, images, k, query, pool=40)
    expected = variance.knn_conditional_variance(motor, images, k=k, query=query)
    assert got.shape == (3, 4, 5, 3) and got.dtype == np.float32
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-7)


def test_local_knn_variance_with_ranges_and_a_pool_larger_than_the_data():
    rng = np.random.default_rng(1)
    ranges = [(-1, 1), (-1, 0)]
    motor = rng.uniform(-1, 0, (30, 2))
    sensors = rng.normal(size=(30, 6))
    got = variance.local_knn_variance(_brute_force, motor, sensors, 4, [0, 7], pool=500, ranges=ranges)
    expected = variance.knn_conditional_variance(motor, sensors, k=4, query=[0, 7], ranges=ranges)
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-7)
    with pytest.raises(ValueError, match="k must be between 2 and pool"):
        variance.local_knn_variance(_brute_force, motor, sensors, 40, [0])


def test_variance_maps_figure_has_three_rows_a_colour_bar_and_legible_fonts():
    rng = np.random.default_rng(2)
    images = rng.integers(0, 256, (4, 6, 8, 3), np.uint8)
    fig = figures.variance_maps_figure(images, rng.random((4, 6, 8, 3)) * 0.1, rng.random((4, 6, 8)) < 0.3)
    assert len(fig.axes) == 3 * 4 + 1  # the images and the colour bar
    assert fig.axes[-1].get_ylabel() == "Var(s | m)"
    sizes = [t.get_fontsize() for t in fig.findobj(matplotlib.text.Text) if t.get_text()]
    assert min(sizes) >= 10
    matplotlib.pyplot.close(fig)
