"""Sweeps: many training runs (variant x seed x budget), on this machine or on a Ray cluster.

A sweep is a list of :class:`RunSpec`; each run is one call of :func:`execute_run`, which makes its
data sets if they are missing, trains (or resumes from its checkpoint), is scored (on a
*validation* set wherever runs are compared, never the test set), and writes ``result.json`` into its run folder, with everything it printed in
``run.log`` beside it. A run whose ``result.json`` is there is not redone, so a sweep run again
continues where it stopped: a killed worker's run resumes from its last checkpoint (its stale
lock is taken over, ``runs.run_lock``), and nothing is half-written (``runs.atomic_path``).

Engines (:func:`run_sweep`):

- ``local``: a pool of processes on this machine, one run per core by default, each with
  ``threads`` torch threads (1 by default: a run's second thread adds less than a second run does);
- ``ray``: each run a Ray task asking for ``threads`` CPUs (and a GPU when the run's device is
  ``cuda``), on a cluster named by ``address`` (``auto``, or ``HOST:PORT``) or on a Ray instance
  started for the sweep. On several machines the run folders and data must be on a shared path.

The same specs give the same results on both engines (one thread a run, the same seeds). A run
that fails is reported with its error and the path of its log; the others go on. The tables
aggregate seeds with :func:`seed_summary` (mean, spread, n) and mark rows with fewer seeds than
asked.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import importlib.util
import multiprocessing
import os
import socket
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from threadpoolctl import threadpool_limits
from tqdm.auto import tqdm

from bodyimage_lite import formatting, hardware
from bodyimage_lite.config import EXPERIMENTS_PROFILE, SettingError, profile
from bodyimage_lite.dataset import check_dataset, ensure_dataset, load_dataset
from bodyimage_lite.evaluation import evaluate, score_model
from bodyimage_lite.runs import (
    LOSS_FIELDS,
    latest_model,
    read_json,
    read_losses,
    run_settings_changed,
    write_json,
)
from bodyimage_lite.threshold import ThresholdError, threshold_for_model
from bodyimage_lite.training import DeadErrorBranchError, check_run, train_or_resume

ENGINES = ("local", "ray")
RESULT = "result.json"
LOG = "run.log"
RAY_SETUP = (
    "python kit.py setup --with-ray; then, for a cluster on this machine: .venv/bin/ray get-auth-token "
    "--generate, and .venv/bin/ray start --head --node-ip-address 127.0.0.1 --num-cpus 2 (docs/experiments.md)"
)
ADDRESS_TIMEOUT_S = 3.0  # a cluster's head answers a connection at once; Ray itself retries for minutes


@dataclass(frozen=True)
class DataSpec:
    """A data set a run needs: ``n`` samples of ``seed`` at ``path``, made with ``options`` if missing
    (``dataset.generate_dataset``'s pipeline, backgrounds, scenario)."""

    path: str
    n: int
    seed: int
    options: dict = field(default_factory=dict)

    def ensure(self, workers=None):
        """The data set, generated first if the file is missing (``dataset.ensure_dataset``)."""
        return ensure_dataset(Path(self.path), self.n, self.seed, workers=workers, **self.options)

    def check(self) -> None:
        """Refuse now what :meth:`ensure` would refuse after minutes: a file there that is another data
        set, or one that cannot be made (its options, the simulator, its folder); makes nothing."""
        check_dataset(Path(self.path), self.n, self.seed, **self.options)

    @classmethod
    def of(cls, path) -> DataSpec:
        """The spec of an existing data set file (its size, seed and options read from it)."""
        meta = load_dataset(path).meta
        options = {k: meta[k] for k in ("backgrounds", "pipeline", "scenario") if k in meta}
        return cls(str(Path(path).resolve()), int(meta["n"]), int(meta["seed"]), options)


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: the row it belongs to (``name``), its training seed, its folder and data:
    ``train``, and ``score_on``, the set it is scored on (a validation set wherever runs are compared
    to choose among them, as in the ablation; never the test set then).

    ``settings``: the training profile's name under ``"profile"`` (default ``quick32``, the experiments'
    base) and any ``TrainConfig`` overrides (iterations, init, precision, device, ...); ``seed`` is the
    training seed (initial weights, batch order), the data being the same for every seed. ``n_use``: train
    on the first n samples of the training set only (0: all of them). ``stops``: iterations at which
    the run stops and its checkpoint is scored (a curve, :func:`_curve`); empty: scored once, at the end.
    """

    name: str
    seed: int
    folder: str
    train: DataSpec
    score_on: DataSpec
    settings: dict = field(default_factory=dict)
    n_use: int = 0
    stops: tuple = ()

    def config(self):
        """The run's TrainConfig."""
        s = dict(self.settings)
        return profile(s.pop("profile", EXPERIMENTS_PROFILE), seed=self.seed, **s)

    @property
    def label(self) -> str:
        """The row and the seed, for logs ("ema, seed 1"); a row named for its seed already keeps its name."""
        seed = f"seed {self.seed}"
        return self.name if self.name.endswith(seed) else f"{self.name}, {seed}"


