"""The explorer as a standalone web page: ``make explorer`` (Voila serves ``notebooks/explorer/app.ipynb``).

The notebook's one code cell is ``app.build()``: the shipped model and its T
(``data/pretrained/``), its training postures and per-sample test scores (no data set needed),
the simulator for the truth panels when Pepper's meshes are installed (else the nearest sample of
``data/pepper_test.npz``, when it exists).

``python -m bodyimage_lite.explorer.app [--port 8866]`` runs Voila on it (what ``make explorer`` does).
"""

from __future__ import annotations

import argparse
import sys
import time

from .. import runs

APP_NOTEBOOK = runs.REPO_ROOT / "notebooks" / "explorer" / "app.ipynb"
DEFAULT_PORT = 8866


def make_explorer(model_file=None):
    """The :class:`~bodyimage_lite.explorer.core.MotorExplorer` of the shipped model (or of ``model_file``,
    a model.pt with its threshold.json beside it)."""
    from .core import MotorExplorer
    from .truth import pretrained_test_scores, pretrained_training_postures

    path = runs.PRETRAINED / "model.pt" if model_file is None else model_file
    model, _ = runs.load_model(path)
    record = runs.load_threshold(path) or {}
    if record.get("threshold") is None:
        raise ValueError(f"{path} has no threshold.json beside it: run `bodyimage evaluate` on it first")
    pretrained = model_file is None
    return MotorExplorer(
        model,
        record["threshold"],
        training=pretrained_training_postures() if pretrained else "auto",
        test_scores=pretrained_test_scores() if pretrained else "auto",
    )


def build(model_file=None):
    """The explorer's widget (:func:`make_explorer`); the explorer itself is its ``explorer`` attribute."""
    t = time.perf_counter()
    explorer = make_explorer(model_file)
    widget = explorer.widget()
    widget.explorer = explorer
    explorer.ui.status.value += f"; explorer built in {time.perf_counter() - t:.1f} s{_since_start()}"
    return widget


def _since_start() -> str:
    """', X s after the kernel started' (psutil's process start time), or '' if unknown."""
    try:
        import psutil

        return f", {time.time() - psutil.Process().create_time():.1f} s after the kernel started"
    except Exception:
        return ""


def voila_argv(port: int = DEFAULT_PORT, notebook=APP_NOTEBOOK) -> list[str]:
    """Voila's arguments for the app: one notebook, this machine only, no browser opened, no code shown."""
    return [
        str(notebook),
        f"--port={int(port)}",
        "--no-browser",
        "--Voila.ip=127.0.0.1",
        "--VoilaConfiguration.strip_sources=True",
        "--VoilaConfiguration.show_tracebacks=True",
        # jupytext's lab extension cannot load outside JupyterLab (it only logs an error there)
        "--VoilaConfiguration.extension_denylist=jupyterlab-jupytext",
    ]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m bodyimage_lite.explorer.app", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "--port", type=int, default=DEFAULT_PORT, help=f"the port to serve on (default {DEFAULT_PORT})"
    )
    args = parser.parse_args(argv)
    from voila.app import Voila

    print(f"the explorer: http://127.0.0.1:{args.port}/ (Ctrl-C stops it)", flush=True)
    Voila.launch_instance(argv=voila_argv(args.port))
    return 0


if __name__ == "__main__":
    sys.exit(main())
