"""The lessons' figures are drawn for a projector: at least 120 dpi and 12 pt, one style for all."""

from __future__ import annotations

import io
import re
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.text import Text
from PIL import Image

from bodyimage_lite import figures, lesson_setup

LESSONS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("0*.py"))


def test_the_style_file_asks_for_a_projector():
    rc = matplotlib.rc_params_from_file(figures.LESSON_STYLE, use_default_template=False)
    assert rc["figure.dpi"] >= figures.PROJECTOR_DPI and rc["savefig.dpi"] >= figures.PROJECTOR_DPI
    sizes = {
        k: v for k, v in rc.items() if k.endswith(("size", "fontsize")) and not k.startswith("figure.figsize")
    }
    assert sizes and all(float(v) >= figures.PROJECTOR_MIN_FONT for v in sizes.values()), sizes


def _small_figure():
    fig = figures.image_grid([("render", np.zeros((3, 12, 16), np.float32))])  # a 9 pt row label
    fig.axes[0].set_title("a 7 pt title", fontsize=7)
    fig.axes[1].plot([0, 1], label="a 6 pt legend")
    fig.axes[1].legend(fontsize=6)
    return fig


def _check_png(png: bytes):
    image = Image.open(io.BytesIO(png))
    assert min(image.info["dpi"]) == pytest.approx(figures.PROJECTOR_DPI, abs=0.1)  # PNG: pixels a metre


def test_projector_png_raises_every_text_and_draws_at_120_dpi():
    fig = _small_figure()
    _check_png(figures.projector_png(fig))
    sizes = [t.get_fontsize() for t in fig.findobj(Text) if t.get_text()]
    assert sizes and min(sizes) >= figures.PROJECTOR_MIN_FONT, sizes
    plt.close(fig)


def test_in_a_notebook_every_figure_is_shown_through_the_projector_hook():
    # IPython: a notebook front-end, which only this test needs (the package imports it lazily too)
    from IPython.core.interactiveshell import InteractiveShell

    shell = InteractiveShell.instance()
    before = dict(plt.rcParams)
    try:
        assert lesson_setup.use_projector_style() is None  # a setup cell ending with it shows no bare value
        assert shell.display_formatter.formatters["image/png"].lookup_by_type(Figure) is figures.projector_png
        assert plt.rcParams["figure.dpi"] == 120 and plt.rcParams["font.size"] == 12
        fig = _small_figure()
        data, _ = shell.display_formatter.format(fig)
        _check_png(data["image/png"])
        assert min(t.get_fontsize() for t in fig.findobj(Text) if t.get_text()) >= 12
        plt.close(fig)
    finally:
        plt.rcParams.update(before)
        InteractiveShell.clear_instance()


@pytest.mark.parametrize("lesson", LESSONS, ids=lambda p: p.stem)
def test_every_lesson_uses_the_projector_style_and_sets_no_smaller_sizes(lesson):
    text = lesson.read_text()
    assert "lesson_setup.use_projector_style()" in text
    for m in re.finditer(r"(?:fontsize=|\"font\.size\": |figure\.dpi\"\]? ?[=:] ?)(\d+(?:\.\d+)?)", text):
        floor = figures.PROJECTOR_DPI if "dpi" in m.group(0) else figures.PROJECTOR_MIN_FONT
        assert float(m.group(1)) >= floor, f"{lesson.name}: {m.group(0)}"


def test_an_image_grid_row_in_a_colour_map_has_its_colour_bar():
    images = np.random.default_rng(0).random((3, 6, 8))
    fig = figures.image_grid([("grey", images), ("error", images)], vmax={"error": 0.5})
    assert len(fig.axes) == 2 * 3 + 1  # six images, one colour bar: for the viridis row only
    bar = fig.axes[-1]
    assert bar.get_ylim() == pytest.approx((0, 0.5))
    plt.close(fig)