def _check_folder(spec: RunSpec, cfg) -> None:
    """Refuse a run folder that holds a run of other settings (it would be taken as this one)."""
    differs = run_settings_changed(spec.folder, cfg)
    if differs:
        raise SettingError(
            f"{spec.folder} holds a run with other settings ({', '.join(differs)}); "
            "give the sweep another output folder, or delete that run",
            "out",
        )


def _scores(m: dict) -> dict:
    """The part of ``evaluation.evaluate``'s metrics a sweep keeps."""
    return {
        "threshold": m["threshold"],
        "kit": m["protocols"]["kit"],
        "authors": m["protocols"]["authors"],
        "by_method": {
            k: {"threshold": d["threshold"]["threshold"], "mask_match": d["mask_match"]}
            for k, d in m["by_method"].items()
        },
        "at_paper_threshold": m["at_paper_threshold"]["kit"],
    }


def execute_run(spec: RunSpec, workers=1) -> dict:
    """Make the data if missing, train or resume, score on ``score_on``; write and return the result.

    The result: the spec's name, seed and folder, the last row of ``losses.csv``, the training
    minutes, and the validation scores (:func:`_scores`), or ``"no_body_mode"`` with the reason when
    the model's errors show no body mode yet (an honest row: no T, no score). Returned as it is
    when the folder already holds it.
    """
    folder = Path(spec.folder)
    done = read_json(folder / RESULT)
    if done is not None:
        return done
    cfg = spec.config()
    _check_folder(spec, cfg)
    train_ds = spec.train.ensure(workers)
    if spec.n_use:
        train_ds = train_ds.subset(spec.n_use)
    scored_ds = spec.score_on.ensure(workers)
    if spec.stops:
        curve = _curve(spec, cfg, train_ds, scored_ds)
    else:
        train_or_resume(train_ds, folder, cfg, progress=False)
    record = read_json(folder / "config.json") or {}
    env = read_json(folder / "environment.json") or {}
    losses = read_losses(folder)
    result = {
        "name": spec.name,
        "seed": spec.seed,
        "folder": str(folder),
        "iterations": cfg.iterations,
        "last_losses": dict(zip(LOSS_FIELDS, map(float, losses[-1]))) if len(losses) else {},
        "minutes": record.get("timing", {}).get("seconds_this_session", 0) / 60,  # the last sitting
        "scored_on": {"path": spec.score_on.path, "n": spec.score_on.n, "seed": spec.score_on.seed},
        # what the run really used (precision "auto" is bf16 only where the CPU has it)
        "machine": {
            **{k: env.get(k) for k in ("device", "precision", "threads", "micro_batch")},
            "cpu": hardware.cpu().model,
        },
    }
    if spec.stops:
        result["curve"] = curve
        result["minutes"] = curve["minutes"][-1] if curve["minutes"] else 0.0
    else:
        try:
            result.update(_scores(evaluate(folder, scored_ds, train_ds, figures=False, progress=False)))
        except ThresholdError as e:
            result["no_body_mode"] = str(e)
    write_json(folder / RESULT, result)
    return result


CURVE_FIELDS = ("iteration", "minutes", "mask_match", "appearance_match", "threshold")


