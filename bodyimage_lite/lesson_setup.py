"""What the lesson notebooks (``notebooks/``) need to find data and a model.

Every setup cell calls :func:`lesson_data` and, from lesson 03 on, :func:`lesson_model` (lesson 07:
:func:`scenario_lesson`). Each prints one line that says what it found or made:

- data: ``data/pepper_train.npz`` / ``data/pepper_test.npz`` when they exist (``bodyimage
  generate``); else small sets generated once into ``data/lesson_cache/`` and reused. With
  ``BODYIMAGE_FAST=1`` (CI) always the small "fast" sets (240 training, 120 test samples).
- model: the shipped ``data/pretrained/model.pt`` and its ``threshold.json`` when present; else a
  small model trained once into ``runs/lesson_cache/`` (the ``ci`` profile under FAST: seconds, and
  it has barely learnt anything; otherwise a few-minute run) and reused.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from bodyimage_lite import runs
from bodyimage_lite.config import EXPERIMENTS_PROFILE, TEST_SEED, TRAIN_SEED, ThresholdConfig, profile
from bodyimage_lite.dataset import DatasetError, ensure_dataset, load_dataset
from bodyimage_lite.figures import LESSON_STYLE, projector_png
from bodyimage_lite.simulator import require_simulator, simulator_missing
from bodyimage_lite.threshold import threshold_for_model
from bodyimage_lite.training import train_or_resume

DATA_DIR = runs.REPO_ROOT / "data"
DATA_CACHE = DATA_DIR / "lesson_cache"
RUN_CACHE = runs.REPO_ROOT / "runs" / "lesson_cache"

# (n_train, n_test) of the generated lesson sets; seeds are the kit's: 0 for training, 1 for test.
FAST_SIZES = (240, 120)
SMALL_SIZES = (2000, 500)
SIZED_SIZES = (4000, 2000)  # lesson 08's 30x40 sets: its own run and the experiment's test set (seed 1)
# "A few minutes" on a 2-core CPU when no pretrained model is there and FAST is off.
SMALL_PROFILE = dict(iterations=1200, batch_size=32, lr_start=2e-3, checkpoint_every=300)


def _show(path: Path) -> str:
    """A path relative to the repository when it is inside it (for messages)."""
    p, root = Path(path), runs.REPO_ROOT
    return str(p.relative_to(root)) if p.is_relative_to(root) else str(p)


def use_projector_style() -> None:
    """The lessons' figure style (``figures/lesson.mplstyle``: 120 dpi, 12 pt), and, in a notebook,
    every figure shown through :func:`figures.projector_png` (texts a figure sets smaller raised to
    12 pt). Returns nothing, so that a setup cell ending with it shows no bare value."""
    plt.style.use(LESSON_STYLE)
    try:
        from IPython import get_ipython  # lazy: a notebook's front-end, absent in a plain script
    except ImportError:
        return
    shell = get_ipython()
    if shell is not None and hasattr(shell, "display_formatter"):
        shell.display_formatter.formatters["image/png"].for_type(Figure, projector_png)


def is_fast() -> bool:
    """Is ``BODYIMAGE_FAST=1`` set (read at each call)?"""
    return os.environ.get("BODYIMAGE_FAST") == "1"


def _cached_set(
    path: Path,
    n: int,
    seed: int,
    backgrounds: str,
    workers: int,
    progress: bool,
    scenario="paper",
    size: str | None = None,
):
    """Load ``path`` if it holds ``n`` samples of ``seed``; else (re)generate it. Returns (Dataset, made?)."""
    opts = {"backgrounds": backgrounds, "scenario": scenario, **({"size": size} if size else {})}
    if path.exists():
        with contextlib.suppress(DatasetError):  # a stale or broken cache file: made again below
            return ensure_dataset(path, n, seed, **opts), False
    require_simulator(f"Making the lesson's data set {path}")
    return ensure_dataset(path, n, seed, remake_stale=True, workers=workers, progress=progress, **opts), True


def scenario_lesson(name: str, fast: bool | None = None, cache_dir=None, progress: bool = True):
    """(model, T, test_ds) for lesson 07: the shipped model of a scenario (``data/pretrained/
    scenarios/NAME/``) and test samples of that scenario (seed 1), generated once and reused."""
    folder = runs.PRETRAINED / "scenarios" / name
    opened = runs.open_model(folder)  # a shipped scenario model has its T
    model, t, how = opened.model, opened.threshold, _how(opened.record)
    n = FAST_SIZES[1] if (is_fast() if fast is None else fast) else 600
    path = Path(cache_dir or DATA_CACHE) / f"{name}_test_n{n}_seed{TEST_SEED}.npz"
    test, made = _cached_set(path, n, TEST_SEED, "mixed", 1, progress, scenario=name)
    print(
        f"{name}: the shipped model {_show(folder)}, {how}; {n} test samples, {'made' if made else 'reused'}"
    )
    return model, t, test


def lesson_data(
    fast: bool | None = None,
    cache_dir=None,
    progress: bool = True,
    verbose: bool = True,
    size: str | None = None,
):
    """(train_ds, test_ds) for the lessons (the module docstring says which). ``fast`` defaults to
    ``BODYIMAGE_FAST=1``; ``cache_dir`` to ``data/lesson_cache/`` (``train_n{n}_seed{seed}.npz``, ...).

    ``size``: images of another "HxW" than the paper's 60x80 (lesson 08's 30x40): always sets of
    the lesson cache, :data:`SIZED_SIZES` samples (the fast sizes under FAST), named with the size.
    """
    fast = is_fast() if fast is None else fast
    real = DATA_DIR / "pepper_train.npz", DATA_DIR / "pepper_test.npz"
    cache = Path(cache_dir) if cache_dir is not None else DATA_CACHE
    n_train, n_test = FAST_SIZES if fast else (SIZED_SIZES if size else SMALL_SIZES)
    tag = f"_{size}" if size else ""
    small = (
        cache / f"train_n{n_train}_seed{TRAIN_SEED}{tag}.npz",
        cache / f"test_n{n_test}_seed{TEST_SEED}{tag}.npz",
    )
    # Without the simulator nothing can be made: the kit's data sets, copied from elsewhere, serve.
    no_simulator = simulator_missing() is not None and not all(p.exists() for p in small)
    if (not fast or no_simulator) and not size and all(p.exists() for p in real):
        train, test = (load_dataset(p) for p in real)
        if verbose:
            a, b = real[0].name, real[1].name
            print(f"lesson data: the kit's data sets {a} ({len(train)}) and {b} ({len(test)})")
        return train, test
    # One worker under FAST: no process pool inside a notebook kernel, and a few seconds anyway.
    workers = 1 if fast else min(2, os.cpu_count() or 1)
    sets = [
        _cached_set(path, n, seed, "mixed", workers, progress, size=size)
        for path, n, seed in zip(small, (n_train, n_test), (TRAIN_SEED, TEST_SEED), strict=True)
    ]
    (train, made_train), (test, made_test) = sets
    if verbose:
        how = "generated now" if (made_train or made_test) else "reused"
        why = "BODYIMAGE_FAST=1" if fast else (f"{size} images" if size else "data/pepper_*.npz not found")
        print(
            f"lesson data: small sets ({why}), {how} in {_show(cache)}: {len(train)} training, {len(test)} test samples"
            + (f" of {size}" if size else "")
        )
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


# A stand-in model may not show a body mode yet: it still gets the mixture's crossing, flagged.
LENIENT = ThresholdConfig(require_body_mode=False)


def _how(record: dict) -> str:
    """A threshold record in words: "T = 0.073 (gmm)", flagged when it found no clear body mode."""
    how = f"T = {record['threshold']:.3f} ({record.get('method', '?')}"
    return how + (")" if record.get("body_mode_ok", True) else ", no clear body mode yet)")


def _lesson_model(model_file: Path, train_ds) -> tuple[runs.OpenModel, str]:
    """The model of ``model_file`` and its T, in words: the T stored beside it (``runs.open_model``),
    else, the lessons' own rule, fitted now from ``train_ds``'s motor states with :data:`LENIENT`
    (not written anywhere: a stand-in without a body mode still gets a T, flagged)."""
    opened = runs.open_model(model_file, need_threshold=train_ds is None)
    if opened.threshold is None:
        opened.record = threshold_for_model(opened.model, train_ds.motor, LENIENT)[0].as_dict()
        opened.threshold = float(opened.record["threshold"])
    return opened, _how(opened.record)


def lesson_model(train_ds=None, fast=None, run_dir=None, prefer_pretrained=True, progress=True, verbose=True):
    """(model, T, source) for the lessons (a :class:`LessonModel`): the pretrained model, or a small
    one trained once and cached.

    ``train_ds``: the training set a model would be trained on and T fitted from (default:
    :func:`lesson_data`'s). ``run_dir`` defaults to ``runs/lesson_cache/<ci|small>_n<N>``.
    """
    fast = is_fast() if fast is None else fast
    pretrained = runs.PRETRAINED / runs.MODEL_FILE
    if prefer_pretrained and pretrained.exists():
        if train_ds is None and runs.stored_threshold(pretrained, required=False)[0] is None:
            train_ds, _ = lesson_data(fast, verbose=False)  # T to fit: from the lesson's training set
        opened, how = _lesson_model(pretrained, train_ds)
        source = f"pretrained model {_show(pretrained)}"
        if verbose:
            print(f"lesson model: the {source}, {how}")
        return LessonModel(opened.model, opened.threshold, source, pretrained, opened.record)
    if train_ds is None:
        train_ds, _ = lesson_data(fast, verbose=False, progress=progress)
    name = "ci" if fast else "small"
    run = Path(run_dir) if run_dir is not None else RUN_CACHE / f"{name}_n{len(train_ds)}"
    cfg = profile("ci") if fast else profile(EXPERIMENTS_PROFILE, **SMALL_PROFILE)
    same = _same_training(run, cfg, train_ds)
    made = not (same and runs.is_finished(run))
    if run.exists() and not same:
        shutil.rmtree(run)  # our own cache: an outdated run is simply redone (a stopped one continues)
    try:
        train_or_resume(train_ds, run, cfg, progress=progress, threshold=LENIENT)
    except runs.CheckpointError:  # a stopped run whose checkpoints are both damaged: redone too
        shutil.rmtree(run)
        train_or_resume(train_ds, run, cfg, progress=progress, threshold=LENIENT)
    opened, how = _lesson_model(run / runs.MODEL_FILE, train_ds)
    kind = "the 'ci' profile (seconds; it has barely learnt)" if fast else "a few-minute profile"
    source = (
        f"small model trained with {kind}, {cfg.iterations} iterations on {len(train_ds)} samples, "
        f"{'trained now' if made else 'reused'} in {_show(run)}"
    )
    if verbose:
        why = (
            "not used (prefer_pretrained=False)" if pretrained.exists() else f"missing ({_show(pretrained)})"
        )
        print(f"lesson model: the pretrained model is {why}; {source}; {how}")
    return LessonModel(opened.model, opened.threshold, source, opened.model_file, opened.record)


def _same_training(run: Path, cfg, train_ds) -> bool:
    """Does the cached run use these settings (``runs.run_settings_changed``) and a training set of
    this size and seed?"""
    if runs.run_settings_changed(run, cfg) != []:  # None: no run there
        return False
    data = runs.read_json(run / "config.json").get("data", {})
    return data.get("n") == len(train_ds) and data.get("seed") == train_ds.meta.get("seed")


def training_stages(name: str = "tool") -> list[dict]:
    """A scenario model's training as shipped: the chain of runs that led to it, each started from the
    one before (``train --start-from``), in ``data/pretrained/scenarios/NAME/stages/*/`` in order, then
    the final model; each scored on the scenario's validation set (seed 2) by ``bodyimage evaluate
    ... --out FOLDER/validation`` (data/pretrained/README.md).

    Returns [{"stage", "images" (training images seen in all, counting the stages before), "threshold",
    "mask_match", "object_share" (the object's share of components in the body mask, or None)}], in
    training order; a stage not scored on the validation set is left out.
    """
    folder = runs.PRETRAINED / "scenarios" / name
    if not (folder / "config.json").exists():
        raise FileNotFoundError(f"no shipped model of the {name!r} scenario in {folder}; restore it from git")
    stages = sorted(p for p in (folder / "stages").glob("*") if p.is_dir()) + [folder]
    rows, images = [], 0
    for stage in stages:
        train = runs.read_json(stage / "config.json")["train"]
        images += int(train["iterations"]) * int(train["batch_size"])
        metrics = runs.read_json(stage / "validation" / "metrics.json")
        if metrics is None:
            continue
        objects = metrics.get("objects", {})
        share = next(iter(objects.values()))["share_in_body_mask"] if objects else None
        rows.append(
            {
                "stage": "final" if stage == folder else stage.name,
                "images": images,
                "threshold": metrics["threshold"],
                "mask_match": metrics["mask_match"]["mean"],
                "object_share": share,
            }
        )
    return rows


def shipped_fidelity() -> dict:
    """What lesson 05 reads of the fidelity study: the data's ceiling and the shipped model's
    decomposition, as ``bodyimage ceiling --out data/pretrained/ceiling`` and ``bodyimage decompose
    --out data/pretrained/decomposition`` wrote them: {"ceiling": ..., "decomposition": ..., "table": str}.
    """
    folder = runs.PRETRAINED
    out = {
        "ceiling": runs.read_json(folder / "ceiling" / "ceiling.json"),
        "decomposition": runs.read_json(folder / "decomposition" / "decomposition.json"),
    }
    missing = [k for k, v in out.items() if v is None]
    if missing:
        raise FileNotFoundError(
            f"data/pretrained/ lacks the {' and '.join(missing)} results: restore it from git, or make them "
            "with `bodyimage ceiling --out data/pretrained/ceiling` and `bodyimage decompose --out "
            "data/pretrained/decomposition`"
        )
    out["table"] = (folder / "decomposition" / "decomposition.md").read_text()
    return out
