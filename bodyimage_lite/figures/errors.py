"""Figures of the predicted errors: Fig. 5 (histogram, GMM, T), mask match against T, the data's
ceiling, ê against e*, and lesson 04's kNN dispersion beside ê."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.gridspec import GridSpec

from bodyimage_lite.config import PAPER_THRESHOLD
from bodyimage_lite.figures.common import legible
from bodyimage_lite.masks import fully_covered
from bodyimage_lite.subsets import random_subset


def histogram_figure(errors: np.ndarray, result, paper_threshold: float = PAPER_THRESHOLD, bins: int = 200):
    """Like the paper's Fig. 5: normalised histogram of predicted errors, mixture, posteriors, T."""
    e = np.asarray(errors).ravel()
    hi = float(np.quantile(e, 0.999)) * 1.05
    grid = np.linspace(0, hi, 600)
    fig, ax = plt.subplots(figsize=(7, 3.4))
    ax.hist(e, bins=bins, range=(0, hi), density=True, color="0.7", label="predicted errors ê")
    ax.plot(grid, result.density(grid), "k", lw=1.2, label=f"2-component GMM ({result.method})")
    ax.axvline(result.threshold, color="r", lw=1.5, label=f"T = {result.threshold:.3f}")
    ax.axvline(paper_threshold, color="r", ls=":", lw=1, label=f"paper's T = {paper_threshold}")
    ax.set_xlabel("predicted prediction error ê")
    ax.set_ylabel("density")
    ax.set_xlim(0, hi)
    ax2 = ax.twinx()
    post = result.posteriors(grid)
    ax2.plot(grid, post[:, 0], "b--", lw=1, label="P(body | ê)")
    ax2.plot(grid, post[:, 1], "g--", lw=1, label="P(world | ê)")
    ax2.set_ylim(0, 1.05)
    ax2.set_ylabel("posterior")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper right")
    ax.set_title(result.diagnosis, fontsize=7)
    fig.tight_layout()
    return fig


def threshold_curve_figure(curve: dict, marks: dict, title: str = "", others: dict | None = None):
    """Mean mask match against the threshold, with chosen thresholds marked.

    curve: :func:`bodyimage_lite.metrics.mask_match_vs_threshold`'s {"threshold", "mean", "std"};
    marks: {label: T} drawn as vertical lines (e.g. the GMM's T, the paper's T); the legend
    sits below the axes. others: {label: curve} drawn beside it (e.g. the data's ceiling, from
    :mod:`bodyimage_lite.experiments.ceiling`). Returns the Figure.
    """
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.plot(curve["threshold"], curve["mean"], "k.-", label="mean mask match")
    for (label, other), colour in zip((others or {}).items(), ("tab:orange", "tab:purple", "tab:brown")):
        ax.plot(other["threshold"], other["mean"], ".-", color=colour, label=label)
    styles = ["-", ":", "--", "-."]
    colours = ["tab:red", "tab:red", "tab:blue", "tab:green"]
    for i, (label, t) in enumerate(marks.items()):
        ax.axvline(t, color=colours[i % 4], ls=styles[i % 4], lw=1.5, label=f"{label}: T = {t:.3f}")
    ax.set(xlabel="threshold T on ê", ylabel="mean mask match (IoU)", ylim=(0, 1))
    ax.set_xlim(curve["threshold"].min(), curve["threshold"].max())
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title, fontsize=10)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, fontsize=10, frameon=False)
    fig.tight_layout()
    return legible(fig)


def ceiling_figure(curve: dict, marks: dict, world_maps: dict):
    """The data's ceiling: mask match of e* <= T against T (left), and where the world is predictable
    (right, one map a threshold: per pixel, the share of postures whose world component has e* <= T).

    curve, marks: as :func:`threshold_curve_figure`; world_maps {T: (h, w) float in [0, 1], NaN where
    a pixel is never world}. Returns the Figure.
    """
    n = len(world_maps)
    fig, axes = plt.subplots(1, 1 + n, figsize=(6.5 + 3.2 * n, 3.9), width_ratios=[2] + [1] * n)
    ax = axes[0]
    ax.plot(curve["threshold"], curve["mean"], "k.-", label="mask match of e* ≤ T (kit protocol)")
    styles, colours = ["-", "--", ":", "-."], ["tab:red", "tab:blue", "tab:green", "tab:purple"]
    for i, (label, t) in enumerate(marks.items()):
        ax.axvline(t, color=colours[i % 4], ls=styles[i % 4], lw=1.5, label=f"{label}: T = {t:.3f}")
    ax.set(xlabel="threshold T on e* (image units)", ylabel="mean mask match (IoU)", ylim=(0, 1.02))
    ax.set_xlim(curve["threshold"].min(), curve["threshold"].max())
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, fontsize=10, frameon=False)
    for mx, (t, world_map) in zip(axes[1:], world_maps.items()):
        im = mx.imshow(world_map, cmap="magma", vmin=0, vmax=1)
        mx.set_xticks([])
        mx.set_yticks([])
        mx.set_title(f"world with e* ≤ {t:.3f}", fontsize=10)
    fig.colorbar(im, ax=list(axes[1:]), label="share of postures", location="bottom", shrink=0.8)
    return legible(fig)