def _curve(spec: RunSpec, cfg, train_ds, scored_ds) -> dict:
    """Train up to each of ``spec.stops`` in turn; at each, T from training motor states (the paper's
    procedure) and the checkpoint's scores on ``score_on``. Minutes: this process's CPU time in
    training, the stops excluded. The points so far are kept in ``curve.json``, so a run stopped
    half-way continues from its last point. A point with no body mode yet has scores None; an error
    branch that died ends the curve (``died``). A run interrupted between two points (Ctrl-C, which
    writes a checkpoint) keeps the minutes it trained under ``carried_minutes``, and the next point
    counts them."""
    folder = Path(spec.folder)
    curve = read_json(folder / "curve.json") or {**{k: [] for k in CURVE_FIELDS}, "died": None}
    for stop in spec.stops[len(curve["iteration"]) :]:
        t0 = time.process_time()
        try:
            train_or_resume(train_ds, folder, cfg, fit_threshold=False, progress=False, until=stop)
        except DeadErrorBranchError as e:
            curve["died"] = str(e)
            break
        except KeyboardInterrupt:  # the checkpoint is written; the minutes since the last point are kept
            curve["carried_minutes"] = curve.get("carried_minutes", 0.0) + (time.process_time() - t0) / 60
            write_json(folder / "curve.json", curve)
            raise
        carried = curve.pop("carried_minutes", 0.0)
        minutes = (
            (time.process_time() - t0) / 60 + carried + (curve["minutes"][-1] if curve["minutes"] else 0.0)
        )
        model = latest_model(folder)  # the checkpoint at this stop; model.pt at the last
        try:
            choice, _ = threshold_for_model(model, train_ds.motor)
            summary = score_model(model, choice.threshold, scored_ds).summary()
            scores = (summary["mask_match"]["mean"], summary["appearance_match"]["mean"], choice.threshold)
        except ThresholdError:
            scores = (None, None, None)
        for k, v in zip(CURVE_FIELDS, (stop, minutes, *scores)):
            curve[k].append(v)
        write_json(folder / "curve.json", curve)
    return curve


def _guarded(spec: RunSpec, threads: int) -> dict:
    """:func:`execute_run` in a worker: ``threads`` torch threads, output into the run's ``run.log``;
    an exception becomes ``{"error": ..., "log": ...}`` (its traceback in the log), so one failing run
    does not stop the sweep."""
    torch.set_num_threads(threads)
    folder = Path(spec.folder)
    folder.mkdir(parents=True, exist_ok=True)
    log = folder / LOG
    # numpy's and sklearn's BLAS too (the GMM): the same threads on every engine, the same T to the bit
    limits = threadpool_limits(limits=threads)
    # line-buffered: `tail -f run.log` shows a run as it goes
    with (
        limits,
        open(log, "a", buffering=1) as f,
        contextlib.redirect_stdout(f),
        contextlib.redirect_stderr(f),
    ):
        print(
            f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} {spec.label} (pid {os.getpid()}, {threads} thread(s))"
        )
        try:
            return execute_run(spec)
        except Exception as e:
            traceback.print_exc()
            return {
                "name": spec.name,
                "seed": spec.seed,
                "error": f"{type(e).__name__}: {e}",
                "log": str(log),
            }


def _one_line(spec: RunSpec, r: dict) -> str:
    if "error" in r:
        return f"failed: {spec.label}: {r['error']} (log: {r['log']})"
    if "curve" in r:
        return f"done: {spec.label}: {len(r['curve']['iteration'])} points ({r['minutes']:.1f} min)"
    if "no_body_mode" in r:
        return f"done: {spec.label}: no body mode yet ({r['minutes']:.1f} min)"
    mm = r["kit"]["mask_match"]["mean"]
    return f"done: {spec.label}: T = {r['threshold']:.3f}, mask match {formatting.percent(mm)} ({r['minutes']:.1f} min)"


class _Progress:
    """The sweep's bar: runs done of all, running, failed, ETA; one line per finished run."""

    def __init__(self, total: int, done: int, show: bool):
        self.bar = tqdm(total=total, initial=done, desc="sweep", unit="run", disable=not show)
        self.failed = 0
        self.show = show

    def running(self, n: int) -> None:
        self.bar.set_postfix_str(f"running {n}, failed {self.failed}")

    def finished(self, spec: RunSpec, r: dict, running: int) -> None:
        self.failed += "error" in r
        if self.show:
            self.bar.write(_one_line(spec, r))
        self.bar.update(1)
        self.running(running)

    def close(self) -> None:
        self.bar.close()


