"""What every figure shares: saving (atomically), the image grid, legible fonts, legends below,
the masked image and the agreement colours (:data:`bodyimage_lite.masks.AGREEMENT_COLOURS`)."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch
from matplotlib.text import Text

from bodyimage_lite.masks import AGREEMENT, AGREEMENT_COLOURS
from bodyimage_lite.runs import atomic_path


def save_figure(fig, path, dpi: int = 110) -> Path:
    """Save ``fig`` to ``path`` (atomically, the format from the suffix) and close it; return the path."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def image_grid(rows: list[tuple[str, np.ndarray]], vmax: dict | None = None, cell=(1.3, 1.0)):
    """A figure of image rows: [(label, (n, h, w) or (n, h, w, 3) array), ...], one column a sample.

    uint8 arrays are shown as 0-255, floats as 0-1 unless ``vmax`` {label: value} says otherwise;
    2-D images in grey, or in viridis for the labels in ``vmax``, with a colour bar at the row's end
    (a colour map says nothing without its scale). ``cell``: inches per image (width, height).
    Returns the matplotlib Figure.
    """
    vmax = vmax or {}
    n = len(rows[0][1])
    fig, axes = plt.subplots(len(rows), n, figsize=(cell[0] * n + 1.2, cell[1] * len(rows)), squeeze=False)
    for r, (label, imgs) in enumerate(rows):
        for c in range(n):
            img, ax = np.asarray(imgs[c]), axes[r, c]
            top = vmax.get(label, 255 if img.dtype == np.uint8 else 1.0)
            if img.ndim == 2:
                shown = ax.imshow(img, cmap="viridis" if label in vmax else "gray", vmin=0, vmax=top)
            else:
                shown = ax.imshow(img if img.dtype == np.uint8 else np.clip(img / top, 0, 1))
            ax.set_xticks([])
            ax.set_yticks([])
        axes[r, 0].set_ylabel(label, rotation=0, ha="right", va="center", fontsize=9)
        if label in vmax and np.asarray(imgs[0]).ndim == 2:
            fig.colorbar(shown, ax=list(axes[r]), fraction=0.02, pad=0.01)
    fig.subplots_adjust(wspace=0.05, hspace=0.05)
    return fig


def legible(fig, min_size: float = 10):
    """Raise every text of ``fig`` (titles, labels, ticks, legends) to at least ``min_size`` points.

    For the figures drawn with small fonts (Fig. 6, Fig. 7); returns ``fig``.
    """
    for text in fig.findobj(Text):
        if text.get_fontsize() < min_size:
            text.set_fontsize(min_size)
    return fig


# The lessons' figure style (a matplotlib style file in the package) and its floor for a projector.
LESSON_STYLE = Path(__file__).with_name("lesson.mplstyle")
PROJECTOR_DPI, PROJECTOR_MIN_FONT = 120, 12


def projector_png(fig, dpi: int = PROJECTOR_DPI, min_font: float = PROJECTOR_MIN_FONT) -> bytes:
    """``fig`` as PNG bytes for a projector: every text raised to at least ``min_font`` points
    (:func:`legible`), drawn at ``dpi`` (written into the PNG), trimmed to its contents."""
    legible(fig, min_font)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return buf.getvalue()


def agreement_cmap():
    return ListedColormap(AGREEMENT_COLOURS)


def agreement_legend(fig, labels=None, **kw):
    """A legend of the four agreement colours, outside the axes (right of the figure by default)."""

    handles = [
        Patch(facecolor=c, edgecolor="0.4", label=name)
        for c, name in zip(AGREEMENT_COLOURS, labels or AGREEMENT)
    ]
    kw = {"loc": "center left", "bbox_to_anchor": (1.0, 0.5), "fontsize": 10, "frameon": False, **kw}
    return fig.legend(handles=handles, **kw)


def legends_below(fig, ncol: int = 3):
    """Move every axes' legend below its axes, so that no legend covers data (e.g. on
    :func:`histogram_figure` or :func:`loss_figure`); font sizes at least 10 pt. Returns ``fig``."""
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is None:
            continue
        handles, labels = legend.legend_handles, [t.get_text() for t in legend.get_texts()]
        legend.remove()
        ax.legend(
            handles,
            labels,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.22),
            ncol=min(ncol, len(labels)),
            fontsize=10,
            frameon=False,
        )
    fig.tight_layout()
    return legible(fig)
