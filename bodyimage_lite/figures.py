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
    from .config import ARM
    from .dataset import area_downsample, sample_rng

    source = backgrounds or make_backgrounds(ds.meta["backgrounds"])
    bgs = []
    for i in range(n):
        rng = sample_rng(ds.meta["seed"], i)
        ARM.sample(rng)  # the motor state comes first in the stream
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
    from .config import ARM
    from .inference import predict

    names = joint_names or ARM.joint_names
    steps = np.linspace(-1, 1, n_steps)
    fig, axes = plt.subplots(
        2 * len(names), n_steps, figsize=(1.2 * n_steps + 1.3, 1.0 * 2 * len(names)), squeeze=False
    )
    for j, name in enumerate(names):
        unit = np.zeros((n_steps, len(names)))
        unit[:, j] = steps
        s_hat, e_hat = predict(model, ARM.denormalise(unit))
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
