"""Figures of the scores: Fig. 4 (predictions), Fig. 6 (the masks against the truth), the
measures' pictures, where masks fail, mask match by arm size."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from bodyimage_lite.figures.common import (
    agreement_cmap,
    agreement_legend,
    image_grid,
)
from bodyimage_lite.formatting import mean_std, percent
from bodyimage_lite.masks import body_mask, masked_on_white, pixel_agreement


def results_figure(images, s_hat, e_hat, threshold: float, error_vmax: float = 0.3):
    """Like the paper's Fig. 4: ground truth, s_hat, e_hat, mask, masked s_hat (5 rows, one column a sample).

    All arrays (n, h, w, 3) float in [0, 1] (images may be uint8).
    """
    images = images / 255.0 if images.dtype == np.uint8 else images
    mask = body_mask(e_hat, threshold)
    return image_grid(
        [
            ("ground truth\ns", images),
            ("predicted\nimage ŝ", np.clip(s_hat, 0, 1)),
            ("predicted\nerror ê", np.clip(e_hat / error_vmax, 0, 1)),
            (f"mask\nê ≤ {threshold:.3f}", mask.astype(np.float32)),
            ("masked\nprediction", masked_on_white(np.clip(s_hat, 0, 1), mask)),
        ]
    )


def evaluation_figure(clean, true_mask, s_hat, pred_mask, mask_scores, appearance_scores):
    """Like the paper's Fig. 6: mask match (3 rows) and appearance match (3 rows) per test sample.

    clean (n, h, w, 3) uint8 or [0, 1]; true_mask (n, h, w) bool; s_hat (n, h, w, 3); pred_mask (n, h, w, 3) bool.
    """
    clean = clean / 255.0 if clean.dtype == np.uint8 else clean
    true3 = np.broadcast_to(true_mask[..., None], pred_mask.shape)
    inter = pred_mask & true3
    # Agreement picture: white both, red predicted only, blue missed.
    agree = np.zeros(pred_mask.shape, np.float32)
    both, fp, fn = inter.all(-1), (pred_mask & ~true3).any(-1), (true3 & ~pred_mask).any(-1)
    agree[fp] = (1, 0.2, 0.2)
    agree[fn] = (0.2, 0.4, 1)
    agree[both] = 1
    fig = image_grid(
        [
            ("true mask", true3.astype(np.float32)),
            ("predicted\nmask", pred_mask.astype(np.float32)),
            ("agreement\nwhite=both\nred=extra\nblue=missed", agree),
            ("true arm\n(in both)", masked_on_white(clean, inter)),
            ("predicted\narm", masked_on_white(np.clip(s_hat, 0, 1), inter)),
            ("|ŝ - s|\n(x5)", np.where(inter, np.clip(5 * np.abs(s_hat - clean), 0, 1), 0)),
        ]
    )
    for c, ax in enumerate(fig.axes[: len(mask_scores)]):
        ax.set_title(f"IoU {percent(mask_scores[c], 0)}\napp {percent(appearance_scores[c], 0)}", fontsize=7)
    return fig


def components_figure(pred_mask: np.ndarray, true_mask: np.ndarray):
    """One small sample's masks component by component: why mask match counts R, G, B separately.

    pred_mask (h, w, 3) bool, true_mask (h, w) bool (a few pixels: every cell is written out).
    Rows: the true mask (repeated over R, G, B), the predicted mask, their agreement per component;
    one column a channel. The title counts the intersection and the union (Eq. 5).
    """
    pred = np.asarray(pred_mask, bool)
    true3 = np.broadcast_to(np.asarray(true_mask, bool)[..., None], pred.shape)
    code = np.where(true3, np.where(pred, 1, 2), np.where(pred, 3, 0))
    h, w = pred.shape[:2]
    fig, axes = plt.subplots(3, 3, figsize=(1.6 * 3 * max(w, 2) / 2 + 1.6, 1.25 * 3 * max(h, 2) / 2))
    words = {0: "", 1: "both", 2: "missed", 3: "extra"}
    for c, channel in enumerate("RGB"):
        tint = np.eye(3)[c] * 0.75 + 0.25
        for r, mask in enumerate((true3[..., c], pred[..., c])):
            img = np.where(mask[..., None], tint, 1.0)
            axes[r, c].imshow(img, vmin=0, vmax=1)
            for (i, j), v in np.ndenumerate(mask):
                axes[r, c].text(j, i, "1" if v else "0", ha="center", va="center", fontsize=12)
        axes[2, c].imshow(code[..., c], cmap=agreement_cmap(), vmin=-0.5, vmax=3.5)
        for (i, j), v in np.ndenumerate(code[..., c]):
            axes[2, c].text(j, i, words[v], ha="center", va="center", fontsize=10, color="k")
        axes[0, c].set_title(f"{channel} channel", fontsize=11)
    for r, label in enumerate(
        ("true mask B\n(pixel mask,\nrepeated)", "predicted\nmask B̂\n(ê ≤ T)", "agreement")
    ):
        axes[r, 0].set_ylabel(label, rotation=0, ha="right", va="center", fontsize=10)
    for ax in axes.ravel():
        ax.set_xticks(np.arange(w) - 0.5, minor=True)
        ax.set_yticks(np.arange(h) - 0.5, minor=True)
        ax.grid(which="minor", color="0.3", lw=1)
        ax.tick_params(which="both", length=0, labelbottom=False, labelleft=False)
    inter, union = int((pred & true3).sum()), int((pred | true3).sum())
    fig.suptitle(
        f"{h} x {w} pixels x 3 channels = {pred.size} components: "
        f"intersection {inter}, union {union}, mask match {inter}/{union}",
        fontsize=11,
    )
    agreement_legend(fig, labels=("neither", "both", "missed", "extra"))
    fig.subplots_adjust(wspace=0.08, hspace=0.12)
    return fig


def iou_histogram_figure(mask_match: np.ndarray, arm_visible: np.ndarray, bins: int = 20, high: float = 0.9):
    """Histogram of the per-sample mask match (n,) float, stacked by whether the arm is in view (n,) bool.

    Marks the mean ± std (what the paper reports), the median and the share of samples above ``high``.
    """
    mm = np.asarray(mask_match, np.float64)
    vis = np.asarray(arm_visible, bool)
    mean, std, median = mm.mean(), mm.std(), np.median(mm)
    fig, ax = plt.subplots(figsize=(8.5, 3.4))
    ax.hist(
        [mm[vis], mm[~vis]],
        bins=np.linspace(0, 1, bins + 1),
        stacked=True,
        color=["tab:blue", "0.65"],
        label=[f"arm in view ({vis.sum()} samples)", f"no arm in view ({(~vis).sum()})"],
    )
    ax.axvspan(max(mean - std, 0), min(mean + std, 1), color="tab:orange", alpha=0.15)
    ax.axvline(mean, color="tab:orange", lw=2, label=f"mean ± std: {mean_std(mean, std)}")
    ax.axvline(median, color="k", ls="--", lw=1.5, label=f"median: {percent(median)}")
    ax.axvline(
        high,
        color="tab:green",
        ls=":",
        lw=2,
        label=f"{percent((mm > high).mean(), 0)} of samples above {percent(high, 0)}",
    )
    ax.set_xlim(0, 1)
    ax.set_xlabel("mask match (IoU) of one test sample", fontsize=11)
    ax.set_ylabel("test samples", fontsize=11)
    ax.tick_params(labelsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=10, frameon=False)
    fig.tight_layout()
    return fig


def arm_size_figure(rows: list[dict]):
    """Bar plot of :func:`bodyimage_lite.analysis.mask_match_by_arm_size`'s rows: mean mask match
    by the share of the image the arm covers, each bar labelled with its number of samples."""
    labels = ["no arm" if r["to"] == 0 else f"{100 * r['from']:.0f}-{percent(r['to'], 0)}" for r in rows]
    values = np.array([r["mask_match"] for r in rows], np.float64)
    fig, ax = plt.subplots(figsize=(7.5, 3.3))
    x = np.arange(len(rows))
    ax.bar(x, np.nan_to_num(values), color=["0.65"] + ["tab:blue"] * (len(rows) - 1))
    for i, (v, r) in enumerate(zip(values, rows)):
        ax.text(i, (0 if np.isnan(v) else v) + 0.02, f"n = {r['n']}", ha="center", va="bottom", fontsize=10)
    ax.set_xticks(x, labels, fontsize=10)
    ax.set_ylim(0, 1.12)
    ax.set_xlabel("share of the image the arm covers", fontsize=11)
    ax.set_ylabel("mean mask match", fontsize=11)
    ax.tick_params(labelsize=10)
    fig.tight_layout()
    return fig


def where_fail_figure(fails: dict, error_rate: np.ndarray, body_rate: np.ndarray):
    """Where the wrong mask components are: the shares of :func:`bodyimage_lite.analysis.where_masks_fail`
    (``fails``) as bars, beside how often each pixel is wrong (``error_rate`` (h, w) in [0, 1],
    :func:`~bodyimage_lite.analysis.error_rate_map`) and how often it is body (``body_rate`` (h, w))."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.3), gridspec_kw={"width_ratios": [1.1, 1, 1]})
    names = ["on the\nedge band", "missed inside\nthe body", "extra out in\nthe world"]
    shares = [fails["edge"], fails["body_interior"], fails["world"]]
    axes[0].bar(names, shares, color=["tab:purple", "tab:blue", "tab:red"])
    for i, v in enumerate(shares):
        axes[0].text(i, v + 0.02, percent(v, 0), ha="center", va="bottom", fontsize=10)
    axes[0].set_ylim(0, 1.1)
    axes[0].set_ylabel("share of wrong components", fontsize=10)
    axes[0].set_title(f"the edge band is only {percent(fails['edge_area'], 0)} of the image", fontsize=11)
    axes[0].tick_params(labelsize=10)
    for ax, img, title, cmap, top in (
        (axes[1], error_rate, "how often each pixel's mask is wrong", "magma", None),
        (axes[2], body_rate, "how often each pixel is body", "gray", None),
    ):
        im = ax.imshow(img, cmap=cmap, vmin=0, vmax=top)
        ax.set_title(title, fontsize=11)
        ax.set_xticks([])
        ax.set_yticks([])
        cb = fig.colorbar(im, ax=ax, fraction=0.04)
        cb.ax.tick_params(labelsize=10)
        cb.set_label("share of test samples", fontsize=10)
    fig.tight_layout()
    return fig


def agreement_figure(true_mask: np.ndarray, pred_mask: np.ndarray, titles=None, cell: float = 2.0):
    """Per-pixel agreement maps (:func:`bodyimage_lite.masks.pixel_agreement`) of n samples in a row,
    with a colour legend. true_mask (n, h, w) bool, pred_mask (n, h, w, 3) bool; ``titles``: n strings."""
    code = pixel_agreement(true_mask, pred_mask)
    n = len(code)
    fig, axes = plt.subplots(1, n, figsize=(cell * n, cell * 0.85), squeeze=False)
    for i, ax in enumerate(axes[0]):
        ax.imshow(code[i], cmap=agreement_cmap(), vmin=-0.5, vmax=3.5, interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        if titles is not None:
            ax.set_title(titles[i], fontsize=10)
    fig.subplots_adjust(wspace=0.05)
    agreement_legend(fig, bbox_to_anchor=(0.91, 0.5))
    return fig
