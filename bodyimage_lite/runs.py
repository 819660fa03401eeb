"""Run folders and every file the kit writes.

A run folder (``runs/NAME/``, or the shipped ``data/pretrained/``) holds:

- ``config.json``      the training, model and data settings (and the training time);
- ``environment.json`` the machine and versions it was trained on;
- ``losses.csv``       one row every 10 iterations (see :data:`LOSS_FIELDS`);
- ``checkpoint.pt``    the state needed to resume (while a run is unfinished), and
  ``checkpoint.previous.pt`` the one saved before it (:func:`save_checkpoint`, :func:`load_checkpoint`);
- ``model.pt``         the trained weights and model config (:func:`save_model`);
- ``threshold.json``   T from the paper's GMM procedure (``bodyimage_lite.threshold``);
- ``metrics.json``, ``per_sample_metrics.npz``, ``figures/``, ``report.md`` after evaluation;
- ``.lock``            while a process trains into the folder (:func:`run_lock`): one writer a folder.

Every file goes through :func:`atomic_path`: written under a temporary name in the same folder,
renamed into place only once complete, so an interrupted command never leaves half a file.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from bodyimage_lite.config import ModelConfig, SettingError, TrainConfig
from bodyimage_lite.model import BodyImageNet

# A run folder's plain files have their torch-free home (the explorer's kernels import no torch); the
# names are runs' too, for the modules that open models with torch.
from bodyimage_lite.runfiles import (  # noqa: F401
    MODEL_FILE,
    MODEL_FORMAT,
    PRETRAINED,
    REPO_ROOT,
    ModelFileError,
    NoThresholdError,
    OpenModel,
    atomic_path,
    is_finished,
    load_threshold,
    model_config_of,
    model_path,
    open_with,
    read_json,
    save_npz,
    stored_threshold,
    threshold_file,
    unreadable_model,
    write_csv,
    write_json,
    write_text,
)

CHECKPOINT_FORMAT = "bodyimage_lite.checkpoint/1"
CHECKPOINT = "checkpoint.pt"
PREVIOUS_CHECKPOINT = "checkpoint.previous.pt"
# a damaged newest checkpoint, set aside when a run resumes from the previous one
DAMAGED_CHECKPOINT = "checkpoint.damaged.pt"
LOSS_FIELDS = ("iteration", "loss", "l_rec", "l_err", "lr", "alpha")


class CheckpointError(SettingError, ModelFileError):
    """Neither checkpoint of a run folder can be used; the message names each file and what is wrong."""


class RunLockedError(SettingError):
    """Another process is training into the run folder (its lock names it)."""


LOCK_NAME = ".lock"


def _alive(pid: int) -> bool:
    """Is process ``pid`` running on this host? (A pid of another host cannot be checked.)"""
    try:
        import psutil  # lazy: an optional tool (Jupyter brings it), not needed to train
    except ImportError:
        psutil = None
    if psutil is not None:
        return psutil.pid_exists(pid)
    if os.name == "nt":
        return True  # os.kill(pid, 0) would end the process there; the refusal says how to clear a lock
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # it exists, owned by someone else: assume held
    return True


def _take(lock: Path, tmp: Path, record: dict) -> None:
    """Create ``lock`` holding ``record``, or FileExistsError: linked from ``tmp`` (written whole), or,
    where the file system has no hard links (some network and cloud drives), created exclusively."""
    try:
        os.link(tmp, lock)
    except FileExistsError:
        raise
    except OSError:
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        with os.fdopen(fd, "w") as f:
            f.write(json.dumps(record))


def _stale(holder: dict) -> bool:
    """Was the lock ``holder`` left by a process that is gone (same host, no such pid)?"""
    return holder.get("host") == socket.gethostname() and not _alive(int(holder.get("pid", -1)))


def _locked(folder: Path, holder: dict) -> RunLockedError:
    """The refusal of a run folder that ``holder`` (a lock's record) trains into."""
    return RunLockedError(
        f"{folder} is being trained into by process {holder.get('pid', '?')} on "
        f"{holder.get('host', '?')} since {holder.get('started', '?')} "
        f"({holder.get('command', '?')}); wait for it to finish, or train into another "
        f"folder. If that process is gone, delete {folder / LOCK_NAME}.",
        "out",
    )


def check_unlocked(folder) -> None:
    """Raise the :class:`RunLockedError` that :func:`run_lock` would raise now, taking no lock: for a
    sweep, which checks every run folder before it spends time. A stale lock passes (it is taken over)."""
    folder = Path(folder)
    try:
        holder = read_json(folder / LOCK_NAME)
    except ValueError:  # being written by its process just now: it is held
        holder = {}
    if holder is not None and not _stale(holder):
        raise _locked(folder, holder)


@contextlib.contextmanager
def run_lock(folder):
    """Hold ``folder/.lock`` while training into ``folder``: a second process is refused with a
    :class:`RunLockedError` that names the holder (process id, host, start time, command). A lock
    whose process is gone (same host, no such pid: a killed run) is stale and taken over, with a
    note. The lock file is written whole under a temporary name and linked into place, so it is
    never half-written and two processes cannot both take it."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / LOCK_NAME
    me = {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "started": time.strftime("%Y-%m-%d %H:%M:%S"),
        "command": " ".join(sys.argv)[:300],
    }
    tmp = folder / f".lock.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(me))
    try:
        for _ in range(3):  # more tries after removing a stale lock or a lock just released
            try:
                _take(lock, tmp, me)
                break
            except FileExistsError:
                try:
                    holder = read_json(lock)
                except ValueError:  # being written by the other process (no hard links here)
                    time.sleep(0.2)
                    holder = read_json(lock) or {}
                if holder is None:  # released between the two calls: try again
                    continue
                if not _stale(holder):
                    raise _locked(folder, holder) from None
                print(f"note: {lock} was left by process {holder.get('pid')}, which is gone; taking it over")
                with contextlib.suppress(FileNotFoundError):
                    lock.unlink()
        else:
            raise RunLockedError(f"could not take the lock {lock}; another process took it first", "out")
    finally:
        tmp.unlink(missing_ok=True)
    try:
        yield lock
    finally:
        with contextlib.suppress(FileNotFoundError):
            if (read_json(lock) or {}).get("pid") == me["pid"]:
                lock.unlink()


def save_torch(path, payload) -> Path:
    """``torch.save`` a payload of plain tensors and containers atomically; return the path."""
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)
    return Path(path)


def write_losses(run, history: list) -> Path:
    """``losses.csv`` of a run folder from the training history rows (:data:`LOSS_FIELDS`)."""
    return write_csv(Path(run) / "losses.csv", LOSS_FIELDS, history)


def read_losses(run) -> np.ndarray:
    """The rows :func:`write_losses` wrote: (n, 6) float64, columns :data:`LOSS_FIELDS` (iteration first);
    (0, 6) for a run that has logged none yet (no ``losses.csv``, or its header alone)."""
    path = Path(run) / "losses.csv"
    lines = path.read_text().splitlines() if path.exists() else []
    if lines and tuple(lines[0].split(",")) != LOSS_FIELDS:
        raise ValueError(
            f"{path} has the columns {lines[0]}, not {','.join(LOSS_FIELDS)}: not a kit run's losses"
        )
    rows = [[float(v) for v in line.split(",")] for line in lines[1:] if line]
    return np.array(rows, np.float64).reshape(-1, len(LOSS_FIELDS))


# --- finding and loading models -----------------------------------------------------------------


def recorded_path(path) -> str:
    """A path as a record (``metrics.json``, ``decomposition.json``) stores it.

    Relative to the working directory when it lies inside it, so that a committed record names no
    machine's folders and still opens from where it was made; otherwise absolute.
    """
    p = Path(path)
    here = Path.cwd()
    return str(p.relative_to(here)) if p.is_absolute() and p.is_relative_to(here) else str(p)


def save_model(model, path, extra: dict | None = None) -> Path:
    """Write weights (plain tensors) and the model config; loadable with ``weights_only=True``."""
    payload = {
        "format": MODEL_FORMAT,
        "model_config": dataclasses.asdict(model.config),
        "state_dict": {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()},
        "extra": extra or {},
    }
    return save_torch(path, payload)


def _check_size(path, config: ModelConfig, expect: ModelConfig | None) -> None:
    """Refuse the model of ``path`` (its settings ``config``) when ``expect`` asks for another image size."""
    if expect is not None and (expect.height, expect.width) != (config.height, config.width):
        raise ModelFileError(
            f"{path} predicts {config.height}x{config.width} images but the data are "
            f"{expect.height}x{expect.width}; train a model at that size or generate data of size "
            f"{config.height}x{config.width}"
        )


def save_threshold(model_file, record: dict) -> Path:
    """Write the threshold record (``threshold.Choice.as_dict``, or ``{"threshold": None, "error": ...}``)
    beside ``model_file``, where :func:`stored_threshold` reads it; return its path."""
    return write_json(threshold_file(model_file), record)


def load_model(path, expect: ModelConfig | None = None, device="cpu"):
    """Load a model saved by :func:`save_model`; returns (BodyImageNet in eval mode, extra dict).

    Only plain tensors are read (``weights_only=True``): a file that is anything else is refused
    with a ModelFileError, never unpickled. ``expect``: refuse a model of another image size.
    """

    path = Path(path)
    if not path.exists():
        raise ModelFileError(f"model file {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # pickle errors, truncation, a file that is not torch's: never retry unsafely
        raise unreadable_model(path) from None
    config = model_config_of(path, payload)
    _check_size(path, config, expect)
    model = BodyImageNet(config)
    own, theirs = model.state_dict(), payload["state_dict"]
    bad = [k for k in own if k not in theirs or tuple(theirs[k].shape) != tuple(own[k].shape)]
    if bad or set(theirs) - set(own):
        raise ModelFileError(
            f"{path}: its weights do not fit the network described by its own config "
            f"({config}); first mismatch: {(bad or sorted(set(theirs) - set(own)))[0]}"
        )
    model.load_state_dict(theirs)
    return model.to(device).eval(), payload.get("extra", {})


def open_model(
    name="pretrained", need_threshold: bool = True, expect: ModelConfig | None = None, device="cpu"
):
    """The model ``name`` means (``pretrained``, a run folder, a model.pt) with its threshold T and its
    ``threshold.json`` record, in one call: an :class:`OpenModel` (unpacks as ``model, threshold,
    record``). With ``need_threshold`` a model without T is one :class:`NoThresholdError` (the file, what
    is missing, the command that makes it); without, its ``threshold`` is None. The torch-free twin is
    ``runfiles.open_with(numpy_net.load, name)``: the same rule."""
    return open_with(lambda path: load_model(path, expect, device), name, need_threshold)


# --- checkpoints: the newest and the one before it ----------------------------------------------


def train_settings(stored) -> dict:
    """Training settings as a run's records store them (``config.json``'s ``train``, a checkpoint's
    ``train_config``; or a TrainConfig), read as JSON gives them back, settings added to TrainConfig
    after the run started read as their defaults: two runs of the same settings compare equal."""
    if dataclasses.is_dataclass(stored):
        stored = dataclasses.asdict(stored)
    defaults = json.loads(json.dumps(dataclasses.asdict(TrainConfig())))
    return {**defaults, **json.loads(json.dumps(stored or {}))}


def changed_settings(saved, cfg) -> list[str]:
    """The training settings in which ``saved`` (a stored record's, :func:`train_settings`) and ``cfg``
    (a TrainConfig or a stored record's) differ, by name, sorted; [] when they are the same settings.
    The one answer to "are these the saved run's settings?"."""
    a, b = train_settings(saved), train_settings(cfg)
    return sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))


def run_settings_changed(run, cfg) -> list[str] | None:
    """:func:`changed_settings` of the run folder ``run`` (its ``config.json``) and ``cfg``; None when
    the folder holds no run's settings (no readable ``config.json`` with a ``train`` entry)."""
    try:
        record = read_json(Path(run) / "config.json")
    except ValueError:  # a cut-short record: no run's settings
        record = None
    if not isinstance(record, dict) or "train" not in record:
        return None
    return changed_settings(record["train"], cfg)


def checkpoint_files(run) -> list[Path]:
    """The checkpoints a run folder holds, newest first: ``checkpoint.pt``, ``checkpoint.previous.pt``."""
    run = Path(run)
    return [p for p in (run / CHECKPOINT, run / PREVIOUS_CHECKPOINT) if p.exists()]


def has_checkpoint(run) -> bool:
    """Does the run folder hold a checkpoint to resume from (the newest, or only the previous one)?"""
    return bool(checkpoint_files(run))


def save_checkpoint(run, payload: dict) -> Path:
    """Write ``run/checkpoint.pt`` (a payload of plain tensors and containers) atomically, the checkpoint
    it replaces kept as ``checkpoint.previous.pt``, so that one damaged file loses no progress.

    Order: the new file is written whole under a temporary name; the old one is hard-linked to the
    previous name (the newest stays in place meanwhile); then the new one is renamed into place.
    Where the file system has no hard links the old one is renamed instead: until the new one is in
    place only the previous exists, which :func:`load_checkpoint` also reads. Returns the path.
    """
    run = Path(run)
    newest, previous = run / CHECKPOINT, run / PREVIOUS_CHECKPOINT
    with atomic_path(newest) as tmp:
        torch.save(payload, tmp)
        if newest.exists():
            link = previous.with_name(f".{previous.stem}.partial-{os.getpid()}{previous.suffix}")
            link.unlink(missing_ok=True)
            try:
                os.link(newest, link)
                os.replace(link, previous)
            except OSError:
                link.unlink(missing_ok=True)
                os.replace(newest, previous)
    return newest


@dataclass
class Checkpoint:
    """A checkpoint that passed :func:`load_checkpoint`'s checks: its file, its payload (``format``,
    ``iteration``, ``train_config``, ``model``, ``optimizer``, ``generator``, ``torch_rng``,
    ``history``) and the network's settings from the run's ``config.json``."""

    path: Path
    state: dict
    model_config: ModelConfig

    @property
    def iteration(self) -> int:
        return int(self.state["iteration"])

    def model(self) -> BodyImageNet:
        """The network as the checkpoint holds it, in eval mode on the CPU: the run's weight average
        where it keeps one (``ema_decay``, as its model.pt will be), else its weights."""
        model = BodyImageNet(self.model_config)
        model.load_state_dict(self.state.get("ema") or self.state["model"])
        return model.eval()


_CHECKPOINT_KEYS = ("iteration", "train_config", "model", "optimizer", "generator", "torch_rng", "history")


def _checkpoint_problem(path: Path, record: dict, shapes: dict) -> tuple[dict | None, str]:
    """(payload, "") when ``path`` is a whole checkpoint of the run whose ``config.json`` is ``record``
    (the network's weight shapes in ``shapes``), else (None, what is wrong, in words)."""
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # truncation, a file that is not torch's, pickled objects: never unpickled
        first = (str(e).strip().splitlines() or [type(e).__name__])[0][:120]
        return None, f"cannot be read (cut short, or not a checkpoint: {first})"
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        return None, f"is not a bodyimage_lite checkpoint (format {CHECKPOINT_FORMAT!r} expected)"
    missing = [k for k in _CHECKPOINT_KEYS if k not in ck]
    if missing:
        return None, f"lacks {', '.join(missing)}"
    if changed_settings(ck["train_config"], record.get("train")):
        return None, "was saved by a run of other settings than this folder's config.json"
    iterations = train_settings(record.get("train"))["iterations"]
    it, history = ck["iteration"], ck["history"]
    if not isinstance(it, int) or not 0 <= it <= iterations:
        return None, f"is at iteration {it!r}, outside this run's 0 .. {iterations}"
    if history and not (isinstance(history[-1], list | tuple) and history[-1] and history[-1][0] <= it):
        return None, f"holds a loss history that does not end by its iteration {it}"
    weights = ck["model"]
    if not isinstance(weights, dict) or {k: tuple(v.shape) for k, v in weights.items()} != shapes:
        return None, "holds weights of another network than this folder's config.json describes"
    return ck, ""


def load_checkpoint(run, setting: str = "resume", set_aside: bool = False) -> Checkpoint:
    """The run folder's checkpoint to continue from: the newest (``checkpoint.pt``) when it loads and
    agrees with the run's ``config.json`` (format, settings, iteration, the network's weights), else the
    previous one (``checkpoint.previous.pt``), with a one-line note naming what was wrong. The one rule
    for every reader of checkpoints (resuming, evaluating a run half-way, the latest weights).

    ``set_aside`` (a resume, with the folder locked): a damaged newest is renamed
    ``checkpoint.damaged.pt``, so that the next save keeps the good one as the previous. A folder of
    one checkpoint (made before previous ones were kept) reads as before. Raises ModelFileError when
    the folder holds no checkpoint, CheckpointError (``setting`` names the flag) when none is usable.
    """
    run = Path(run)
    try:
        record = read_json(run / "config.json")
    except ValueError:
        record = None
    if record is None or "model" not in record or not has_checkpoint(run):
        raise ModelFileError(f"{run} holds no checkpoint of a training run (config.json and checkpoint.pt)")
    try:
        with torch.random.fork_rng(devices=[]):  # a throwaway network's weights: leave the RNG as it was
            net = BodyImageNet(ModelConfig(**record["model"]))
    except (TypeError, ValueError) as e:
        raise ModelFileError(f"{run / 'config.json'}: unknown model settings: {e}") from None
    shapes = {k: tuple(v.shape) for k, v in net.state_dict().items()}
    newest, previous = run / CHECKPOINT, run / PREVIOUS_CHECKPOINT
    problems = []
    for path in (newest, previous):
        if not path.exists():
            problems.append(f"{path} is missing")
            continue
        state, why = _checkpoint_problem(path, record, shapes)
        if state is None:
            problems.append(f"{path} {why}")
            continue
        if path == previous:
            aside = ""
            if set_aside and newest.exists():
                os.replace(newest, run / DAMAGED_CHECKPOINT)
                aside = f" ({newest.name} kept as {DAMAGED_CHECKPOINT})"
            print(
                f"note: {problems[0]}; using {path.name}, the checkpoint saved before it "
                f"(iteration {state['iteration']}){aside}"
            )
        return Checkpoint(path, state, ModelConfig(**record["model"]))
    if not previous.exists() and newest.exists():
        problems[-1] = f"there is no previous checkpoint beside it ({previous.name})"
    raise CheckpointError(
        f"no checkpoint of {run} can be used: {'; '.join(problems)}. Nothing was loaded or changed. If "
        "the folder was copied, copy it again from where it came from; otherwise train the run afresh "
        "(delete the checkpoints, or train into another folder)",
        setting,
    )


def load_checkpoint_model(run, setting: str = "run"):
    """The network as a run's checkpoint holds it (mid-training; :func:`load_checkpoint`'s rule):
    (model in eval mode on the CPU, the iteration it was saved at). The network's size comes from
    the run's ``config.json``."""
    ck = load_checkpoint(run, setting)
    return ck.model(), ck.iteration


@dataclass
class Weights:
    """A run's latest weights (:func:`latest_weights`): the network in eval mode, the file it came from
    (a model.pt or a checkpoint), and its ``extra`` record (a checkpoint's: ``checkpoint_iteration``)."""

    model: BodyImageNet
    path: Path
    extra: dict


def latest_weights(name, expect: ModelConfig | None = None, setting: str = "run") -> Weights:
    """The weights ``name`` means, the one answer to "checkpoint or model.pt?": a finished run's
    ``model.pt`` (``pretrained``, a model.pt, a run folder holding one), else a run folder's checkpoint
    while it trains or after a stop with ``until=`` (:func:`load_checkpoint`'s rule, ``setting`` naming
    the flag). ``expect``: refuse another image size. ModelFileError when there are neither."""
    run = Path(str(name))
    folder = str(name) != "pretrained" and not run.is_file() and run.suffix != ".pt"  # made or not yet
    if folder and not is_finished(run):
        if not has_checkpoint(run):
            raise ModelFileError(
                f"no model at {run}: it holds neither checkpoint.pt nor model.pt. Give a run folder made by "
                "training (train into it first), a model.pt file, or 'pretrained'"
            )
        ck = load_checkpoint(run, setting)
        _check_size(ck.path, ck.model_config, expect)
        return Weights(ck.model(), ck.path, {"checkpoint_iteration": ck.iteration})
    path = model_path(name)
    model, extra = load_model(path, expect)
    return Weights(model, path, extra)


def latest_model(run):
    """A run folder's latest weights (:func:`latest_weights`): its ``model.pt`` once finished, else its
    checkpoint. Returns the model in eval mode on the CPU."""
    return latest_weights(run).model
