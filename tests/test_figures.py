"""The figures (bodyimage_lite.figures), arrays in, a Figure out: each draws what its lesson needs
(the panels, colour bars, legends and counts it says), in fonts legible on a projector (>= 10 pt),
legends off the data."""

from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.text import Text

from bodyimage_lite import figures, schedules, threshold
from bodyimage_lite.analysis import mask_match_by_arm_size
from bodyimage_lite.config import ModelConfig, profile
from bodyimage_lite.masks import AGREEMENT
from bodyimage_lite.metrics import Scores, appearance_match, mask_match
from bodyimage_lite.model import BodyImageNet, layer_table

matplotlib.use("Agg")


def _smallest_font(fig) -> float:
    return min(t.get_fontsize() for t in fig.findobj(Text) if t.get_text())


def _texts(fig) -> list[str]:
    return [t.get_text() for t in fig.findobj(Text) if t.get_text()]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _six_sevenths():
    """The checks' first case of exercise 5.1: true = the top row, predicted = it plus one red component."""
    pred = np.zeros((2, 2, 3), bool)
    pred[0] = True
    pred[1, 0, 0] = True
    return pred, np.array([[True, True], [False, False]])


def _scores(pred, true):
    s = np.zeros(pred.shape, np.float32)
    return Scores(s, s, pred, true, s, mask_match(pred, true), appearance_match(s, s, pred, true), 0.1)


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


@pytest.mark.parametrize(
    "config",
    [ModelConfig(), ModelConfig(height=30, width=40, filters=8)],
    ids=["paper 60x80 32 filters", "30x40 8 filters"],
)
def test_architecture_figure_shows_every_layer_of_the_model(config):
    model = BodyImageNet(config)
    fig = figures.architecture_figure(model)
    text = "\n".join(_texts(fig))
    rows = layer_table(model)
    for row in rows:  # every layer's output shape and parameter count, read from the model itself
        assert "×".join(map(str, row["output"])) in text, row
        assert f"{row['params']:,} par." in text, row
    # the upsampling sizes of the "deconvolutions", the reshape, the input and the two outputs
    for row in rows:
        if ".deconv." in row["layer"]:
            assert "↑" + "×".join(map(str, row["input"][1:])) in text
    assert "×".join(map(str, model.seed_shape)) in text
    out = f"3×{config.height}×{config.width}"
    assert f"ŝ (image)\n{out}" in text and f"ê (error)\n{out}" in text
    total = sum(r["params"] for r in rows)
    assert f"{total:,} trainable parameters" in text
    assert _smallest_font(fig) >= 10
    matplotlib.pyplot.close(fig)


def test_architecture_figure_of_the_paper_network_counts_162918():
    fig = figures.architecture_figure(BodyImageNet(ModelConfig()))
    text = "\n".join(_texts(fig))
    assert "162,918 trainable parameters" in text
    assert "trunk: 112,128 parameters" in text
    assert text.count("25,395 parameters") == 2  # one per branch
    matplotlib.pyplot.close(fig)


def test_schedules_figure_draws_the_kit_schedules():
    cfgs = {"paper": profile("paper"), "quick": profile("quick")}
    fig = figures.schedules_figure(cfgs)
    lr_ax, alpha_ax = fig.axes[:2]
    for line, cfg in zip(lr_ax.get_lines(), cfgs.values()):
        its, lrs = line.get_data()
        assert its[0] == 0 and its[-1] == cfg.iterations - 1
        assert np.allclose(lrs, [schedules.lr_at(cfg, int(i)) for i in its])
    for line, cfg in zip(alpha_ax.get_lines(), cfgs.values()):
        its, alphas = line.get_data()
        assert np.allclose(alphas, [schedules.alpha_at(cfg, int(i)) for i in its])
    text = "\n".join(_texts(fig))
    assert "paper: 50,000 × 100 = 5 M images" in text
    assert "quick: 33,000 × 32 = 1.1 M images" in text
    assert _smallest_font(fig) >= 10
    matplotlib.pyplot.close(fig)


def test_losses_figure_smooths_and_copes_with_a_short_history():
    it = np.arange(10, 1010, 10, dtype=float)
    rng = np.random.default_rng(0)
    alpha = np.minimum(1, it / 500)
    history = np.c_[
        it, rng.random(100), 0.2 + 0.01 * rng.random(100), 0.1 + rng.random(100) * 0.01, it, alpha
    ]
    fig = figures.losses_figure(history, title="a run", window=10)
    rec_ax = fig.axes[0]
    raw, smooth = rec_ax.get_lines()
    assert np.allclose(raw.get_ydata(), history[:, 2])
    assert np.allclose(smooth.get_ydata(), np.convolve(history[:, 2], np.ones(10) / 10, "valid"))
    assert "running mean over 10 rows" in "\n".join(_texts(fig))
    matplotlib.pyplot.close(fig)
    short = figures.losses_figure(history[:3], window=25)  # fewer rows than the window
    assert "running mean over 3 rows" in "\n".join(_texts(short))
    matplotlib.pyplot.close(short)


def test_error_histograms_figure_reports_the_share_below_the_paper_threshold():
    errors = {"a": np.array([0.01, 0.02, 0.2, 0.3]), "b": np.full((2, 3), 0.1)}
    fig = figures.error_histograms_figure(errors)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["a\n50.0 % of ê ≤ 0.056", "b\n0.0 % of ê ≤ 0.056"]
    assert _smallest_font(fig) >= 10
    matplotlib.pyplot.close(fig)