def _exit_with_parent(parent: int, every_s: float = 2.0) -> None:
    """A worker's initializer: a thread that ends the worker when the sweep's process is gone (a
    SIGTERM or SIGKILL to the sweep alone would otherwise leave its runs training as orphans). The
    run resumes from its last checkpoint next time; checkpoints are written whole or not at all."""

    def watch():
        while os.getppid() == parent:
            time.sleep(every_s)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()


def _run_local(todo, workers: int, threads: int, progress: _Progress) -> dict:
    results = {}
    # spawn: a fresh interpreter a worker (fork and torch's threads do not mix)
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_exit_with_parent, initargs=(os.getpid(),)
    ) as pool:
        futures = {pool.submit(_guarded, spec, threads): spec for spec in todo}
        progress.running(min(workers, len(futures)))
        try:
            for n_done, f in enumerate(concurrent.futures.as_completed(futures), 1):
                spec = futures[f]
                try:
                    r = f.result()
                except concurrent.futures.process.BrokenProcessPool as e:  # a worker was killed
                    r = {"name": spec.name, "seed": spec.seed, "error": f"worker died: {e}", "log": ""}
                results[spec.folder] = r
                progress.finished(spec, r, min(workers, len(futures) - n_done))
        except KeyboardInterrupt:
            pool.shutdown(wait=True, cancel_futures=True)  # the workers write their checkpoints
            raise
    return results


def _no_ray() -> SettingError:
    return SettingError(f"--engine ray needs Ray, which is not installed here: {RAY_SETUP}", "engine")


def check_engine(engine: str, address=None, reach: bool = True) -> None:
    """Refuse in seconds an engine a sweep cannot use: an unknown name, an address without Ray, and
    (``reach``) for Ray an ``address`` HOST:PORT (``ray://`` too) where nothing answers, or no Ray
    installed. ``auto`` and no address are left to Ray. Called before any data are made."""
    if engine not in ENGINES:
        raise SettingError(f"unknown engine {engine!r}; choose one of {', '.join(ENGINES)}", "engine")
    if address and engine != "ray":
        raise SettingError("--address names a Ray cluster: use it with --engine ray", "address")
    if not reach or engine != "ray":
        return
    if address and address != "auto":
        host, _, port = address.split("://", 1)[-1].rpartition(":")
        if not host or not port.isdigit():
            raise SettingError(
                f"address must be auto or HOST:PORT, e.g. 127.0.0.1:6379; got {address!r}", "address"
            )
        try:
            socket.create_connection((host.strip("[]"), int(port)), timeout=ADDRESS_TIMEOUT_S).close()
        except OSError as e:
            raise SettingError(
                f"nothing answers at {address} ({e.strerror or e}): no Ray cluster runs there. Start one "
                f"({RAY_SETUP}), give the address its head printed, or leave --address out to start Ray for "
                "this sweep only",
                "address",
            ) from None
    if importlib.util.find_spec("ray") is None:
        raise _no_ray()


def _ray_init(address, workers: int):
    try:
        import ray  # lazy: an optional extra (`kit.py setup --with-ray`), only this engine needs it
    except ImportError:
        raise _no_ray() from None
    if ray.is_initialized():
        return ray, False
    try:
        if address:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
        else:  # a Ray instance for this sweep only, on this machine
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, configure_logging=False)
    except ray.exceptions.AuthenticationError as e:
        raise SettingError(
            f"the Ray cluster at {address!r} refused this machine's token ({e}); put the cluster's token in "
            "~/.ray/auth_token or RAY_AUTH_TOKEN (`ray get-auth-token` on the head prints it)",
            "address",
        ) from None
    except ConnectionError as e:
        raise SettingError(
            f"no Ray cluster at {address!r} ({e}); start one ({RAY_SETUP}), or leave --address out to "
            "start Ray for this sweep only",
            "address",
        ) from None
    return ray, True


