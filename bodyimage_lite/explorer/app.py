"""The explorer as a standalone web page: ``make explorer`` (Voila serves ``notebooks/explorer/app.ipynb``).

The notebook's one code cell is ``app.build()``: the shipped model and its T
(``data/pretrained/``), its training postures and per-sample test scores (no data set needed),
the simulator for the truth panels when Pepper's meshes are installed (else the nearest sample of
``data/pepper_test.npz``, when it exists).

Another model: ``BODYIMAGE_EXPLORER_MODEL`` names it (a run folder, a ``model.pt`` with its
``threshold.json`` beside it, or ``pretrained``), e.g. the ``head`` scenario's 6-joint model:
``BODYIMAGE_EXPLORER_MODEL=data/pretrained/scenarios/head make explorer``. The sliders are then its
joints, and its run folder's ``config.json`` and ``per_sample_metrics.npz`` give the training
postures and the worst test samples.

``python -m bodyimage_lite.explorer.app [--port 8866] [--model RUN]`` runs Voila on it (what
``make explorer`` does); ``--model`` sets ``BODYIMAGE_EXPLORER_MODEL`` for Voila's kernel. Beside Voila
it starts one render server that every page's true render comes from (:mod:`.renderer`;
``--own-simulators``: a scene in each page's kernel instead). A page's kernel imports no torch: it
reads the model with :mod:`bodyimage_lite.numpy_net` (docs/explorer.md, "Kernels on a shared machine").
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from bodyimage_lite import meshes, numpy_net, runfiles
from bodyimage_lite.explorer import renderer
from bodyimage_lite.explorer.core import MotorExplorer
from bodyimage_lite.explorer.memory import release_memory
from bodyimage_lite.explorer.truth import (
    pretrained_test_scores,
    pretrained_training_postures,
    run_test_scores,
    run_training_postures,
)

APP_NOTEBOOK = runfiles.REPO_ROOT / "notebooks" / "explorer" / "app.ipynb"
DEFAULT_PORT = 8866
MODEL_ENV = "BODYIMAGE_EXPLORER_MODEL"  # the model the app serves (unset: the shipped one)
# A kernel with no page connected is shut down after this many seconds (checked every CULL_INTERVAL s);
# the environment variable sets another (the browser test uses a short one).
KERNEL_IDLE_TIMEOUT = int(os.environ.get("BODYIMAGE_KERNEL_IDLE_TIMEOUT", "300"))
CULL_INTERVAL = max(1, min(30, KERNEL_IDLE_TIMEOUT // 4))
# Pages (one kernel each, about 95 MiB of the machine, and one render server for all of about 120 MiB:
# docs/explorer.md) the server serves at once; one more gets a page saying the explorer is full
# (``--max-pages``; the teacher's guide gives what one server measured). 60: a lecture's class, about
# 6 GiB.
MAX_PAGES = int(os.environ.get("BODYIMAGE_MAX_PAGES", "60"))


def full_message(max_pages: int) -> str:
    """What a student sees when every one of the server's ``max_pages`` pages is taken (Voila's error
    page shows it as its heading, after the status code)."""
    minutes = max(1, round(KERNEL_IDLE_TIMEOUT / 60))
    return (
        f"The explorer is full: {max_pages} {'page is' if max_pages == 1 else 'pages are'} open on this "
        "server, as many as it serves at once. Close an explorer tab you no longer use, or wait (a closed "
        f"tab frees its place at once, a lost connection after about {minutes} min), then reload this page."
    )


def limited_kernel_manager(max_pages: int):
    """Jupyter's kernel manager, refusing a kernel beyond ``max_pages`` with an HTTP 503 whose reason
    (:func:`full_message`) Voila's error page shows (its template shows the status line, no more)."""
    # lazy: only the Voila server needs Jupyter's server classes, not the package or the lessons
    from jupyter_server.services.kernels.kernelmanager import AsyncMappingKernelManager
    from tornado.web import HTTPError

    class LimitedKernelManager(AsyncMappingKernelManager):
        async def start_kernel(self, *args, **kwargs):
            if kwargs.get("kernel_id") is None and len(self.list_kernel_ids()) >= max_pages:
                # for the teacher, in the server's log; the student's page shows the reason
                self.log.warning(
                    "explorer full: %d kernels running, a page was refused (--max-pages sets the limit; "
                    "docs/teaching.md, 'A shared server for the explorer')",
                    max_pages,
                )
                raise HTTPError(503, reason=full_message(max_pages))
            return await super().start_kernel(*args, **kwargs)

    return LimitedKernelManager


def chosen_model():
    """The model file ``BODYIMAGE_EXPLORER_MODEL`` names (a run folder, a model.pt or ``pretrained``;
    a relative path from the repository root when it is not one from here), or None when unset."""
    name = os.environ.get(MODEL_ENV, "").strip()
    if not name or name == "pretrained":
        return None
    path = Path(name)
    if not path.is_absolute() and not path.exists():
        path = runfiles.REPO_ROOT / path  # Voila's kernel runs in notebooks/explorer/
    return runfiles.model_path(path)


