"""Lesson 05's figures and the per-pixel agreement behind them (figures.scores, masks.pixel_agreement)."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

from bodyimage_lite import figures
from bodyimage_lite.analysis import mask_match_by_arm_size
from bodyimage_lite.masks import AGREEMENT, pixel_agreement
from bodyimage_lite.metrics import Scores, appearance_match, mask_match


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


def test_pixel_agreement_codes_right_missed_and_extra():
    true = np.array([[[True, True, False, False]]])
    pred = np.zeros((1, 1, 4, 3), bool)
    pred[0, 0, 0] = True  # body, all three: right
    pred[0, 0, 1, :2] = True  # body, B missed
    pred[0, 0, 3, 2] = True  # world, B extra
    code = pixel_agreement(true, pred)
    assert code.dtype == np.uint8 and code.shape == (1, 1, 4)
    assert [AGREEMENT[c] for c in code[0, 0]] == ["correct: body", "missed", "correct: world", "extra"]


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