def _run_ray(todo, address, workers: int, threads: int, progress: _Progress) -> dict:
    ray, started = _ray_init(
        address, workers * threads
    )  # a Ray instance of our own: CPUs for all runs at once
    results = {}
    try:
        task = ray.remote(_guarded)
        refs = {}
        for spec in todo:
            gpus = 1 if spec.settings.get("device") == "cuda" else 0
            refs[task.options(num_cpus=threads, num_gpus=gpus, max_retries=0).remote(spec, threads)] = spec
        pending = list(refs)
        # the tasks waiting for a CPU are not running: at most the cluster's CPUs over a run's threads
        slots = max(1, int(ray.cluster_resources().get("CPU", workers * threads) // threads))
        progress.running(min(slots, len(pending)))
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            spec = refs[ready[0]]
            try:
                r = ray.get(ready[0])
            except Exception as e:  # the worker process died (killed, out of memory): no result
                r = {"name": spec.name, "seed": spec.seed, "error": f"Ray task failed: {e}", "log": ""}
            results[spec.folder] = r
            progress.finished(spec, r, min(slots, len(pending)))
    finally:
        if started:
            ray.shutdown()
    return results


def run_sweep(
    specs, engine: str = "local", workers=None, address=None, threads: int = 1, progress: bool = True
) -> list[dict]:
    """Run every spec not yet done; return the results in the specs' order (see the module docstring).

    ``workers``: runs at a time (local engine; the CPUs of a Ray instance started for the sweep);
    default: this machine's cores over ``threads``, the torch threads (and CPUs a Ray task asks for) a run. ``address``: an existing Ray cluster (``auto``, ``HOST:PORT``).
    The data sets are made first, each once, so that parallel runs do not make the same file twice.
    Before that, all that can be is checked (:func:`check_engine`, each run folder's settings and lock,
    each data set's file or options), so that a sweep that cannot run says why within seconds.
    """
    check_engine(engine, address, reach=False)
    specs = list(specs)
    folders = [s.folder for s in specs]
    if len(set(folders)) != len(folders):
        raise SettingError("two runs of the sweep share a folder: give each variant and seed its own", "out")
    if int(threads) < 1:
        raise SettingError(f"threads must be at least 1; got {threads}", "threads")
    workers = int(workers or max(1, (os.cpu_count() or 1) // int(threads)))
    results = {s.folder: read_json(Path(s.folder) / RESULT) for s in specs}
    todo = [s for s in specs if results[s.folder] is None]
    datas = {d.path: d for s in todo for d in (s.train, s.score_on)}.values()
    # everything that can be checked, checked before minutes go into data or training
    if todo:
        check_engine(engine, address)
    for spec in todo:
        cfg = spec.config()
        _check_folder(spec, cfg)
        check_run(spec.folder, cfg)  # its settings, a half-way run of others, a process training there
    for data in datas:
        data.check()
    for data in datas:
        data.ensure(workers)
    bar = _Progress(len(specs), len(specs) - len(todo), progress)
    try:
        if todo and engine == "local":
            results.update(_run_local(todo, min(workers, len(todo)), threads, bar))
        elif todo:
            results.update(_run_ray(todo, address, workers, threads, bar))
    finally:
        bar.close()
    failed = [r for r in results.values() if "error" in r]
    if failed and progress:
        print(
            f"{len(failed)} of {len(specs)} runs failed (their logs say why); run the sweep again to retry them"
        )
    return [results[s.folder] for s in specs]


def seed_summary(values, asked: int) -> dict:
    """Mean, spread (sample standard deviation over seeds; 0 for one seed), min, max and n of one
    score over a row's seeds; ``complete`` is False when fewer than ``asked`` seeds are in."""
    v = np.asarray([x for x in values if x is not None], np.float64)
    return {
        "mean": float(v.mean()) if v.size else None,
        "spread": float(v.std(ddof=1)) if v.size > 1 else 0.0,
        "min": float(v.min()) if v.size else None,
        "max": float(v.max()) if v.size else None,
        "n": int(v.size),
        "asked": int(asked),
        "complete": bool(v.size >= asked),
    }


def seed_cell(s: dict, percent: bool = True) -> str:
    """A table cell for :func:`seed_summary`: "71.2 ± 3.1 % (n = 3)", "(n = 2 of 3)" when short."""
    if not s["n"]:
        return f"none of {s['asked']}"
    n = f"n = {s['n']}" + ("" if s["complete"] else f" of {s['asked']}")
    if s["n"] == 1:
        return f"{formatting.percent(s['mean'])} ({n})" if percent else f"{s['mean']:.3f} ({n})"
    if percent:
        return f"{formatting.mean_std(s['mean'], s['spread'])} ({n})"
    return f"{s['mean']:.3f} ± {s['spread']:.3f} ({n})"
