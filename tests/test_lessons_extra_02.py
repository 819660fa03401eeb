"""Helpers lesson 02 (data synthesis) adds to the package: a window on the arm's outline
(analysis.outline_window) and images side by side with a zoom (figures.panels_figure)."""

import matplotlib
import numpy as np
import pytest

from bodyimage_lite import analysis, figures


def test_outline_window_is_centred_on_a_partly_covered_pixel():
    cov = np.zeros((60, 80), np.float32)
    cov[20:40, 30:50] = 1.0
    cov[20:40, 50] = 0.5  # the right edge is partly covered
    r0, r1, c0, c1 = analysis.outline_window(cov, size=(15, 20))
    assert (r1 - r0, c1 - c0) == (15, 20)
    assert 0 < cov[(r0 + r1) // 2, (c0 + c1) // 2] < 1


def test_outline_window_of_a_bool_mask_stays_inside_the_image():
    mask = np.zeros((60, 80), bool)
    mask[50:, 70:] = True  # the corner: the window must be shifted in
    r0, r1, c0, c1 = analysis.outline_window(mask, size=(15, 20))
    assert (r0, r1, c0, c1) == (45, 60, 60, 80)
    assert mask[r0:r1, c0:c1].any() and (~mask[r0:r1, c0:c1]).any()
    assert analysis.outline_window(np.zeros((60, 80)), size=(10, 10)) == (25, 35, 35, 45)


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
