"""The figures (bodyimage_lite.figures), arrays in, a Figure out: each draws what its lesson needs
(the panels, colour bars, legends and counts it says), in fonts legible on a projector (>= 10 pt),
legends off the data."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest
from matplotlib.text import Text

from bodyimage_lite import figures, threshold

matplotlib.use("Agg")


def _smallest_font(fig) -> float:
    return min(t.get_fontsize() for t in fig.findobj(Text) if t.get_text())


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


def test_variance_maps_figure_has_three_rows_a_colour_bar_and_legible_fonts():
    rng = np.random.default_rng(2)
    images = rng.integers(0, 256, (4, 6, 8, 3), np.uint8)
    fig = figures.variance_maps_figure(images, rng.random((4, 6, 8, 3)) * 0.1, rng.random((4, 6, 8)) < 0.3)
    assert len(fig.axes) == 3 * 4 + 1  # the images and the colour bar
    assert fig.axes[-1].get_ylabel() == "Var(s | m)"
    sizes = [t.get_fontsize() for t in fig.findobj(matplotlib.text.Text) if t.get_text()]
    assert min(sizes) >= 10
    matplotlib.pyplot.close(fig)


def test_panels_figure_zooms_and_draws_colour_bars():
    rng = np.random.default_rng(0)
    panels = [
        ("image", rng.integers(0, 256, (12, 16, 3), np.uint8)),
        ("mask", rng.random((12, 16)) < 0.5),
        ("coverage", rng.random((12, 16)).astype(np.float32)),
    ]
    fig = figures.panels_figure(panels, window=(2, 8, 4, 12), colorbars={"coverage": "fraction"})
    assert len(fig.axes) == 2 * 3 + 1
    assert fig.axes[1 * 3].get_images()[0].get_array().shape[:2] == (6, 8)  # the zoomed image row
    sizes = [t.get_fontsize() for t in fig.findobj(matplotlib.text.Text) if t.get_text()]
    assert min(sizes) >= 10
    matplotlib.pyplot.close(fig)
    one_row = figures.panels_figure(panels[:2])
    assert len(one_row.axes) == 2
    matplotlib.pyplot.close(one_row)
    with pytest.raises(ValueError, match="one size"):
        figures.panels_figure([panels[0], ("small", np.zeros((4, 4)))], window=(0, 2, 0, 2))
