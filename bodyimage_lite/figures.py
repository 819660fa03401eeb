"""Figures like the paper's (Fig. 3 to Fig. 7) and the kit's own diagnostics.

Every function returns a matplotlib Figure; :func:`save_figure` writes it atomically.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # headless, matplotlib falls back to Agg by itself
import numpy as np


def save_figure(fig, path, dpi: int = 110) -> Path:
    """Save ``fig`` to ``path`` (atomically, the format from the suffix) and close it; return the path."""
    from .runs import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def image_grid(rows: list[tuple[str, np.ndarray]], vmax: dict | None = None, cell=(1.3, 1.0)):
    """A figure of image rows: [(label, (n, h, w) or (n, h, w, 3) array), ...], one column a sample.

    uint8 arrays are shown as 0-255, floats as 0-1 unless ``vmax`` {label: value} says otherwise;
    2-D images in grey, or in viridis for the labels in ``vmax``. ``cell``: inches per image
    (width, height). Returns the matplotlib Figure.
    """
    vmax = vmax or {}
    n = len(rows[0][1])
    fig, axes = plt.subplots(len(rows), n, figsize=(cell[0] * n + 1.2, cell[1] * len(rows)), squeeze=False)
    for r, (label, imgs) in enumerate(rows):
        for c in range(n):
            img, ax = np.asarray(imgs[c]), axes[r, c]
            top = vmax.get(label, 255 if img.dtype == np.uint8 else 1.0)
            if img.ndim == 2:
                ax.imshow(img, cmap="viridis" if label in vmax else "gray", vmin=0, vmax=top)
            else:
                ax.imshow(img if img.dtype == np.uint8 else np.clip(img / top, 0, 1))
            ax.set_xticks([])
            ax.set_yticks([])
        axes[r, 0].set_ylabel(label, rotation=0, ha="right", va="center", fontsize=9)
    fig.subplots_adjust(wspace=0.05, hspace=0.05)
    return fig


def dataset_figure(ds, n: int = 6, backgrounds=None):
    """Like the paper's Fig. 3: the arm on green, the background drawn for it, the composite.

    The backgrounds are drawn again from each sample's own random stream, so they are the very
    ones used when the data set was made (``backgrounds`` defaults to the data set's source).
    """
    from .backgrounds import make_backgrounds
    from .dataset import area_downsample, sample_rng

    source = backgrounds or make_backgrounds(ds.meta["backgrounds"])
    bgs = []
    for i in range(n):
        rng = sample_rng(ds.meta["seed"], i)
        ds.arm.sample(rng)  # the motor state comes first in the stream
        bgs.append(area_downsample(source(rng), ds.size))
    return image_grid(
        [
            ("arm on green\n(qibullet)", ds.clean[:n]),
            ("background", np.stack(bgs)),
            ("composite", ds.images[:n]),
            ("body mask", ds.body_mask()[:n].astype(np.float32)),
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


def loss_figure(history: np.ndarray, cfg=None):
    """Loss curves from a run's history rows (iteration, loss, l_rec, l_err, lr, alpha)."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3))
    a.plot(history[:, 0], history[:, 2], label="L_rec (image)")
    a.plot(history[:, 0], history[:, 3], label="L_err (error)")
    a.set_yscale("log")
    a.set_xlabel("iteration")
    a.legend()
    a.set_title("losses")
    b.plot(history[:, 0], history[:, 4] / history[:, 4].max(), label="LR / peak")
    b.plot(history[:, 0], history[:, 5], label="alpha")
    b.set_xlabel("iteration")
    b.legend()
    b.set_title("schedules")
    fig.tight_layout()
    return fig


def progress_figure(
    image: np.ndarray, s_hat: np.ndarray, e_hat: np.ndarray, iteration: int, threshold: float = 0.056
):
    """One training sample: ground truth, prediction, predicted error, and the mask at a provisional T."""
    fig, axes = plt.subplots(1, 4, figsize=(9, 2))
    panels = [
        (image, "ground truth"),
        (np.clip(s_hat, 0, 1), "predicted image"),
        (np.clip(e_hat / 0.3, 0, 1), "predicted error (0-0.3)"),
        ((e_hat <= threshold).astype(np.float32), f"mask at T={threshold} (provisional)"),
    ]
    for ax, (img, title) in zip(axes, panels):
        ax.imshow(img, vmin=0, vmax=1)
        ax.set_title(title, fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(f"iteration {iteration}", fontsize=9)
    return fig


def masked_on_white(image: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Show masked-out components as transparent (white): (..., 3) float in [0, 1]."""
    return np.where(mask, image, 1.0)


def results_figure(images, s_hat, e_hat, threshold: float, error_vmax: float = 0.3):
    """Like the paper's Fig. 4: ground truth, s_hat, e_hat, mask, masked s_hat (5 rows, one column a sample).

    All arrays (n, h, w, 3) float in [0, 1] (images may be uint8).
    """
    images = images / 255.0 if images.dtype == np.uint8 else images
    mask = e_hat <= threshold
    return image_grid(
        [
            ("ground truth\ns", images),
            ("predicted\nimage ŝ", np.clip(s_hat, 0, 1)),
            ("predicted\nerror ê", np.clip(e_hat / error_vmax, 0, 1)),
            (f"mask\nê ≤ {threshold:.3f}", mask.astype(np.float32)),
            ("masked\nprediction", masked_on_white(np.clip(s_hat, 0, 1), mask)),
        ]
    )


def histogram_figure(errors: np.ndarray, result, paper_threshold: float = 0.056, bins: int = 200):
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
        ax.set_title(f"IoU {mask_scores[c]:.0%}\napp {appearance_scores[c]:.0%}", fontsize=7)
    return fig


def sweep_figure(model, threshold: float, n_steps: int = 9, joint_names=None):
    """Like the paper's Fig. 7: from [0, 0, 0, 0] (normalised), each joint swept from -1 to 1.

    Two rows a joint: the predicted image and the masked prediction.
    """
    from .config import arm_for
    from .inference import predict

    arm = arm_for(model.config.joints)
    names = joint_names or arm.joint_names
    steps = np.linspace(-1, 1, n_steps)
    fig, axes = plt.subplots(
        2 * len(names), n_steps, figsize=(1.2 * n_steps + 1.3, 1.0 * 2 * len(names)), squeeze=False
    )
    for j, name in enumerate(names):
        unit = np.zeros((n_steps, arm.n_joints))
        unit[:, arm.joint_names.index(name)] = steps
        s_hat, e_hat = predict(model, arm.denormalise(unit))
        for c in range(n_steps):
            axes[2 * j, c].imshow(s_hat[c])
            axes[2 * j + 1, c].imshow(masked_on_white(s_hat[c], e_hat[c] <= threshold))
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


# --- lessons 05 and 06: fonts, the measures' pictures, where masks fail, sweeps against the truth ----

# Colours of the agreement codes of :data:`bodyimage_lite.analysis.AGREEMENT` (0-3):
# right in the world (dark), right on the body (light), missed (blue), extra (red).
AGREEMENT_COLOURS = ("#202020", "#e0e0e0", "#2f6fd6", "#d63a2f")


def legible(fig, min_size: float = 10):
    """Raise every text of ``fig`` (titles, labels, ticks, legends) to at least ``min_size`` points.

    For the figures drawn with small fonts (Fig. 6, Fig. 7); returns ``fig``.
    """
    from matplotlib.text import Text

    for text in fig.findobj(Text):
        if text.get_fontsize() < min_size:
            text.set_fontsize(min_size)
    return fig


def _agreement_cmap():
    from matplotlib.colors import ListedColormap

    return ListedColormap(AGREEMENT_COLOURS)


def _agreement_legend(fig, labels=None, **kw):
    """A legend of the four agreement colours, outside the axes (right of the figure by default)."""
    from matplotlib.patches import Patch

    from .analysis import AGREEMENT

    handles = [
        Patch(facecolor=c, edgecolor="0.4", label=name)
        for c, name in zip(AGREEMENT_COLOURS, labels or AGREEMENT)
    ]
    kw = {"loc": "center left", "bbox_to_anchor": (1.0, 0.5), "fontsize": 10, "frameon": False, **kw}
    return fig.legend(handles=handles, **kw)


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
        axes[2, c].imshow(code[..., c], cmap=_agreement_cmap(), vmin=-0.5, vmax=3.5)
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
    _agreement_legend(fig, labels=("neither", "both", "missed", "extra"))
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
    ax.axvline(mean, color="tab:orange", lw=2, label=f"mean ± std: {mean:.1%} ± {std:.1%}")
    ax.axvline(median, color="k", ls="--", lw=1.5, label=f"median: {median:.1%}")
    ax.axvline(
        high, color="tab:green", ls=":", lw=2, label=f"{(mm > high).mean():.0%} of samples above {high:.0%}"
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
    labels = ["no arm" if r["to"] == 0 else f"{r['from']:.0%}-{r['to']:.0%}" for r in rows]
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
        axes[0].text(i, v + 0.02, f"{v:.0%}", ha="center", va="bottom", fontsize=10)
    axes[0].set_ylim(0, 1.1)
    axes[0].set_ylabel("share of wrong components", fontsize=10)
    axes[0].set_title(f"the edge band is only {fails['edge_area']:.0%} of the image", fontsize=11)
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
    """Per-pixel agreement maps (:func:`bodyimage_lite.analysis.pixel_agreement`) of n samples in a row,
    with a colour legend. true_mask (n, h, w) bool, pred_mask (n, h, w, 3) bool; ``titles``: n strings."""
    from .analysis import pixel_agreement

    code = pixel_agreement(true_mask, pred_mask)
    n = len(code)
    fig, axes = plt.subplots(1, n, figsize=(cell * n, cell * 0.85), squeeze=False)
    for i, ax in enumerate(axes[0]):
        ax.imshow(code[i], cmap=_agreement_cmap(), vmin=-0.5, vmax=3.5, interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        if titles is not None:
            ax.set_title(titles[i], fontsize=10)
    fig.subplots_adjust(wspace=0.05)
    _agreement_legend(fig, bbox_to_anchor=(0.91, 0.5))
    return fig


def explorer_figure(explorer, motors, labels=None):
    """A static picture of the motor explorer (:class:`bodyimage_lite.widgets.MotorExplorer`): its four
    views for each posture of ``motors`` (k, 4) rad, one row a posture; the explorer's own posture is
    put back afterwards. ``labels``: k row labels (default: the angles)."""
    from .config import ARM

    motors = ARM.check_motor(motors)
    before = explorer.motor.copy()
    titles = ["predicted image ŝ", f"error ê (0 to {explorer.error_vmax:g})", "mask ê ≤ T", "masked ŝ"]
    fig, axes = plt.subplots(len(motors), 4, figsize=(10, 1.95 * len(motors) + 0.3), squeeze=False)
    try:
        for r, m in enumerate(motors):
            explorer.set_motor(m)
            v = explorer.views()
            tiles = [
                v["image"],
                np.clip(v["error"] / explorer.error_vmax, 0, 1),
                v["mask"].astype(float),
                v["masked"],
            ]
            for c, img in enumerate(tiles):
                axes[r, c].imshow(img, vmin=0, vmax=1)
                axes[r, c].set_xticks([])
                axes[r, c].set_yticks([])
                if r == 0:
                    axes[0, c].set_title(titles[c], fontsize=11)
            label = labels[r] if labels is not None else "[" + ", ".join(f"{a:+.2f}" for a in m) + "] rad"
            axes[r, 0].set_ylabel(
                f"{label}\nbody {v['mask'].mean():.0%}", rotation=0, ha="right", va="center", fontsize=10
            )
    finally:
        explorer.set_motor(before)
    fig.suptitle(f"the explorer at T = {explorer.threshold:.3f}", fontsize=11)
    fig.subplots_adjust(wspace=0.04, hspace=0.08, left=0.22)
    return fig


def sweep_truth_figure(results: dict):
    """Sweeps scored against the true render: {joint name: :func:`bodyimage_lite.analysis.sweep_against_truth`
    of that joint's sweep}. Top row: mask match (IoU) along each sweep; bottom row: the true and the
    predicted body fraction. The x axis is the swept joint's angle (rad)."""
    from .config import ARM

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
    from .analysis import pixel_agreement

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
            {"cmap": _agreement_cmap(), "vmin": -0.5, "vmax": 3.5, "interpolation": "nearest"},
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
    _agreement_legend(fig, bbox_to_anchor=(0.865, 0.5))
    return fig


# --- lessons 01 and 02: Eq. 1's variance maps; images side by side with a zoomed window -------------


def variance_maps_figure(images, variance_maps, true_mask, vmax: float = 0.08, exact_maps=None):
    """Eq. 1 on images, one column a sample: the image, its kNN conditional variance, its true body.

    images (n, h, w, 3) uint8 or float in [0, 1]; variance_maps (n, h, w, 3) float, Var(s_i | m) in
    (image units in [0, 1])^2, drawn as the mean over R, G and B in viridis from 0 to ``vmax``, with
    a colour bar; true_mask (n, h, w) bool. ``exact_maps`` (n, h, w, 3), if given: the exact variance
    at the same postures (each revisited with many backgrounds, :func:`bodyimage_lite.ceiling.revisit`),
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
    from matplotlib.patches import Rectangle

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


# --- lesson 03: the network drawn from the model, the schedules, errors during training -------------


def _shape_text(shape) -> str:
    """(32, 15, 20) -> '32×15×20'."""
    return "×".join(str(v) for v in shape)


def _layer_label(row: dict) -> str:
    """The text of one layer's box in :func:`architecture_figure`, from a ``model.layer_table`` row."""
    out, act, par = _shape_text(row["output"]), row["activation"], f"{row['params']:,} par."
    if row["type"] == "Linear":
        return f"FC\n{row['input'][0]} → {row['output'][0]}\n{act}\n{par}"
    number = int(row["layer"].rsplit(".", 1)[1]) + 1
    if ".deconv." in row["layer"]:
        return f"D{number} ↑{_shape_text(row['input'][1:])}\nconv 3×3\n{out}\n{act}\n{par}"
    return f"C{number}\nconv 3×3\n{out}\n{act}\n{par}"


def architecture_figure(model):
    """The network drawn from the model itself, like the paper's Fig. 2, with every shape.

    ``model``: a :class:`bodyimage_lite.model.BodyImageNet`; the boxes come from
    :func:`bodyimage_lite.model.layer_table` (a forward pass of one motor state), so a model of
    another size or width draws its own shapes. FC: fully connected; R: reshape; D: nearest
    upsampling to the size after the arrow, then a 3x3 valid convolution; C: a 3x3 valid
    convolution. Each box: output shape (channels×height×width), activation, parameters. The
    trunk on the left, the image branch (ŝ) above, the error branch (ê) below. Returns the Figure.
    """
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

    from .model import layer_table

    rows = layer_table(model)
    trunk = [r for r in rows if r["layer"].startswith("trunk")]
    branches = [
        ("image_branch", 1.5, "ŝ (image)", "#cfe2f3", "image branch"),
        ("error_branch", -1.5, "ê (error)", "#fde4c8", "error branch"),
    ]
    step, bw, bh = 1.9, 1.55, 1.45  # column pitch, box width and height (data units)
    n_branch = max(sum(r["layer"].startswith(b[0]) for r in rows) for b in branches)
    n_cols = 2 + len(trunk) + n_branch + 1
    fig, ax = plt.subplots(figsize=(0.68 * n_cols * step, 5.3))
    ax.set_xlim(-0.1, n_cols * step)
    ax.set_ylim(-3.1, 2.75)
    ax.axis("off")

    def box(col, y, text, colour):
        x = col * step
        ax.add_patch(
            FancyBboxPatch(
                (x, y - bh / 2), bw, bh, boxstyle="round,pad=0.02,rounding_size=0.08", fc=colour, ec="0.3"
            )
        )
        ax.text(x + bw / 2, y, text, ha="center", va="center", fontsize=10)
        return x, y

    def arrow(a, b):
        ax.add_patch(
            FancyArrowPatch(
                (a[0] + bw, a[1]), b, arrowstyle="-|>", mutation_scale=12, color="0.3", shrinkA=1, shrinkB=1
            )
        )

    def caption(col_from, col_to, y, text):
        ax.text((col_from * step + col_to * step + bw) / 2, y, text, ha="center", va="center", fontsize=10)

    prev = box(0, 0, f"motor\nstate m\n{trunk[0]['input'][0]}", "white")
    for i, r in enumerate(trunk):
        prev, last = box(1 + i, 0, _layer_label(r), "#e6e6e6"), prev
        arrow(last, prev)
    col = 1 + len(trunk)
    seed = box(col, 0, f"R\nreshape\n{_shape_text(model.seed_shape)}", "#e6e6e6")
    arrow(prev, seed)
    caption(1, col, -(bh / 2 + 0.25), f"trunk: {sum(r['params'] for r in trunk):,} parameters")
    for name, y, out_name, colour, title in branches:
        layers = [r for r in rows if r["layer"].startswith(name)]
        prev = seed
        for i, r in enumerate(layers):
            prev, last = box(col + 1 + i, y, _layer_label(r), colour), prev
            arrow(last, prev)
        arrow(
            prev, box(col + 1 + len(layers), y, f"{out_name}\n{_shape_text(layers[-1]['output'])}", "white")
        )
        where = y + np.sign(y) * (bh / 2 + 0.25)
        caption(
            col + 1, col + len(layers), where, f"{title}: {sum(r['params'] for r in layers):,} parameters"
        )
    total = sum(r["params"] for r in rows)
    ax.set_title(
        f"the network at {model.config.height}×{model.config.width}, {model.config.filters} filters: "
        f"{total:,} trainable parameters (shapes: channels×height×width)",
        fontsize=11,
    )
    ax.text(
        0,
        -3.05,
        "FC fully connected · R reshape · D nearest upsampling (↑ to that size), then a 3×3 convolution "
        "· C 3×3 convolution · all convolutions stride 1, no padding",
        fontsize=10,
        va="bottom",
    )
    fig.tight_layout()
    return legible(fig)


def schedules_figure(profiles: dict):
    """The LR and alpha schedules of training profiles: {label: TrainConfig}, two panels against iteration.

    Drawn with :func:`bodyimage_lite.training.schedule_curves`; each label gets the profile's
    iterations × batch size = images seen. The LR on a log scale. Returns the Figure.
    """
    from .training import schedule_curves

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
    for label, cfg in profiles.items():
        c = schedule_curves(cfg, n_points=400)
        images = cfg.iterations * cfg.batch_size
        name = f"{label}: {cfg.iterations:,} × {cfg.batch_size} = {images / 1e6:.2g} M images"
        axes[0].plot(c["iteration"], c["lr"], label=name)
        axes[1].plot(c["iteration"], c["alpha"], label=name)
    axes[0].set(xlabel="iteration", ylabel="learning rate", title="learning rate (Adam), linear")
    axes[1].set(
        xlabel="iteration", ylabel="α", title="α, the weight of L_err, linear then 1", ylim=(-0.03, 1.05)
    )
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(
        handles,
        labels,
        loc="upper center",
        bbox_to_anchor=(0.5, 0.0),
        ncol=min(len(labels), 2),
        fontsize=10,
        frameon=False,
    )
    fig.tight_layout()
    return legible(fig)


def error_histograms_figure(errors: dict, high: float = 0.4, bins: int = 80, paper_threshold: float = 0.056):
    """Histograms of predicted errors at several points of training, side by side (log density).

    errors: {label: e_hat of any shape, float}, e.g. {"iteration 200": ..., "pretrained": ...};
    each panel the normalised histogram over [0, ``high``] and the share of components below the
    paper's T (a dotted line). A body mode shows as a low-error bump growing on the left. Returns the Figure.
    """
    n = len(errors)
    fig, axes = plt.subplots(1, n, figsize=(2.9 * n + 0.6, 2.9), sharey=True, squeeze=False)
    for ax, (label, e) in zip(axes[0], errors.items()):
        e = np.asarray(e, np.float64).ravel()
        ax.hist(e, bins=bins, range=(0, high), density=True, color="0.55")
        ax.axvline(paper_threshold, color="r", ls=":", lw=1.2)
        ax.set_yscale("log")
        ax.set_xlim(0, high)
        ax.set_title(f"{label}\n{(e <= paper_threshold).mean():.1%} of ê ≤ {paper_threshold}", fontsize=10)
        ax.set_xlabel("predicted error ê")
    axes[0, 0].set_ylabel("density (log)")
    fig.tight_layout()
    return legible(fig)


# --- lesson 04: mask match against T (for insight), kNN dispersion beside e_hat ---------------------


def threshold_curve_figure(curve: dict, marks: dict, title: str = "", others: dict | None = None):
    """Mean mask match against the threshold, with chosen thresholds marked.

    curve: :func:`bodyimage_lite.analysis.mask_match_vs_threshold`'s {"threshold", "mean", "std"};
    marks: {label: T} drawn as vertical lines (e.g. the GMM's T, the paper's 0.056); the legend
    sits below the axes. others: {label: curve} drawn beside it (e.g. the data's ceiling, from
    :mod:`bodyimage_lite.ceiling`). Returns the Figure.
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
    from matplotlib.colors import LogNorm

    cov = np.broadcast_to(np.asarray(coverage)[..., None], np.shape(e_hat)).ravel()
    x, y = np.asarray(e_star).ravel(), np.asarray(e_hat).ravel()
    groups = (
        ("body (coverage 1)", cov >= 1),
        ("outline (0 < coverage < 1)", (cov > 0) & (cov < 1)),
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
    :func:`bodyimage_lite.analysis.knn_abs_deviation` and the predicted errors); true_mask (n, h, w)
    bool. Left: one column a sample, rows image / kNN dispersion / ê (both the mean of R, G, B, one
    colour scale 0 to ``vmax`` with its bar) / true body. Right: ê against the kNN dispersion for
    ``n_points`` random components each of body and world. Returns the Figure.
    """
    from matplotlib.gridspec import GridSpec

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
        pick = rng.choice(pick, min(n_points, pick.size), replace=False) if pick.size else pick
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


def losses_figure(history, title: str = "", window: int = 25):
    """L_rec and L_err of a run, each logged value (light) and its running mean over ``window`` rows (dark).

    history: (n, 6) rows of a run's ``losses.csv`` (iteration, loss, l_rec, l_err, lr, alpha),
    e.g. ``np.loadtxt(run / "losses.csv", delimiter=",", skiprows=1, ndmin=2)``; the iterations
    where alpha is still below 1 are shaded. Returns the Figure.
    """
    h = np.asarray(history, np.float64).reshape(-1, 6)
    w = max(1, min(int(window), len(h)))
    kernel = np.ones(w) / w
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.0), sharex=True)
    ramp = h[h[:, 5] < 1, 0]
    for ax, col, name, colour in (
        (axes[0], 2, "L_rec (image)", "tab:blue"),
        (axes[1], 3, "L_err (error)", "tab:orange"),
    ):
        ax.plot(h[:, 0], h[:, col], color=colour, alpha=0.3, lw=0.8)
        if len(h) >= w:
            ax.plot(h[w - 1 :, 0], np.convolve(h[:, col], kernel, mode="valid"), color=colour, lw=1.8)
        if ramp.size:
            ax.axvspan(0, ramp.max(), color="0.9", zorder=0)
        ax.set(xlabel="iteration", title=name)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("loss (mean absolute error)")
    note = f"light: every logged value; dark: running mean over {w} rows; grey: α still ramping up"
    fig.suptitle(f"{title}\n{note}" if title else note, fontsize=10)
    fig.tight_layout()
    return legible(fig)


def sample_efficiency_figure(results: dict):
    """Mask match against the number of babbled samples (log scale), one colour per motor dimension:
    the network (solid) beside lesson 01's kNN estimate with the paper's rule (dashed) and with T
    chosen on training truth (dotted); x marks a run with no body mode; a thin line, the score of an
    empty mask everywhere (the share of test images without the arm: IoU 1 each).

    ``results``: :func:`bodyimage_lite.babbling.run_sample_efficiency`'s. Returns the Figure.
    """
    from .babbling import curves

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for (d, c), colour in zip(sorted(curves(results).items()), ("tab:blue", "tab:orange", "tab:green")):
        for what, style, label in (
            ("network", "-o", "network"),
            ("knn", "--s", "kNN, paper's rule"),
            ("knn_truth_t", ":^", "kNN, T from training truth"),
        ):
            y = 100 * c[what]
            if np.isnan(y).all() and what == "knn_truth_t":
                continue  # results made before that estimate existed
            ax.plot(c["n"], y, style, color=colour, label=f"{d} motor dims: {label}")
            failed = np.isnan(y)
            ax.plot(c["n"][failed], np.zeros(failed.sum()), "x", color=colour, ms=9, mew=2)
    empty = sorted(results.get("empty_mask", {}).items())
    if empty:
        for _, share in empty:
            ax.axhline(100 * share, color="0.5", lw=0.8, ls="-.")
        ax.annotate(
            "an empty mask everywhere: " + ", ".join(f"{100 * v:.0f} % ({d} dims)" for d, v in empty),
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
        title=f"same {results['iterations']:,} optimiser steps for every size",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9)
    return legends_below(fig, ncol=2)


def time_to_quality_figure(results: dict):
    """Validation mask match against CPU minutes of training, one line per schedule; a schedule whose
    error branch died ends in an x. ``results``: :func:`bodyimage_lite.time_to_quality.run_time_to_quality`'s."""
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name, c in results["curves"].items():
        pts = [(t, 100 * m) for t, m in zip(c["minutes"], c["mask_match"]) if m is not None]
        label = name + (" (error branch died)" if c.get("died") else "")
        (line,) = ax.plot(*zip(*pts), "-o", label=label) if pts else ax.plot([], [], "-o", label=label)
        if c.get("died"):
            ax.plot(
                [pts[-1][0] if pts else 0],
                [pts[-1][1] if pts else 0],
                "x",
                color=line.get_color(),
                ms=10,
                mew=2,
            )
    ax.set(
        xlabel="training CPU minutes",
        ylabel="mask match on the validation set (%)",
        ylim=(0, 100),
        title=f"{results['images'] // 1000} k images per schedule",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9, loc="lower right")
    fig.tight_layout()
    return legible(fig)


def training_stages_figure(stages: list[dict], object_name: str = "tool"):
    """The object's share in the body mask and the arm's mask match against the training images seen,
    one point per stage. ``stages``: :func:`bodyimage_lite.lessons.training_stages`'s rows."""
    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    k = [r["images"] / 1000 for r in stages]
    ax.plot(k, [100 * r["mask_match"] for r in stages], "-o", label="the arm's mask match")
    shares = [(x, 100 * r["object_share"]) for x, r in zip(k, stages) if r["object_share"] is not None]
    if shares:
        ax.plot(*zip(*shares), "-o", label=f"the {object_name}'s components in the body mask")
    ax.set(
        xlabel="training images seen (k)",
        ylabel="on the validation set (%)",
        ylim=(0, 100),
        xlim=(0, 1.05 * max(k)),
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9, loc="upper left")  # the data start at the first stage's budget
    fig.tight_layout()
    return legible(fig)
