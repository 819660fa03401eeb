"""Lesson 04's additions: mask match against T, the kNN absolute deviation in e_hat's units, and
their figures; legends moved off the data."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest
from matplotlib.text import Text

from bodyimage_lite import figures, masks, metrics, threshold, variance

matplotlib.use("Agg")


def _smallest_font(fig) -> float:
    return min(t.get_fontsize() for t in fig.findobj(Text) if t.get_text())


def test_mask_match_vs_threshold_by_hand():
    # one 1 x 2 image: the left pixel is body; e_hat 0.02 on the left, 0.2 on the right (all channels)
    e_hat = np.zeros((1, 1, 2, 3))
    e_hat[0, 0, 0], e_hat[0, 0, 1] = 0.02, 0.2
    true = np.array([[[True, False]]])
    curve = metrics.mask_match_vs_threshold(e_hat, true, [0.0, 0.05, 0.5])
    # T = 0: nothing predicted, IoU 0; T = 0.05: exactly the body, 1; T = 0.5: all 6 components, 3 / 6
    assert np.allclose(curve["threshold"], [0.0, 0.05, 0.5])
    assert np.allclose(curve["mean"], [0.0, 1.0, 0.5])
    assert np.allclose(curve["std"], 0.0)


def test_mask_match_vs_threshold_matches_the_metric():
    rng = np.random.default_rng(0)
    e_hat, true = rng.random((4, 5, 6, 3)) * 0.3, rng.random((4, 5, 6)) < 0.3
    ts = np.linspace(0, 0.3, 7)
    curve = metrics.mask_match_vs_threshold(e_hat, true, ts)
    for t, mean, std in zip(ts, curve["mean"], curve["std"]):
        ious = metrics.mask_match(masks.body_mask(e_hat, t), true)
        assert mean == pytest.approx(ious.mean()) and std == pytest.approx(ious.std())


def test_knn_abs_deviation_by_hand_and_against_brute_force():
    # 1-D motor: the 3 nearest of sample 0 (at 0.0) are itself, 0.1 and 0.2; sensor values 0, 1, 5
    motor = np.array([[0.0], [0.1], [0.2], [1.0]])
    sensors = np.array([[0.0], [1.0], [5.0], [9.0]])
    dev = variance.knn_abs_deviation(motor, sensors, k=3, query=[0], ranges=[(0, 1)])
    assert dev.shape == (1, 1) and dev.dtype == np.float32
    assert dev[0, 0] == pytest.approx((1 + 0 + 4) / 3)  # median 1: |0-1|, |1-1|, |5-1|

    rng = np.random.default_rng(1)
    motor, images = rng.uniform(-1, 1, (40, 4)), rng.integers(0, 256, (40, 3, 4, 3), dtype=np.uint8)
    got = variance.knn_abs_deviation(motor, images, k=6, chunk_bytes=1)  # one row per chunk
    _, idx = variance.knn_indices(motor, 6)
    block = images[idx].astype(np.float64) / 255  # (40, 6, 3, 4, 3)
    want = np.abs(block - np.median(block, axis=1, keepdims=True)).mean(1)
    assert got.shape == images.shape and np.allclose(got, want, atol=1e-6)


def test_knn_abs_deviation_is_zero_for_a_fixed_function_of_the_motor_state():
    rng = np.random.default_rng(2)
    motor = rng.uniform(-1, 1, (50, 2))
    body = np.repeat(np.full((50, 1), 0.4), 5, axis=1)  # the same value at every posture
    world = rng.random((50, 5))
    dev = variance.knn_abs_deviation(motor, np.c_[body, world], k=5)
    assert np.allclose(dev[:, :5], 0) and dev[:, 5:].mean() > 0.15


def test_knn_abs_deviation_refuses_mismatched_inputs():
    with pytest.raises(ValueError, match="motor has 3 samples but sensors has 2"):
        variance.knn_abs_deviation(np.zeros((3, 2)), np.zeros((2, 4)), k=2)


def test_threshold_curve_figure_marks_each_threshold_off_the_data():
    curve = {"threshold": np.linspace(0, 0.2, 5), "mean": np.linspace(0.2, 0.8, 5), "std": np.zeros(5)}
    fig = figures.threshold_curve_figure(curve, {"GMM": 0.091, "paper": 0.056}, title="for insight only")
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["mean mask match", "GMM: T = 0.091", "paper: T = 0.056"]
    assert [line.get_xdata()[0] for line in ax.get_lines()[1:]] == [0.091, 0.056]
    fig.canvas.draw()
    legend_box = ax.get_legend().get_window_extent()
    assert legend_box.y1 <= ax.get_window_extent().y0  # below the axes, not on the curve
    assert ax.get_title() == "for insight only" and _smallest_font(fig) >= 10
    matplotlib.pyplot.close(fig)


def test_dispersion_figure_has_maps_a_colour_bar_and_a_scatter():
    rng = np.random.default_rng(3)
    images = rng.integers(0, 256, (3, 6, 8, 3), dtype=np.uint8)
    dev, e_hat = rng.random((3, 6, 8, 3)) * 0.3, rng.random((3, 6, 8, 3)) * 0.3
    true = rng.random((3, 6, 8)) < 0.3
    fig = figures.dispersion_figure(images, dev, e_hat, true, n_points=50)
    assert len(fig.axes) == 4 * 3 + 2  # 4 rows of maps, the colour bar, the scatter
    scatter = fig.axes[-1]
    sizes = [len(c.get_offsets()) for c in scatter.collections]
    assert sizes == [50, 50]  # n_points random components each of world and body
    few = figures.dispersion_figure(images, dev, e_hat, true, n_points=10_000)
    assert [len(c.get_offsets()) for c in few.axes[-1].collections] == [
        int((~true).sum() * 3),
        int(true.sum() * 3),
    ]
    matplotlib.pyplot.close(few)
    assert any("image units" in ax.get_ylabel() for ax in fig.axes)  # the colour bar's label
    assert _smallest_font(fig) >= 10
    matplotlib.pyplot.close(fig)


def test_legends_below_moves_the_histogram_legend_off_the_data():
    rng = np.random.default_rng(4)
    errors = np.r_[rng.normal(0.03, 0.01, 2000), rng.normal(0.2, 0.05, 8000)].clip(0)
    fig = figures.histogram_figure(errors, threshold.fit_threshold(errors).fit)
    before = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    figures.legends_below(fig)
    ax = fig.axes[0]
    legend = ax.get_legend()
    assert [t.get_text() for t in legend.get_texts()] == before
    fig.canvas.draw()
    assert legend.get_window_extent().y1 <= ax.get_window_extent().y0
    assert _smallest_font(fig) >= 10
    matplotlib.pyplot.close(fig)