def test_components_figure_counts_the_six_sevenths_case():
    pred, true = _six_sevenths()
    fig = figures.components_figure(pred, true)
    assert "intersection 6, union 7, mask match 6/7" in fig._suptitle.get_text()
    assert mask_match(pred[None], true[None])[0] == pytest.approx(6 / 7)
    words = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert words.count("extra") == 1 and words.count("both") == 6 and "missed" not in words


def test_legible_raises_small_fonts_only():
    fig, ax = plt.subplots()
    small = ax.set_title("small", fontsize=7)
    big = ax.set_xlabel("big", fontsize=14)
    assert figures.legible(fig) is fig
    assert small.get_fontsize() == 10 and big.get_fontsize() == 14


def test_iou_histogram_reports_median_and_share_above():
    mm = np.r_[np.zeros(3), np.full(7, 0.95)]
    fig = figures.iou_histogram_figure(mm, np.ones(10, bool))
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "median: 95.0 %" in labels
    assert "70 % of samples above 90 %" in labels
    assert any(label.startswith("mean ± std: 66.5 ± 43.5 %") for label in labels)


def test_arm_size_figure_labels_every_bar_with_its_count():
    true = np.zeros((3, 10, 10), bool)
    true[1, :1, :1] = True
    true[2, :5] = True
    pred = np.broadcast_to(true[..., None], (3, 10, 10, 3)).copy()
    rows = mask_match_by_arm_size(_scores(pred, true))  # some bins are empty (NaN)
    fig = figures.arm_size_figure(rows)
    assert [t.get_text() for t in fig.axes[0].texts] == [f"n = {r['n']}" for r in rows]


def test_where_fail_and_agreement_figures_have_colour_bar_and_legend():
    rng = np.random.default_rng(0)
    true = rng.random((4, 6, 8)) < 0.3
    pred = rng.random((4, 6, 8, 3)) < 0.3
    fails = {"edge": 0.5, "body_interior": 0.3, "world": 0.2, "edge_area": 0.05}
    fig = figures.where_fail_figure(fails, rng.random((6, 8)), true.mean(0))
    assert len(fig.axes) == 5  # bars, two maps, their two colour bars
    fig = figures.agreement_figure(true, pred, titles=list("abcd"))
    legend = fig.legends[0]
    assert [t.get_text() for t in legend.get_texts()] == list(AGREEMENT)


def test_time_to_quality_figure_plots_both_measures_against_images_and_minutes():
    results = {
        "images": 3000,
        "points": 3,
        "curves": {
            "quick": {
                "iteration": [10, 20, 30],
                "minutes": [1.0, 2.0, 3.0],
                "mask_match": [None, 0.7, 0.8],  # no body mode at the first point
                "appearance_match": [None, 0.96, 0.97],
                "died": None,
            },
            "lr 4e-3": {
                "iteration": [10],
                "minutes": [1.5],
                "mask_match": [0.5],
                "appearance_match": [0.95],
                "died": "x",
            },
        },
    }
    fig = figures.time_to_quality_figure(results)
    (mask_images, mask_minutes), (app_images, app_minutes) = np.reshape(fig.axes, (2, 2))
    quick = mask_images.lines[0]
    assert list(quick.get_xdata()) == [2.0, 3.0] and list(quick.get_ydata()) == pytest.approx(
        [70, 80]
    )  # k images
    assert list(mask_minutes.lines[0].get_xdata()) == [2.0, 3.0]  # minutes
    assert list(app_minutes.lines[0].get_ydata()) == pytest.approx([96, 97])
    assert list(app_images.lines[0].get_xdata()) == [2.0, 3.0]
    died = [ln for ln in mask_images.lines if ln.get_marker() == "x"]
    assert len(died) == 1 and list(died[0].get_xdata()) == [1.0]  # the schedule that died ends in an x
    assert mask_images.get_xlabel() == "" and "images" in app_images.get_xlabel()
    assert "minutes" in app_minutes.get_xlabel()
    paper = [ln for ln in mask_minutes.lines if ln.get_linestyle() == ":"]
    assert paper and paper[0].get_ydata()[0] == pytest.approx(88.8)
    assert fig._suptitle.get_text() == "Time to quality: 3 k images per schedule"
    plt.close(fig)


def test_time_to_quality_figure_draws_a_longer_sweeps_curve_by_its_own_budget():
    short = {"iteration": [10, 20], "minutes": [1.0, 2.0], "mask_match": [0.7, 0.8]}
    short["appearance_match"] = [0.96, 0.97]
    longer = {"iteration": [30, 60], "minutes": [1.5, 3.0], "mask_match": [0.75, 0.85]}
    longer.update(appearance_match=[0.96, 0.98], images=6000, points=2)
    fig = figures.time_to_quality_figure({"images": 2000, "points": 2, "curves": {"a": short, "b": longer}})
    mask_images = fig.axes[0]
    assert list(mask_images.lines[0].get_xdata()) == [1.0, 2.0]  # 1 k images a point
    assert list(mask_images.lines[1].get_xdata()) == [3.0, 6.0]  # 3 k images a point
    assert fig._suptitle.get_text() == "Time to quality: 2 k or 6 k images per schedule"
    plt.close(fig)
