"""A run folder's plain files, without torch: where the kit keeps its models, a model file's format
name, finding the model file a name means, reading the JSON records beside it, and opening a model
with its threshold T (:func:`open_with`, the one rule; ``runs.open_model`` is it with torch's loader).

The explorer's kernels import no torch (docs/explorer.md, "Kernels on a shared machine"), so what
they need of a run folder lives here; :mod:`bodyimage_lite.runs` (which writes run folders and loads
models with torch) has the same names, and ``tests/test_numpy_net.py`` checks that both agree.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bodyimage_lite.config import ModelConfig, SettingError

REPO_ROOT = Path(__file__).resolve().parent.parent
PRETRAINED = REPO_ROOT / "data" / "pretrained"
MODEL_FORMAT = "bodyimage_lite.model/1"  # the "format" entry of every model.pt (runs.save_model)
MODEL_FILE = "model.pt"  # a finished run's model, in its run folder
THRESHOLD_FILE = "threshold.json"  # T beside a model file (threshold.Choice.as_dict)


class ModelFileError(ValueError):
    """A model file is missing, foreign, or made for another architecture or resolution."""


class NoThresholdError(SettingError, ModelFileError):
    """A model has no threshold T beside it (no ``threshold.json``, or one that records no T because
    its errors showed no body mode); the message names the file and the command that makes it."""


def read_json(path) -> dict | None:
    """The JSON object in ``path``, or None when the file does not exist."""
    path = Path(path)
    return json.loads(path.read_text()) if path.exists() else None


def is_finished(run) -> bool:
    """Has the run folder ``run`` finished training (its ``model.pt`` is written only then)?"""
    return (Path(run) / MODEL_FILE).exists()


def model_path(name) -> Path:
    """``"pretrained"`` | a run folder | a ``model.pt`` file -> the model file's path.

    Raises ModelFileError naming what was looked for when there is no model there.
    """
    if str(name) == "pretrained":
        p = PRETRAINED / MODEL_FILE
        if not p.exists():
            raise ModelFileError(f"the pretrained model is missing ({p}); restore data/pretrained/ from git")
        return p
    p = Path(name)
    if p.is_dir():
        p = p / MODEL_FILE
    if not p.exists():
        raise ModelFileError(
            f"no model at {p}: give a run folder made by training, a model.pt file, or 'pretrained'"
        )
    return p


def threshold_file(model_file) -> Path:
    """Where the threshold record of ``model_file`` lives: ``threshold.json`` beside it."""
    return Path(model_file).parent / THRESHOLD_FILE


def load_threshold(model_file) -> dict | None:
    """The threshold record (``threshold.json``) beside a model file, or None. What it holds is read by
    :func:`stored_threshold`; elsewhere, open a model with :func:`open_with` (``runs.open_model``)."""
    return read_json(threshold_file(model_file))


def _run_name(model_file) -> str:
    """How to name a model file's run on the command line (``pretrained``, a run folder, a model.pt)."""
    p = Path(model_file)
    if p == PRETRAINED / MODEL_FILE:
        return "pretrained"
    if p.name == MODEL_FILE:
        p = p.parent
    here = Path.cwd()
    return str(p.relative_to(here)) if p.is_absolute() and p.is_relative_to(here) else str(p)


def stored_threshold(model_file, required: bool = True) -> tuple[float | None, dict | None]:
    """(T, the record of ``threshold.json``) stored beside ``model_file``: the one reading of that record.

    T is None when there is no record (record None too) or it holds no T (its ``error`` says why:
    no body mode yet); with ``required`` that is a :class:`NoThresholdError` instead, naming the file,
    what is missing and the command that makes it.
    """
    path = threshold_file(model_file)
    record = read_json(path)
    t = None if record is None else record.get("threshold")
    if t is not None or not required:
        return (None if t is None else float(t)), record
    run = _run_name(model_file)
    if record is None:
        raise NoThresholdError(
            f"{model_file} has no threshold T: {path} is missing (training writes it when a run ends). "
            f"Make it with `bodyimage evaluate --run {run}` (T from the training set's motor states)"
        )
    why = record.get("error") or "its errors showed no body mode"
    raise NoThresholdError(
        f"{model_file} has no threshold T: {path} records none ({why}). The model's predicted errors show "
        f"no body mode yet: train it longer; or `bodyimage evaluate --run {run} --allow-no-body-mode` "
        "stores the mixture's crossing, flagged"
    )


@dataclass
class OpenModel:
    """A model opened with its threshold (:func:`open_with`); unpacks as ``model, threshold, record``.

    ``model``: the network (a torch BodyImageNet, or a numpy_net.NumpyNet); ``threshold``: T, or None
    when it was not required and none is stored; ``record``: ``threshold.json`` (or None);
    ``model_file``: the model.pt; ``extra``: the ``extra`` record saved with the weights."""

    model: object
    threshold: float | None
    record: dict | None
    model_file: Path
    extra: dict

    def __iter__(self):
        return iter((self.model, self.threshold, self.record))


def open_with(load: Callable, name="pretrained", need_threshold: bool = True) -> OpenModel:
    """The model that ``name`` means (:func:`model_path`: ``pretrained``, a run folder, a model.pt),
    read by ``load(path) -> (model, extra)``, with its threshold (:func:`stored_threshold`; a
    :class:`NoThresholdError` when ``need_threshold`` and there is none), in one call."""
    path = model_path(name)
    t, record = stored_threshold(path, required=need_threshold)  # before the weights: the cheaper refusal
    model, extra = load(path)
    return OpenModel(model, t, record, path, extra)


def unreadable_model(path) -> ModelFileError:
    """The error for a file that does not load as a model file (truncated, not a zip, a broken pickle)."""
    return ModelFileError(
        f"{path} is not a bodyimage_lite model file (or it is truncated); it was not loaded. "
        "A model file is the model.pt that training writes."
    )


def model_config_of(path, payload) -> ModelConfig:
    """The network settings a loaded model file's ``payload`` records, after checking that it is a
    bodyimage_lite model file (:data:`MODEL_FORMAT`); a ModelFileError naming ``path`` otherwise."""
    if not isinstance(payload, dict) or payload.get("format") != MODEL_FORMAT:
        raise ModelFileError(f"{path} is not a bodyimage_lite model file (format {MODEL_FORMAT!r} expected)")
    try:
        return ModelConfig(**payload["model_config"])
    except TypeError as e:
        raise ModelFileError(f"{path}: unknown model settings: {e}") from None


# Writing a run's files: atomically (a temporary name beside the file, renamed once written), so that a
# stopped process never leaves half a file where a reader expects a whole one.
@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; rename it to ``path`` when the block succeeds.

    The temporary name keeps the suffix (``.png``, ``.npz``: writers pick the format from it).
    On any exception, Ctrl-C included, the temporary file is removed and ``path`` is untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.partial-{os.getpid()}{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically; return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_json(path, obj) -> Path:
    """Write ``obj`` as indented, key-sorted JSON, atomically; return the path."""
    return write_text(path, json.dumps(obj, indent=2, sort_keys=True))


def write_csv(path, header, rows) -> Path:
    """Write a CSV file (one header row, then ``rows``) atomically; return the path."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)
    return Path(path)


def save_npz(path, **arrays) -> Path:
    """Write arrays to an uncompressed ``.npz`` atomically; return the path."""
    with atomic_path(path) as tmp:
        np.savez(tmp, **arrays)
    return Path(path)
