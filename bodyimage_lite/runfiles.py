"""A run folder's plain files, without torch: where the kit keeps its models, a model file's format
name, finding the model file a name means, and reading the JSON records beside it.

The explorer's kernels import no torch (docs/explorer.md, "Kernels on a shared machine"), so what
they need of a run folder lives here; :mod:`bodyimage_lite.runs` (which writes run folders and loads
models with torch) has the same names, and ``tests/test_numpy_net.py`` checks that both agree.
"""

from __future__ import annotations

import json
from pathlib import Path

from bodyimage_lite.config import ModelConfig

REPO_ROOT = Path(__file__).resolve().parent.parent
PRETRAINED = REPO_ROOT / "data" / "pretrained"
MODEL_FORMAT = "bodyimage_lite.model/1"  # the "format" entry of every model.pt (runs.save_model)


class ModelFileError(ValueError):
    """A model file is missing, foreign, or made for another architecture or resolution."""


def read_json(path) -> dict | None:
    """The JSON object in ``path``, or None when the file does not exist."""
    path = Path(path)
    return json.loads(path.read_text()) if path.exists() else None


def model_path(name) -> Path:
    """``"pretrained"`` | a run folder | a ``model.pt`` file -> the model file's path.

    Raises ModelFileError naming what was looked for when there is no model there.
    """
    if str(name) == "pretrained":
        p = PRETRAINED / "model.pt"
        if not p.exists():
            raise ModelFileError(f"the pretrained model is missing ({p}); restore data/pretrained/ from git")
        return p
    p = Path(name)
    if p.is_dir():
        p = p / "model.pt"
    if not p.exists():
        raise ModelFileError(
            f"no model at {p}: give a run folder made by training, a model.pt file, or 'pretrained'"
        )
    return p


def load_threshold(model_file) -> dict | None:
    """The threshold record (``threshold.json``) beside a model file, or None."""
    return read_json(Path(model_file).parent / "threshold.json")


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
