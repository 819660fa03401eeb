"""Figures of the network and its training: the architecture drawn from its layer table, the
schedules, losses, errors while it trains, and a model's stages."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

from bodyimage_lite.config import PAPER_THRESHOLD
from bodyimage_lite.figures.common import legible
from bodyimage_lite.formatting import percent
from bodyimage_lite.masks import body_mask
from bodyimage_lite.model import layer_table
from bodyimage_lite.schedules import schedule_curves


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
    image: np.ndarray,
    s_hat: np.ndarray,
    e_hat: np.ndarray,
    iteration: int,
    threshold: float = PAPER_THRESHOLD,
):
    """One training sample: ground truth, prediction, predicted error, and the mask at a provisional T."""
    fig, axes = plt.subplots(1, 4, figsize=(9, 2))
    panels = [
        (image, "ground truth"),
        (np.clip(s_hat, 0, 1), "predicted image"),
        (np.clip(e_hat / 0.3, 0, 1), "predicted error (0-0.3)"),
        (body_mask(e_hat, threshold).astype(np.float32), f"mask at T={threshold} (provisional)"),
    ]
    for ax, (img, title) in zip(axes, panels):
        ax.imshow(img, vmin=0, vmax=1)
        ax.set_title(title, fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(f"iteration {iteration}", fontsize=9)
    return fig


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

    ``model``: a :class:`bodyimage_lite.model.BodyImageNet` (only its structure is read); the boxes
    come from :func:`bodyimage_lite.model.layer_table` (a forward pass of one motor state, on the
    model's own weights), so a model of another size or width draws its own shapes. FC: fully connected; R: reshape; D: nearest
    upsampling to the size after the arrow, then a 3x3 valid convolution; C: a 3x3 valid
    convolution. Each box: output shape (channels×height×width), activation, parameters. The
    trunk on the left, the image branch (ŝ) above, the error branch (ê) below. Returns the Figure.
    """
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

    Drawn with :func:`bodyimage_lite.schedules.schedule_curves`; each label gets the profile's
    iterations × batch size = images seen. The LR on a log scale. Returns the Figure.
    """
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


def error_histograms_figure(
    errors: dict, high: float = 0.4, bins: int = 80, paper_threshold: float = PAPER_THRESHOLD
):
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
        ax.set_title(
            f"{label}\n{percent(body_mask(e, paper_threshold).mean())} of ê ≤ {paper_threshold}", fontsize=10
        )
        ax.set_xlabel("predicted error ê")
    axes[0, 0].set_ylabel("density (log)")
    fig.tight_layout()
    return legible(fig)


def losses_figure(history, title: str = "", window: int = 25):
    """L_rec and L_err of a run, each logged value (light) and its running mean over ``window`` rows (dark).

    history: (n, 6) rows of a run's ``losses.csv`` (iteration, loss, l_rec, l_err, lr, alpha),
    e.g. ``runs.read_losses(run)``; the iterations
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


def training_stages_figure(stages: list[dict], object_name: str = "tool"):
    """The object's share in the body mask and the arm's mask match against the training images seen,
    one point per stage. ``stages``: :func:`bodyimage_lite.lesson_setup.training_stages`'s rows."""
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
