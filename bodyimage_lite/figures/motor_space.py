"""Figures of the motor space: Fig. 7 (each joint swept), the explorer's views at some postures,
sweeps and postures against the simulator's truth."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from bodyimage_lite.config import ARM
from bodyimage_lite.figures.common import (
    agreement_cmap,
    agreement_legend,
)
from bodyimage_lite.formatting import percent
from bodyimage_lite.masks import body_mask, masked_on_white, pixel_agreement


def sweep_figure(sweeps: dict, threshold: float):
    """Like the paper's Fig. 7: from the reference posture each joint swept over its range.

    ``sweeps``: {joint: (motor, s_hat, e_hat)}, each (n_steps, ...) as
    :func:`bodyimage_lite.inference.joint_sweeps` returns them. Two rows a joint: the predicted image
    and the masked prediction (:func:`bodyimage_lite.masks.body_mask` at ``threshold``).
    """
    names = list(sweeps)
    n_steps = len(next(iter(sweeps.values()))[1])
    steps = np.linspace(-1, 1, n_steps)
    fig, axes = plt.subplots(
        2 * len(names), n_steps, figsize=(1.2 * n_steps + 1.3, 1.0 * 2 * len(names)), squeeze=False
    )
    for j, name in enumerate(names):
        _, s_hat, e_hat = sweeps[name]
        for c in range(n_steps):
            axes[2 * j, c].imshow(s_hat[c])
            axes[2 * j + 1, c].imshow(masked_on_white(s_hat[c], body_mask(e_hat[c], threshold)))
            if j == 0:
                axes[0, c].set_title(f"{steps[c]:+.2f}", fontsize=7)
        axes[2 * j, 0].set_ylabel(f"{name}\nŝ", rotation=0, ha="right", va="center", fontsize=7)
        axes[2 * j + 1, 0].set_ylabel("masked", rotation=0, ha="right", va="center", fontsize=7)
    for ax in axes.ravel():
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(
        "each joint swept from -1 to 1 (normalised: its whole sampling range) around [0, 0, 0, 0]", fontsize=8
    )
    fig.subplots_adjust(wspace=0.05, hspace=0.05)
    return fig


def explorer_figure(snapshot: dict, labels=None):
    """A static picture of the motor explorer: its four views for each posture, one row a posture.

    ``snapshot``: :meth:`bodyimage_lite.explorer.MotorExplorer.snapshot`'s {"motor" (k, n_joints) rad,
    "views" (k dicts of "image", "error", "mask", "masked"), "threshold", "error_vmax"}. ``labels``:
    k row labels (default: the angles).
    """
    vmax = snapshot["error_vmax"]
    views = snapshot["views"]
    titles = ["predicted image ŝ", f"error ê (0 to {vmax:g})", "mask ê ≤ T", "masked ŝ"]
    fig, axes = plt.subplots(len(views), 4, figsize=(10, 1.95 * len(views) + 0.3), squeeze=False)
    for r, (m, v) in enumerate(zip(snapshot["motor"], views)):
        tiles = [v["image"], np.clip(v["error"] / vmax, 0, 1), v["mask"].astype(float), v["masked"]]
        for c, img in enumerate(tiles):
            axes[r, c].imshow(img, vmin=0, vmax=1)
            axes[r, c].set_xticks([])
            axes[r, c].set_yticks([])
            if r == 0:
                axes[0, c].set_title(titles[c], fontsize=11)
        label = labels[r] if labels is not None else "[" + ", ".join(f"{a:+.2f}" for a in m) + "] rad"
        axes[r, 0].set_ylabel(
            f"{label}\nbody {percent(v['mask'].mean(), 0)}", rotation=0, ha="right", va="center", fontsize=10
        )
    fig.suptitle(f"the explorer at T = {snapshot['threshold']:.3f}", fontsize=11)
    fig.subplots_adjust(wspace=0.04, hspace=0.08, left=0.22)
    return fig


def sweep_truth_figure(results: dict):
    """Sweeps scored against the true render: {joint name: :func:`bodyimage_lite.analysis.sweep_against_truth`
    of that joint's sweep}. Top row: mask match (IoU) along each sweep; bottom row: the true and the
    predicted body fraction. The x axis is the swept joint's angle (rad)."""
    names = list(results)
    fig, axes = plt.subplots(
        2, len(names), figsize=(3.1 * len(names) + 1.5, 5.2), sharey="row", squeeze=False
    )
    for c, name in enumerate(names):
        r = results[name]
        x = r["motor"][:, ARM.joint_names.index(name)]
        axes[0, c].plot(x, r["iou"], "o-", color="tab:blue", ms=4)
        axes[0, c].set_title(name, fontsize=11)
        axes[0, c].set_ylim(-0.03, 1.05)
        axes[1, c].plot(x, r["true_fraction"], "k-", lw=2, label="true body (render)")
        axes[1, c].plot(
            x, r["pred_fraction"], "o--", color="tab:orange", ms=4, label="predicted body (ê ≤ T)"
        )
        axes[1, c].set_xlabel(f"{name} (rad)", fontsize=10)
        for ax in axes[:, c]:
            ax.tick_params(labelsize=10)
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("mask match (IoU)", fontsize=11)
    axes[1, 0].set_ylabel("share of the image", fontsize=11)
    handles, labels = axes[1, 0].get_legend_handles_labels()
    fig.legend(
        handles, labels, loc="lower center", ncol=2, fontsize=10, frameon=False, bbox_to_anchor=(0.5, 0.0)
    )
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return fig


def posture_truth_figure(render, true_mask, s_hat, pred_mask, title: str = "", zoom: bool = False):
    """One posture: the scene's true render (H, W, 3) uint8, the true mask (h, w) bool, the prediction
    s_hat (h, w, 3) in [0, 1], the predicted mask (h, w, 3) bool and their per-pixel agreement.

    ``zoom``: show only the box around the true and the predicted body (4 pixels of margin, at least
    a quarter of the image), for an arm that covers a few pixels; the render is cropped to match.
    """
    true_mask, pred_mask = np.asarray(true_mask, bool), np.asarray(pred_mask, bool)
    code = pixel_agreement(true_mask[None], pred_mask[None])[0]
    h, w = true_mask.shape
    rows, cols, where = slice(0, h), slice(0, w), ""
    body = np.argwhere(true_mask | pred_mask.any(-1))
    if zoom and len(body):
        (r0, c0), (r1, c1) = body.min(0), body.max(0) + 1
        half_h = min(max((r1 - r0) / 2 + 4, h / 4), h / 2)
        half_w = min(max((c1 - c0) / 2 + 4, w / 4), w / 2)
        mid_r, mid_c = (r0 + r1) / 2, (c0 + c1) / 2
        top = int(np.clip(round(mid_r - half_h), 0, h - 2 * half_h))
        left = int(np.clip(round(mid_c - half_w), 0, w - 2 * half_w))
        rows, cols = slice(top, top + round(2 * half_h)), slice(left, left + round(2 * half_w))
        where = f", zoomed: rows {rows.start}-{rows.stop - 1}, columns {cols.start}-{cols.stop - 1}"
    fy, fx = render.shape[0] // h, render.shape[1] // w
    panels = [
        (
            render[rows.start * fy : rows.stop * fy, cols.start * fx : cols.stop * fx],
            f"true render ({render.shape[0]}x{render.shape[1]})",
            {},
        ),
        (
            true_mask[rows, cols].astype(np.float32),
            "true mask (coverage ≥ 0.5)",
            {"cmap": "gray", "vmin": 0, "vmax": 1},
        ),
        (np.clip(s_hat, 0, 1)[rows, cols], "predicted image ŝ", {}),
        (pred_mask[rows, cols].astype(np.float32), "predicted mask ê ≤ T", {}),
        (
            code[rows, cols],
            "agreement",
            {"cmap": agreement_cmap(), "vmin": -0.5, "vmax": 3.5, "interpolation": "nearest"},
        ),
    ]
    fig, axes = plt.subplots(1, 5, figsize=(14, 2.6))
    for ax, (img, name, kw) in zip(axes, panels):
        ax.imshow(img, **kw)
        ax.set_title(name, fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
    if title or where:
        fig.suptitle(title + where, fontsize=11)
    fig.subplots_adjust(wspace=0.06, right=0.86)
    agreement_legend(fig, bbox_to_anchor=(0.865, 0.5))
    return fig