def make_explorer(model_file=None):
    """The :class:`~bodyimage_lite.explorer.core.MotorExplorer` of the shipped model, or of
    ``model_file`` (a model.pt with its threshold.json beside it, or its run folder; default: the
    one ``BODYIMAGE_EXPLORER_MODEL`` names, if set). The sliders are the model's joints
    (``model.config.joints``: four, or six for a ``head`` model); another model's training postures
    and test scores come from its run folder (:func:`~bodyimage_lite.explorer.truth.run_training_postures`,
    :func:`~bodyimage_lite.explorer.truth.run_test_scores`), when it has them."""
    if model_file is None:
        model_file = chosen_model()
    # read without torch (the page's kernel never imports it), by runs.open_model's rule: T is needed
    opened = runfiles.open_with(numpy_net.load, "pretrained" if model_file is None else model_file)
    model, path = opened.model, opened.model_file
    if model_file is None:
        training, test_scores = pretrained_training_postures(), pretrained_test_scores()
    else:
        run, joints = Path(path).parent, model.config.joints
        training = run_training_postures(run, joints)
        test_scores = run_test_scores(run, joints)
        training = "auto" if training is None else training  # the shipped weights elsewhere: still known
        test_scores = "auto" if test_scores is None else test_scores
    return MotorExplorer(model, opened.threshold, training=training, test_scores=test_scores)


def build(model_file=None):
    """The explorer's widget (:func:`make_explorer`; ``model_file`` None: the shipped model, or the
    one ``BODYIMAGE_EXPLORER_MODEL`` names); the explorer itself is its ``explorer`` attribute."""
    t = time.perf_counter()
    explorer = make_explorer(model_file)
    widget = explorer.widget()
    widget.explorer = explorer
    release_memory()  # what building the widgets freed (about 25 MiB), for the other pages
    # for the teacher, in the server's log (the kernel's own stderr), not on the students' page
    print(
        f"explorer built in {time.perf_counter() - t:.1f} s{_since_start()}", file=sys.__stderr__, flush=True
    )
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
        # A kernel whose page is gone (closed, reloaded, a lost connection) is shut down after
        # KERNEL_IDLE_TIMEOUT s without a connection, checked every CULL_INTERVAL s.
        f"--MappingKernelManager.cull_idle_timeout={KERNEL_IDLE_TIMEOUT}",
        f"--MappingKernelManager.cull_interval={CULL_INTERVAL}",
        "--MappingKernelManager.cull_connected=False",
    ]


# Voila's page asks for its kernel's shutdown when it is closed or reloaded, with the _xsrf cookie
# that no Voila page sets (voila-dashboards/voila#1458: "403 ... '_xsrf' argument missing"), so every
# reload left a kernel of about 440 MB behind. The app has no login and runs nothing a request can
# choose, so the check only stopped that shutdown; culling above catches a page that never says goodbye.
TORNADO_SETTINGS = {"disable_check_xsrf": True}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m bodyimage_lite.explorer.app", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "--port", type=int, default=DEFAULT_PORT, help=f"the port to serve on (default {DEFAULT_PORT})"
    )
    parser.add_argument(
        "--max-pages",
        type=int,
        default=MAX_PAGES,
        help=f"pages served at once, one kernel (about 95 MiB) each (default {MAX_PAGES}; $BODYIMAGE_MAX_PAGES)",
    )
    parser.add_argument(
        "--own-simulators",
        action="store_true",
        help="each page its own simulated scene (about 45 MiB a page) instead of one render server for all",
    )
    parser.add_argument(
        "--notebook",
        default=str(APP_NOTEBOOK),
        help="the notebook to serve (default: the app's; benchmarks/bench_classroom.py serves its baseline)",
    )
    parser.add_argument(
        "--model",
        default=None,
        help=f"the model to explore: a run folder, a model.pt or 'pretrained' (default: ${MODEL_ENV}, "
        "else the shipped model), e.g. data/pretrained/scenarios/head",
    )
    args = parser.parse_args(argv)
    if args.max_pages < 1:
        parser.error(f"--max-pages must be at least 1; got {args.max_pages}")
    if args.model is not None:
        os.environ[MODEL_ENV] = args.model  # Voila's kernels inherit the server's environment
    try:
        model = chosen_model()  # a missing model is said here, not in the page
    except runfiles.ModelFileError as e:
        parser.error(str(e))
    if model is not None:  # absolute: Voila's kernel resolves it from notebooks/explorer/
        os.environ[MODEL_ENV] = str(Path(model).resolve())
    # One BLAS thread a kernel: a page's forward pass gains nothing from two on a shared server, and
    # a second thread would wait for a core the other pages use (Voila's kernels inherit this).
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from traitlets.config import Config  # lazy, with Voila: the server's own tools
    from voila.app import Voila

    shown = "the shipped model" if model is None else model
    print(
        f"the explorer of {shown}: http://127.0.0.1:{args.port}/ (at most {args.max_pages} pages at once; "
        "Ctrl-C stops it)",
        flush=True,
    )
    config = Config()
    config.VoilaConfiguration.multi_kernel_manager_class = limited_kernel_manager(args.max_pages)
    # One simulator for every page (explorer/renderer.py), where there is a simulator to share.
    shared = None if args.own_simulators or not meshes.meshes_installed() else renderer.start()
    if shared is not None:
        print(f"one simulator for every page: the render server, process {shared.pid}", flush=True)
    argv = voila_argv(args.port, Path(args.notebook).resolve())
    try:
        Voila.launch_instance(argv=argv, tornado_settings=TORNADO_SETTINGS, config=config)
    finally:
        renderer.stop(shared)
    return 0


if __name__ == "__main__":
    sys.exit(main())
