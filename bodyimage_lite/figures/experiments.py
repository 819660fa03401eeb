"""Figures of the experiments: sample efficiency, time to quality, candidates against a baseline."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from bodyimage_lite.config import PAPER_RESULTS
from bodyimage_lite.figures.common import (
    legends_below,
    legible,
)
from bodyimage_lite.formatting import percent


def sample_efficiency_figure(curves: dict, results: dict):
    """Mask match against the number of babbled samples (log scale), one colour per motor dimension:
    the network (solid; a run with no body mode is drawn at 0, an x, and the line goes there) beside
    lesson 01's kNN estimate with the paper's rule (dashed) and with T chosen on training truth
    (dotted); x marks a run with no body mode; a thin line, the score of an
    empty mask everywhere (the share of test images without the arm: IoU 1 each).

    ``curves``: :func:`bodyimage_lite.experiments.sample_efficiency.curves` of ``results``, the
    experiment's record (its budget, sizes and empty-mask scores). Returns the Figure.
    """

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    any_failed = False
    for (d, c), colour in zip(sorted(curves.items()), ("tab:blue", "tab:orange", "tab:green")):
        for what, style, label in (
            ("network", "-o", "network"),
            ("knn", "--s", "kNN, paper's rule"),
            ("knn_truth_t", ":^", "kNN, T from training truth"),
        ):
            y = 100 * c[what]
            if np.isnan(y).all() and what == "knn_truth_t":
                continue  # results made before that estimate existed
            failed = np.isnan(y)
            any_failed |= bool(failed.any())
            if what == "network":
                # a run with no body mode counts as 0 (lesson 08, Exercise 8.2): the line goes there
                shown = [int(i) for i in np.flatnonzero(~failed)]
                ax.plot(
                    c["n"],
                    np.nan_to_num(y),
                    "-o",
                    color=colour,
                    lw=2,
                    markevery=shown,
                    label=f"{d} motor dims: {label}",
                )
                ax.plot(c["n"][failed], np.zeros(failed.sum()), "x", color=colour, ms=12, mew=3)
                continue
            ax.plot(c["n"], y, style, color=colour, label=f"{d} motor dims: {label}")
            ax.plot(c["n"][failed], np.zeros(failed.sum()), "x", color=colour, ms=7, mew=1.5)
    if any_failed:  # the marks at 0 explained in the legend, not only in this docstring
        ax.plot([], [], "x", color="0.3", ms=9, mew=2, label="x at 0: that run found no body mode")
    empty = sorted(results.get("empty_mask", {}).items())
    if empty:
        for _, share in empty:
            ax.axhline(100 * share, color="0.5", lw=0.8, ls="-.")
        ax.annotate(
            "an empty mask everywhere: " + ", ".join(f"{percent(v, 0)} ({d} dims)" for d, v in empty),
            (0.99, 100 * min(v for _, v in empty) - 7),
            xycoords=("axes fraction", "data"),
            ha="right",
            fontsize=9,
            color="0.35",
        )
    ax.set_xscale("log", base=2)
    n_all = sorted({r["n"] for r in results["rows"].values()})
    ax.set_xticks(n_all, [f"{n // 1000} k" if n >= 1000 else str(n) for n in n_all])
    ax.set(
        xlabel="babbled samples (training set size)",
        ylabel="mask match (%)",
        ylim=(0, 100),
        title=f"same {results['iterations']:,} optimiser steps for every size; {results.get('size', '60x80')} images",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9)
    return legends_below(fig, ncol=2)


def time_to_quality_figure(results: dict):
    """Validation mask match (top) and appearance match (bottom) of each schedule, one colour each,
    against the images it has seen (left) and its training CPU minutes (right); a schedule whose
    error branch died ends in an x; dotted, the paper's numbers (its test set, after 5 M images).
    Points without a body mode are left out. ``results``:
    :func:`bodyimage_lite.experiments.time_to_quality.run_time_to_quality`'s; a curve with its own
    ``images`` and ``points`` (one of a longer sweep, drawn beside shorter ones) stops by those.
    Returns the Figure."""
    fig, axes = plt.subplots(2, 2, figsize=(9.6, 6.4), sharex="col", sharey="row")
    lows = {"mask_match": 100.0, "appearance_match": 100.0}
    for colour, (name, c) in zip(
        plt.rcParams["axes.prop_cycle"].by_key()["color"] * 4, results["curves"].items()
    ):
        label = name + (" (error branch died)" if c.get("died") else "")
        # a sweep's schedules stop after equal images
        per_point = c.get("images", results["images"]) / c.get("points", results["points"])
        for row, measure in enumerate(("mask_match", "appearance_match")):
            pts = [
                ((i + 1) * per_point / 1000, minutes, 100 * v)
                for i, (minutes, v) in enumerate(zip(c["minutes"], c[measure]))
                if v is not None
            ]
            lows[measure] = min([lows[measure], *(p[2] for p in pts)])
            ys = [p[2] for p in pts]
            for col in (0, 1):
                xs = [p[col] for p in pts]
                ax = axes[row, col]
                ax.plot(xs, ys, "-o", color=colour, ms=4, label=label if (row, col) == (0, 0) else None)
                if c.get("died") and pts:  # one that died before its first point is in the legend alone
                    ax.plot(xs[-1:], ys[-1:], "x", color=colour, ms=10, mew=2)
    for row, (measure, what) in enumerate((("mask_match", "mask match"), ("appearance_match", "appearance"))):
        paper = 100 * PAPER_RESULTS[f"{measure}_mean"]
        for ax in axes[row]:
            ax.axhline(paper, color="0.35", ls=":", lw=1.2)
            ax.grid(alpha=0.3)
        axes[row, 1].annotate(
            f"the paper: {percent(paper / 100)} (test set, 5 M images)",
            (1, paper),
            xycoords=("axes fraction", "data"),
            xytext=(-4, 3),
            textcoords="offset points",
            ha="right",
            va="bottom",
            fontsize=8,
            color="0.3",
        )
        step = 10 if measure == "mask_match" else 1
        axes[row, 0].set(
            ylabel=f"{what} on validation (%)", ylim=(max(0, (lows[measure] // step - 1) * step), 100)
        )
    axes[1, 0].set(xlabel="images seen (thousands)")
    axes[1, 1].set(xlabel="training CPU minutes")
    budgets = sorted({c.get("images", results["images"]) // 1000 for c in results["curves"].values()})
    fig.suptitle(f"Time to quality: {' or '.join(f'{b} k' for b in budgets)} images per schedule")
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="lower center", ncol=2, fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, 0.05 + 0.03 * ((len(results["curves"]) - 1) // 2), 1, 1))
    return legible(fig)


def comparison_figure(result: dict):
    """Each candidate minus the baseline, sample by sample: the mean difference in percentage points
    with a bar of two standard errors each way, mask match on the left, appearance on the right; a
    bar that crosses 0 is not a difference.

    ``result``: :func:`bodyimage_lite.experiments.comparison.compare`'s record. Returns the Figure.
    """
    rows = result["candidates"]
    labels = [r["label"] for r in rows]
    y = np.arange(len(rows))[::-1]
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 1.6 + 0.45 * len(rows)), sharey=True)
    for ax, (measure, title) in zip(
        axes, (("mask_match", "mask match"), ("appearance_match", "appearance match")), strict=True
    ):
        mean = np.array([100 * r["paired"][measure]["mean"] for r in rows])
        se = np.array([100 * r["paired"][measure]["se"] for r in rows])
        ax.axvline(0, color="0.3", lw=1)
        for m, s, row in zip(mean, se, y, strict=True):
            # green or red: beyond two standard errors, a difference; grey: not one
            colour = ("tab:green" if m > 0 else "tab:red") if abs(m) > 2 * s else "0.45"
            ax.errorbar(m, row, xerr=2 * s, fmt="o", color=colour, elinewidth=2, capsize=4)
        ax.set(title=title, xlabel="points (± 2 standard errors)")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, labels)
    base = result["baseline"]
    fig.suptitle(
        f"candidate minus baseline, sample by sample: against {base['label']}, {result['n']} samples of {result['test_set']}",
        fontsize=10,
    )
    fig.tight_layout()
    return legible(fig)


def error_branch_figure(record: dict):
    """The error branch along a run (:func:`bodyimage_lite.experiments.error_branch.watch_error_branch`):
    left, the share of the final convolution's outputs above 0 (near 0: the ReLU passes nothing, the
    branch is dead from ``record["dead_from"]``) and that convolution's bias per colour channel; middle, the standard deviation of each
    error-branch layer's output (log scale: a blow-up shows as a jump) and, in black, how much ê changes
    with the posture (near 0: a frozen branch, dead too); right, each layer's mean Adam
    update size (log scale). Returns the Figure."""
    fig, (ax, cx, bx) = plt.subplots(1, 3, figsize=(13.5, 3.8))
    its = record["iteration"]
    ax.plot(its, [100 * p for p in record["positive"]], "-", color="k", label="outputs > 0 (%)")
    ax.set(xlabel="iteration", ylabel="final conv outputs > 0 (%)", ylim=(-2, 102))
    twin = ax.twinx()
    for c, colour in enumerate(("tab:red", "tab:green", "tab:blue")):
        twin.plot(its, [b[c] for b in record["bias"]], ":", color=colour, label=f"bias {'RGB'[c]}")
    twin.set_ylabel("final conv bias (dotted, R G B)")
    dead = record.get("dead_from")
    ax.set_title(f"error branch dead from iteration {dead:,}" if dead else "error branch alive")
    names = sorted(record["layers"][0], key=lambda n: (not n.startswith("deconv"), n)) if its else []
    for name in names:
        cx.plot(its, [layer[name][1] for layer in record["layers"]], "-", label=name)
        bx.plot(its, [u.get(name, np.nan) for u in record["updates"]], "-", label=name)
    if record.get("spread"):
        cx.plot(its, record["spread"], "-", color="k", lw=2, label="ê across postures")
        cx.legend(fontsize=7, loc="best", ncol=2)
    cx.set(xlabel="iteration", ylabel="std of the layer's output", yscale="log", title="activations by layer")
    bx.set(xlabel="iteration", ylabel="mean |Adam update|", yscale="log", title="update size by layer")
    for axis in (ax, bx, cx):
        axis.grid(alpha=0.3)
    if names:
        bx.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return legible(fig)