def error_vs_ceiling_figure(e_hat, e_star, coverage, threshold: float, bins: int = 60, top: float = 0.4):
    """The network's ê against the data's e*, component by component: one 2-D histogram for the body
    (coverage 1), the outline (0 < coverage < 1) and the world (coverage 0), T marked on both axes.

    e_hat, e_star (N, h, w, 3) float in image units; coverage (N, h, w). Returns the Figure.
    """
    cov = np.broadcast_to(np.asarray(coverage)[..., None], np.shape(e_hat)).ravel()
    x, y = np.asarray(e_star).ravel(), np.asarray(e_hat).ravel()
    groups = (
        ("body (coverage 1)", fully_covered(cov)),
        ("outline (0 < coverage < 1)", (cov > 0) & ~fully_covered(cov)),
        ("world (coverage 0)", cov == 0),
    )
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.2), sharex=True, sharey=True)
    edges = np.linspace(0, top, bins + 1)
    for ax, (name, sel) in zip(axes, groups):
        h, _, _ = np.histogram2d(x[sel], y[sel], bins=(edges, edges))
        im = ax.pcolormesh(edges, edges, h.T, cmap="viridis", norm=LogNorm(vmin=1, vmax=max(h.max(), 2)))
        ax.plot([0, top], [0, top], "w:", lw=1)
        ax.axvline(threshold, color="tab:red", lw=1)
        ax.axhline(threshold, color="tab:red", lw=1)
        ax.set_title(f"{name}\n{int(sel.sum()):,} components", fontsize=10)
        ax.set_xlabel("data's e* (image units)")
        fig.colorbar(im, ax=ax, label="components", location="bottom", shrink=0.8)
    axes[0].set_ylabel("network's ê")
    fig.suptitle(f"red lines: the model's T = {threshold:.3f}; dotted: ê = e*", fontsize=10, y=1.02)
    return legible(fig)


def dispersion_figure(
    images, knn_dev, e_hat, true_mask, vmax: float = 0.3, n_points: int = 4000, seed: int = 0
):
    """Lesson 01's kNN dispersion beside the network's ê, at the same postures.

    images (n, h, w, 3) uint8 or [0, 1]; knn_dev, e_hat (n, h, w, 3) float in image units (e.g.
    :func:`bodyimage_lite.variance.knn_abs_deviation` and the predicted errors); true_mask (n, h, w)
    bool. Left: one column a sample, rows image / kNN dispersion / ê (both the mean of R, G, B, one
    colour scale 0 to ``vmax`` with its bar) / true body. Right: ê against the kNN dispersion for
    ``n_points`` random components each of body and world. Returns the Figure.
    """
    images = np.asarray(images)
    images = images if images.dtype == np.uint8 else np.clip(images, 0, 1)
    n = len(images)
    fig = plt.figure(figsize=(1.45 * n + 6.2, 4.9))
    gs = GridSpec(4, n + 3, figure=fig, width_ratios=[1] * n + [0.12, 0.75, 3.3], wspace=0.06, hspace=0.08)
    labels = ("image", "kNN mean\n|s − median|", "network's ê", "true body")
    for c in range(n):
        panels = (
            (images[c], {}),
            (np.asarray(knn_dev[c]).mean(-1), {"cmap": "viridis", "vmin": 0, "vmax": vmax}),
            (np.asarray(e_hat[c]).mean(-1), {"cmap": "viridis", "vmin": 0, "vmax": vmax}),
            (np.asarray(true_mask[c], np.float32), {"cmap": "gray", "vmin": 0, "vmax": 1}),
        )
        for r, (img, kw) in enumerate(panels):
            ax = fig.add_subplot(gs[r, c])
            im = ax.imshow(img, **kw) if kw else ax.imshow(img)
            if r == 1:
                bar = im
            ax.set_xticks([])
            ax.set_yticks([])
            if c == 0:
                ax.set_ylabel(labels[r], fontsize=10)
    fig.colorbar(bar, cax=fig.add_subplot(gs[1:3, n]), label="image units")
    ax = fig.add_subplot(gs[:, n + 2])  # column n + 1: room for the colour bar's labels
    rng = np.random.default_rng(seed)
    body = np.broadcast_to(np.asarray(true_mask, bool)[..., None], np.shape(e_hat)).ravel()
    x, y = np.asarray(knn_dev).ravel(), np.asarray(e_hat).ravel()
    for sel, colour, name in ((~body, "tab:orange", "world"), (body, "tab:blue", "body")):
        pick = np.flatnonzero(sel)
        pick = pick[random_subset(pick.size, n_points, rng)] if pick.size else pick
        ax.scatter(
            x[pick], y[pick], s=3, alpha=0.3, color=colour, label=f"{name} components", rasterized=True
        )
    top = max(vmax, float(np.quantile(np.r_[x, y], 0.995)) if x.size else vmax)
    ax.plot([0, top], [0, top], "k:", lw=1, label="ê = kNN dispersion")
    ax.set(xlim=(0, top), ylim=(0, top), xlabel="kNN mean |s − median| (image units)", ylabel="network's ê")
    ax.yaxis.set_label_position("right")
    ax.yaxis.tick_right()
    ax.legend(
        loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, fontsize=10, frameon=False, markerscale=4
    )
    fig.subplots_adjust(left=0.06, right=0.93, bottom=0.2, top=0.97)
    return legible(fig)
