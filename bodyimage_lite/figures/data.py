"""Figures of the data: Fig. 3 (arm, background, composite, mask), background statistics,
lesson 01's variance maps and images side by side with a zoomed window."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Rectangle

from bodyimage_lite.figures.common import (
    image_grid,
    legible,
)


def dataset_figure(ds, backgrounds: np.ndarray):
    """Like the paper's Fig. 3: the arm on green, the background drawn for it, the composite, the
    ground truth, for the first n samples of a data set.

    ``backgrounds`` (n, h, w, 3) uint8: the ones those samples were made with
    (:func:`bodyimage_lite.dataset.drawn_backgrounds`).
    """
    n = len(backgrounds)
    return image_grid(
        [
            ("arm on green\n(qibullet)", ds.clean[:n]),
            ("background", np.asarray(backgrounds)),
            ("composite", ds.images[:n]),
            ("true body mask\n(segmentation)", ds.true_mask()[:n].astype(np.float32)),
        ]
    )


def background_stats_figure(backgrounds: np.ndarray):
    """Per-component mean and standard deviation of backgrounds (N, h, w, 3) in [0, 1]."""
    mean, std = backgrounds.mean(0), backgrounds.std(0)
    fig, axes = plt.subplots(1, 3, figsize=(10, 2.6))
    axes[0].imshow(mean)
    axes[0].set_title("mean (RGB)")
    im = axes[1].imshow(std.min(-1), cmap="viridis", vmin=0, vmax=0.4)
    axes[1].set_title(f"std, min over R,G,B (min {std.min():.2f})")
    fig.colorbar(im, ax=axes[1], fraction=0.04)
    axes[2].hist(std.ravel(), bins=40, color="gray")
    axes[2].axvline(0.15, color="r", ls="--", label="0.15 floor")
    axes[2].set_title(f"std of every component (median {np.median(std):.2f})")
    axes[2].legend(fontsize=8)
    for ax in axes[:2]:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    return fig


def variance_maps_figure(images, variance_maps, true_mask, vmax: float = 0.08, exact_maps=None):
    """Eq. 1 on images, one column a sample: the image, its kNN conditional variance, its true body.

    images (n, h, w, 3) uint8 or float in [0, 1]; variance_maps (n, h, w, 3) float, Var(s_i | m) in
    (image units in [0, 1])^2, drawn as the mean over R, G and B in viridis from 0 to ``vmax``, with
    a colour bar; true_mask (n, h, w) bool. ``exact_maps`` (n, h, w, 3), if given: the exact variance
    at the same postures (each revisited with many backgrounds, :func:`bodyimage_lite.experiments.ceiling.revisit`),
    drawn as a row below the kNN one on the same scale. Returns the Figure.
    """
    images = np.asarray(images)
    images = images if images.dtype == np.uint8 else np.clip(images, 0, 1)
    n = len(images)
    maps = [("kNN variance\n(mean of R, G, B)", variance_maps)]
    if exact_maps is not None:
        maps.append(("exact variance\n(revisited)", exact_maps))
    rows = 2 + len(maps)
    fig, axes = plt.subplots(
        rows, n, figsize=(1.5 * n + 2.2, 1.33 * rows), squeeze=False, layout="constrained"
    )
    for c in range(n):
        axes[0, c].imshow(images[c])
        for r, (_, m) in enumerate(maps, start=1):
            im = axes[r, c].imshow(np.asarray(m[c]).mean(-1), cmap="viridis", vmin=0, vmax=vmax)
        axes[rows - 1, c].imshow(np.asarray(true_mask[c], np.float32), cmap="gray", vmin=0, vmax=1)
    for ax in axes.ravel():
        ax.set_xticks([])
        ax.set_yticks([])
    for r, label in enumerate(("image", *(m[0] for m in maps), "true body")):
        axes[r, 0].set_ylabel(label, fontsize=10)
    fig.colorbar(im, ax=axes[1 : 1 + len(maps), :], fraction=0.04, pad=0.02, label="Var(s | m)")
    return legible(fig)


def panels_figure(panels, window=None, colorbars=None, cell: float = 2.3):
    """Images side by side with titles; with ``window``, a second row shows each one cropped to it.

    panels: [(title, image), ...], image (h, w, 3) uint8 or float in [0, 1], or (h, w) bool or float in
    [0, 1] (grey; viridis with a colour bar when the title is a key of ``colorbars`` {title: bar label}).
    window: (r0, r1, c0, c1), rows r0:r1 and columns c0:c1 in pixels (all panels the same size then);
    it is outlined in red on the top row and drawn enlarged, pixel by pixel, below. Returns the Figure.
    """
    colorbars = colorbars or {}
    shapes = {np.asarray(img).shape[:2] for _, img in panels}
    if window is not None and len(shapes) != 1:
        raise ValueError(f"a zoom window needs panels of one size; got sizes {sorted(shapes)}")
    rows, n = (1 if window is None else 2), len(panels)
    h, w = np.asarray(panels[0][1]).shape[:2]
    fig, axes = plt.subplots(
        rows, n, figsize=(cell * n + 0.6, cell * h / w * rows + 0.6), squeeze=False, layout="constrained"
    )
    for c, (title, img) in enumerate(panels):
        img = np.asarray(img)
        if img.ndim == 3:
            kw = {} if img.dtype == np.uint8 else {"vmin": 0, "vmax": 1}
            img = img if img.dtype == np.uint8 else np.clip(img, 0, 1)
        else:
            img = img.astype(np.float32)
            kw = {"cmap": "viridis" if title in colorbars else "gray", "vmin": 0, "vmax": 1}
        crops = [img] if window is None else [img, img[window[0] : window[1], window[2] : window[3]]]
        for r, part in enumerate(crops):
            im = axes[r, c].imshow(part, interpolation="nearest", **kw)
            axes[r, c].set_xticks([])
            axes[r, c].set_yticks([])
        axes[0, c].set_title(title, fontsize=10)
        if window is not None:
            r0, r1, c0, c1 = window
            axes[0, c].add_patch(
                Rectangle((c0 - 0.5, r0 - 0.5), c1 - c0, r1 - r0, fill=False, edgecolor="red", lw=1.5)
            )
        if title in colorbars:
            fig.colorbar(im, ax=axes[:, c], fraction=0.05, pad=0.02, label=colorbars[title])
    if window is not None:
        axes[1, 0].set_ylabel("zoom (red box)", fontsize=10)
    return legible(fig)
