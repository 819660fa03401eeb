"""Helpers the lesson notebooks (``notebooks/``) call: data, a model and small analyses.

Every notebook's setup cell calls :func:`lesson_data` and, from lesson 03 on, :func:`lesson_model`.
Both print one line that says what they found or made:

- data: ``data/pepper_train.npz`` / ``data/pepper_test.npz`` when they exist (``bodyimage
  generate``); else small sets generated once into ``data/lesson_cache/`` and reused. With
  ``BODYIMAGE_FAST=1`` (CI) always the small "fast" sets (240 training, 120 test samples).
- model: the shipped ``data/pretrained/model.pt`` and its ``threshold.json`` when present; else a
  small model trained once into ``runs/lesson_cache/`` (the ``ci`` profile under FAST: seconds, and
  it has barely learnt anything; otherwise a few-minute run) and reused.

Analyses that the notebooks show and the tests check live here too (layer table, metric tables,
where the masks fail), so that no logic lives only in a notebook.
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import PAPER_RESULTS, ModelConfig, profile
from .evaluation import TestScores, score_predictions

REPO_ROOT = Path(__file__).resolve().parent.parent
DATA_DIR = REPO_ROOT / "data"
DATA_CACHE = DATA_DIR / "lesson_cache"
RUN_CACHE = REPO_ROOT / "runs" / "lesson_cache"

FAST = os.environ.get("BODYIMAGE_FAST") == "1"

# (n_train, n_test) of the generated lesson sets; seeds are the kit's: 0 for training, 1 for test.
FAST_SIZES = (240, 120)
SMALL_SIZES = (2000, 500)
TRAIN_SEED, TEST_SEED = 0, 1
# "A few minutes" on a 2-core CPU when no pretrained model is there and FAST is off.
SMALL_PROFILE = dict(iterations=1200, batch_size=32, lr_start=2e-3, checkpoint_every=300)


def _show(path: Path) -> str:
    """A path relative to the repository when it is inside it (for messages)."""
    path = Path(path)
    return str(path.relative_to(REPO_ROOT)) if path.is_relative_to(REPO_ROOT) else str(path)


def is_fast() -> bool:
    """``BODYIMAGE_FAST=1`` read now (the module constant :data:`FAST` is read at import)."""
    return os.environ.get("BODYIMAGE_FAST") == "1"


def _cached_set(path: Path, n: int, seed: int, backgrounds: str, workers: int, progress: bool):
    """Load ``path`` if it holds ``n`` samples of ``seed``; else (re)generate it. Returns (Dataset, made?)."""
    from .dataset import DatasetError, generate_dataset, load_dataset

    if path.exists():
        try:
            ds = load_dataset(path)
            if len(ds) == n and ds.meta.get("seed") == seed and ds.meta.get("backgrounds") == backgrounds:
                return ds, False
        except DatasetError:
            pass  # a stale or broken cache file: make it again
    generate_dataset(path, n=n, seed=seed, backgrounds=backgrounds, workers=workers, progress=progress)
    return load_dataset(path), True


def lesson_data(fast: bool | None = None, cache_dir=None, progress: bool = True, verbose: bool = True):
    """(train_ds, test_ds) for the lessons; see the module docstring for which ones.

    ``fast`` defaults to ``BODYIMAGE_FAST=1``; ``cache_dir`` to ``data/lesson_cache/``.
    Generated sets are named ``train_n{n}_seed{seed}.npz`` / ``test_...`` and reused when present.
    """
    from .dataset import load_dataset

    fast = is_fast() if fast is None else fast
    real = DATA_DIR / "pepper_train.npz", DATA_DIR / "pepper_test.npz"
    if not fast and all(p.exists() for p in real):
        train, test = (load_dataset(p) for p in real)
        if verbose:
            print(f"lesson data: the kit's data sets {real[0].name} ({len(train)}) and {real[1].name} ({len(test)})")
        return train, test
    cache = Path(cache_dir) if cache_dir is not None else DATA_CACHE
    n_train, n_test = FAST_SIZES if fast else SMALL_SIZES
    # One worker under FAST: no process pool inside a notebook kernel, and a few seconds anyway.
    workers = 1 if fast else min(2, os.cpu_count() or 1)
    train, made_train = _cached_set(cache / f"train_n{n_train}_seed{TRAIN_SEED}.npz", n_train, TRAIN_SEED,
                                    "mixed", workers, progress)
    test, made_test = _cached_set(cache / f"test_n{n_test}_seed{TEST_SEED}.npz", n_test, TEST_SEED,
                                  "mixed", workers, progress)
    if verbose:
        how = "generated now" if (made_train or made_test) else "reused"
        why = "BODYIMAGE_FAST=1" if fast else "data/pepper_*.npz not found"
        print(f"lesson data: small sets ({why}), {how} in {cache}: {len(train)} training, {len(test)} test samples")
    return train, test


@dataclass
class LessonModel:
    """What :func:`lesson_model` returns (it unpacks as ``model, T, source``)."""

    model: object
    threshold: float
    source: str
    model_file: Path
    threshold_record: dict

    def __iter__(self):
        return iter((self.model, self.threshold, self.source))


def _threshold_for(model, train_motor, record: dict | None, cache_file: Path | None = None) -> tuple[float, str, dict]:
    """T from a stored record, else a fresh fit (the paper's GMM if it finds a body mode, else the
    log GMM, else whichever has a crossing), else the paper's 0.056 as a stand-in.

    ``cache_file``: where a fresh fit is kept for next time (only for the lessons' own cached runs).
    Returns (T, how, record).
    """
    from .inference import predict, threshold_states

    if record and record.get("threshold") is not None:
        return float(record["threshold"]), f"T = {record['threshold']:.3f} ({record.get('method', '?')})", record
    if cache_file is not None and cache_file.exists():
        with contextlib.suppress(OSError, json.JSONDecodeError, KeyError, TypeError):
            rec = json.loads(cache_file.read_text())
            return float(rec["threshold"]), rec["how"], rec
    _, errors = predict(model, threshold_states(train_motor))
    result = fit_lesson_threshold(errors)
    if result is not None:
        note = "" if result.body_mode_ok else ", no clear body mode yet"
        t, how, rec = result.threshold, f"T = {result.threshold:.3f} ({result.method}{note})", result.as_dict()
    else:
        t = PAPER_RESULTS["threshold"]
        how, rec = f"T = {t} (the paper's; this model's errors are not bimodal yet)", {"threshold": t, "method": "paper"}
    rec["how"] = how
    if cache_file is not None:
        cache_file.write_text(json.dumps(rec, indent=2))
    return float(t), how, rec


def lesson_model(train_ds=None, fast: bool | None = None, run_dir=None, prefer_pretrained: bool = True,
                 progress: bool = True, verbose: bool = True) -> LessonModel:
    """(model, T, source) for the lessons: the pretrained model, or a small one trained once and cached.

    ``train_ds``: the training set a model would be trained on and T fitted from (default:
    :func:`lesson_data`'s). ``run_dir`` defaults to ``runs/lesson_cache/<ci|small>``.
    """
    from .evaluation import PRETRAINED, load_threshold
    from .model import load_model
    from .pipeline import run_training

    fast = is_fast() if fast is None else fast
    pretrained = PRETRAINED / "model.pt"
    if prefer_pretrained and pretrained.exists():
        model, _ = load_model(pretrained)
        if train_ds is None and not (load_threshold(pretrained) or {}).get("threshold"):
            train_ds, _ = lesson_data(fast, verbose=False)
        t, how, record = _threshold_for(model, None if train_ds is None else train_ds.motor, load_threshold(pretrained))
        source = f"pretrained model {_show(pretrained)}"
        if verbose:
            print(f"lesson model: the {source}, {how}")
        return LessonModel(model, t, source, pretrained, record)
    if train_ds is None:
        train_ds, _ = lesson_data(fast, verbose=False, progress=progress)
    name = "ci" if fast else "small"
    run = Path(run_dir) if run_dir is not None else RUN_CACHE / f"{name}_n{len(train_ds)}"
    cfg = profile("ci") if fast else profile("quick", **SMALL_PROFILE)
    model_file = run / "model.pt"
    made = False
    if model_file.exists() and _same_training(run, cfg, train_ds):
        pass
    else:
        if run.exists():
            shutil.rmtree(run)  # our own cache: an interrupted or outdated run is simply redone
        run_training(train_ds, run, cfg, progress=progress)
        made = True
    model, _ = load_model(model_file)
    t, how, record = _threshold_for(model, train_ds.motor, load_threshold(model_file),
                                    cache_file=run / "lesson_threshold.json")
    kind = "the 'ci' profile (seconds; it has barely learnt)" if fast else "a few-minute profile"
    source = (f"small model trained with {kind}, {cfg.iterations} iterations on {len(train_ds)} samples, "
              f"{'trained now' if made else 'reused'} in {_show(run)}")
    if verbose:
        why = (f"no pretrained model ({_show(pretrained)} missing)" if not pretrained.exists()
               else "pretrained model not used (prefer_pretrained=False)")
        print(f"lesson model: {why}; {source}; {how}")
    return LessonModel(model, t, source, model_file, record)


def _same_training(run: Path, cfg, train_ds) -> bool:
    """Does the cached run use these settings and a training set of this size and seed?"""
    import dataclasses

    try:
        rec = json.loads((run / "config.json").read_text())
    except (OSError, json.JSONDecodeError):
        return False
    want = json.loads(json.dumps(dataclasses.asdict(cfg)))
    data = rec.get("data", {})
    return rec.get("train") == want and data.get("n") == len(train_ds) and data.get("seed") == train_ds.meta.get("seed")


# --- lesson 03: the architecture, layer by layer ------------------------------------------------

def layer_table(model=None, config: ModelConfig = ModelConfig()) -> list[dict]:
    """Every layer of the network with its input and output shapes, for one motor state.

    Forward hooks on the trunk's layers and on each branch's convolutions; the nearest-neighbour
    upsampling before each "deconvolution" shows as the input shape of its convolution.
    Returns rows {"layer", "type", "input", "output", "params"} (shapes without the batch axis).
    """
    import torch

    from .model import BodyImageNet

    if model is None:
        torch.manual_seed(0)
        model = BodyImageNet(config)
    rows, hooks = [], []

    def hook(name):
        def fn(module, inputs, output):
            rows.append({"layer": name, "type": type(module).__name__, "input": tuple(inputs[0].shape[1:]),
                         "output": tuple(output.shape[1:]),
                         "params": sum(p.numel() for p in module.parameters(recurse=False))})
        return fn

    for name, module in model.named_modules():
        if isinstance(module, (torch.nn.Linear, torch.nn.Conv2d)):
            hooks.append(module.register_forward_hook(hook(name)))
    try:
        with torch.no_grad():
            model.eval()
            model(torch.zeros(1, model.config.n_motor))
    finally:
        for h in hooks:
            h.remove()
    acts = {"trunk.0": "SELU", "trunk.2": "SELU"}
    for row in rows:
        if row["layer"].startswith("trunk"):
            row["activation"] = acts.get(row["layer"], "")
            if row["layer"] == "trunk.2":
                row["note"] = f"reshaped to {tuple(model.seed_shape)}"
        else:
            last = row["layer"].endswith("convs.2")
            row["activation"] = "ReLU" if last else "SELU"
            if ".deconv." in row["layer"]:
                row["note"] = f"after nearest upsampling to {row['input'][1:]}"
    return rows


def format_layer_table(rows: list[dict]) -> str:
    """A fixed-width text table of :func:`layer_table` rows, with the parameter total."""
    lines = [f"{'layer':28s} {'input':>14s} {'output':>14s} {'act':>5s} {'params':>7s}  note"]
    for r in rows:
        shp = lambda s: "x".join(str(v) for v in s)  # noqa: E731
        lines.append(f"{r['layer']:28s} {shp(r['input']):>14s} {shp(r['output']):>14s} {r['activation']:>5s} "
                     f"{r['params']:>7d}  {r.get('note', '')}")
    lines.append(f"{'total':28s} {'':>14s} {'':>14s} {'':>5s} {sum(r['params'] for r in rows):>7d}")
    return "\n".join(lines)


def schedule_curves(cfg=None, n_points: int = 200) -> dict:
    """The LR and alpha schedules of a training profile: {"iteration", "lr", "alpha"} (n_points,) arrays."""
    from .training import alpha_at, lr_at

    cfg = cfg or profile("paper")
    its = np.unique(np.linspace(0, cfg.iterations - 1, n_points).round().astype(int))
    return {"iteration": its, "lr": np.array([lr_at(cfg, i) for i in its]),
            "alpha": np.array([alpha_at(cfg, i) for i in its])}


# --- lessons 04 and 05: thresholds and the paper's measures -------------------------------------

def fit_lesson_threshold(errors: np.ndarray):
    """The paper's GMM when it finds a body mode, else the log GMM, else whichever has a crossing.

    Returns a ThresholdResult, or None when no mixture has a crossing (a model that has not learnt).
    """
    from .threshold import ThresholdError, fit_threshold

    results = []
    for method in ("gmm", "gmm-log"):
        try:
            results.append(fit_threshold(errors, method))
        except ThresholdError:
            pass
    good = [r for r in results if r.body_mode_ok]
    return (good or results or [None])[0]


# The per-sample scores are the evaluation module's; the lessons only name them.
LessonEvaluation = TestScores


def evaluate_lesson(model, threshold: float, test_ds) -> TestScores:
    """The paper's two measures for every test sample (as ``evaluation.evaluate``, without files)."""
    from .inference import predict

    s_hat, e_hat = predict(model, test_ds.motor)
    return score_predictions(s_hat, e_hat, threshold, test_ds)


def comparison_table(ev: TestScores) -> str:
    """A markdown table of this model's measures beside the paper's."""
    p = PAPER_RESULTS
    mm, am, vis = ev.mask_match, ev.appearance_match, ev.arm_visible
    pct = lambda v: f"{100 * v.mean():.1f} ± {100 * v.std():.1f} %"  # noqa: E731
    rows = ["| | paper | this model |", "|---|---|---|",
            f"| threshold T | {p['threshold']} | {ev.threshold:.3f} |",
            f"| mask match (IoU) | {100 * p['mask_match_mean']:.1f} ± {100 * p['mask_match_std']:.1f} % | {pct(mm)} |",
            f"| appearance match | {100 * p['appearance_match_mean']:.1f} ± {100 * p['appearance_match_std']:.1f} % "
            f"| {pct(am)} |",
            f"| mask match, arm visible only | | {pct(mm[vis]) if vis.any() else 'n/a'} ({int(vis.sum())} of {len(vis)}) |"]
    return "\n".join(rows)


def boundary_band(true_mask: np.ndarray, width: int = 1) -> np.ndarray:
    """Pixels within ``width`` pixels of the edge of the body, (N, h, w) bool (inside or outside)."""
    from scipy import ndimage

    m = np.asarray(true_mask, bool)
    st = np.zeros((1, 3, 3), bool)
    st[0] = ndimage.generate_binary_structure(2, 1)
    grown = ndimage.binary_dilation(m, st, iterations=width)
    shrunk = ndimage.binary_erosion(m, st, iterations=width, border_value=1)
    return grown & ~shrunk


def where_masks_fail(ev: TestScores, width: int = 1) -> dict:
    """Where the wrong mask components are: on the body's edge, inside it, or out in the world.

    Returns fractions of all wrong components (pred != true, R, G, B counted separately):
    "edge" (within ``width`` px of the true boundary), "body_interior" (missed inside the body),
    "world" (extra, far from the body), and "edge_area": the share of all components that are edge,
    for comparison. Also "missed" and "extra" counts.
    """
    true3 = np.broadcast_to(ev.true_mask[..., None], ev.pred_mask.shape)
    wrong = ev.pred_mask != true3
    edge = np.broadcast_to(boundary_band(ev.true_mask, width)[..., None], wrong.shape)
    n = max(int(wrong.sum()), 1)
    return {"edge": float((wrong & edge).sum() / n),
            "body_interior": float((wrong & ~edge & true3).sum() / n),
            "world": float((wrong & ~edge & ~true3).sum() / n),
            "edge_area": float(edge.mean()),
            "missed": int((true3 & ~ev.pred_mask).sum()), "extra": int((~true3 & ev.pred_mask).sum())}


def error_rate_map(ev: TestScores) -> np.ndarray:
    """How often each pixel's mask is wrong over the test set (any channel), (h, w) float in [0, 1]."""
    true3 = np.broadcast_to(ev.true_mask[..., None], ev.pred_mask.shape)
    return (ev.pred_mask != true3).any(-1).mean(0)


def mask_match_by_arm_size(ev: TestScores, bins=(0, 0.01, 0.05, 0.1, 0.2, 1.0)) -> list[dict]:
    """Mean mask match by the fraction of the image the arm covers: small arms are the hard cases.

    Rows {"from", "to", "n", "mask_match"} (mask_match NaN for an empty bin); samples with no
    arm at all are a row of their own (from = to = 0).
    """
    area = ev.true_mask.mean((1, 2))
    rows = [{"from": 0.0, "to": 0.0, "n": int((area == 0).sum()),
             "mask_match": float(ev.mask_match[area == 0].mean()) if (area == 0).any() else float("nan")}]
    for lo, hi in zip(bins[:-1], bins[1:]):
        sel = (area > lo) & (area <= hi)
        rows.append({"from": lo, "to": hi, "n": int(sel.sum()),
                     "mask_match": float(ev.mask_match[sel].mean()) if sel.any() else float("nan")})
    return rows


# --- small display helper -----------------------------------------------------------------------

def image_grid(rows: list[tuple[str, np.ndarray]], vmax: dict | None = None, cell: float = 1.4):
    """A figure of image rows: [(label, (n, h, w) or (n, h, w, 3) array), ...], one column a sample.

    uint8 arrays are shown as 0-255, floats as 0-1 unless ``vmax`` {label: value} says otherwise;
    2-D images in grey (or viridis for labels in ``vmax``). Returns the matplotlib Figure.
    """
    import matplotlib.pyplot as plt

    vmax = vmax or {}
    n = len(rows[0][1])
    fig, axes = plt.subplots(len(rows), n, figsize=(cell * n + 1.4, cell * 0.8 * len(rows)), squeeze=False)
    for r, (label, imgs) in enumerate(rows):
        for c in range(n):
            img, ax = np.asarray(imgs[c]), axes[r, c]
            top = vmax.get(label, 255 if img.dtype == np.uint8 else 1.0)
            if img.ndim == 2:
                ax.imshow(img, cmap="viridis" if label in vmax else "gray", vmin=0, vmax=top)
            else:
                ax.imshow(np.clip(img / top, 0, 1) if img.dtype != np.uint8 else img)
            ax.set_xticks([])
            ax.set_yticks([])
        axes[r, 0].set_ylabel(label, rotation=0, ha="right", va="center", fontsize=8)
    fig.subplots_adjust(wspace=0.05, hspace=0.08)
    return fig
