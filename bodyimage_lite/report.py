"""The main job and what it tells: data sets, training, evaluation, and a report beside the paper.

:func:`reproduce` is what ``make reproduce`` runs; :func:`results_table` is the one table of a
model's numbers beside the paper's, for ``metrics.json`` dicts and for
:meth:`bodyimage_lite.metrics.Scores.summary` alike.
"""

from __future__ import annotations

import time
from pathlib import Path

import torch

from bodyimage_lite import hardware
from bodyimage_lite.config import (
    PAPER_RESULTS,
    TEST_SEED,
    TRAIN_SEED,
    ModelConfig,
    SettingError,
    TrainConfig,
    profile,
)
from bodyimage_lite.dataset import ensure_dataset
from bodyimage_lite.evaluation import evaluate
from bodyimage_lite.formatting import mean_std, percent
from bodyimage_lite.runs import is_finished, read_json, read_losses, run_settings_changed, write_text
from bodyimage_lite.training import measure_speed, train_or_resume


def _iterations_done(run: Path) -> int:
    """Iterations a stopped run (its losses.csv) has done; 0 for a new one."""
    rows = read_losses(run)
    return int(rows[-1, 0]) if len(rows) else 0


def _duration(seconds: float) -> str:
    return f"{seconds / 60:.0f} min" if seconds < 5400 else f"{seconds / 3600:.1f} h"


def results_table(metrics: dict) -> str:
    """A markdown table of a model's numbers beside the paper's.

    ``metrics``: a ``metrics.json`` dict (``evaluation.evaluate``) or ``Scores.summary()``.
    """
    p = PAPER_RESULTS
    how = f" ({metrics['threshold_method']})" if "threshold_method" in metrics else ""
    if str(metrics.get("threshold_reason", "")).startswith("no body mode"):
        how += ": **no body mode**, the mixture's crossing (`--allow-no-body-mode`)"
    rows = [
        "| | paper | this model |",
        "|---|---|---|",
        f"| threshold T | {p['threshold']} | {metrics['threshold']:.3f}{how} |",
        f"| mask match (IoU) | {mean_std(p['mask_match_mean'], p['mask_match_std'])} "
        f"| {mean_std(metrics['mask_match'])} |",
        f"| appearance match | {mean_std(p['appearance_match_mean'], p['appearance_match_std'])} "
        f"| {mean_std(metrics['appearance_match'])} |",
    ]
    visible = metrics.get("mask_match_arm_visible")
    if visible:
        rows.append(
            f"| mask match, arm in view only | | {mean_std(visible)} ({visible['n']} of {metrics['n_test']}) |"
        )
    for name, d in metrics.get("protocols", {}).items():
        at_t = metrics["at_paper_threshold"][name]
        rows.append(
            f"| {name} protocol (docs/metrics.md) | | mask {mean_std(d['mask_match'])}, appearance "
            f"{mean_std(d['appearance_match'])}; at the paper's T = {p['threshold']}: mask {mean_std(at_t['mask_match'])} |"
        )
    for name, d in metrics.get("objects", {}).items():
        rows.append(
            f"| {name}: share of its components in the body mask | | {percent(d['share_in_body_mask'])} |"
        )
    for m, d in metrics.get("by_method", {}).items():
        rows.append(
            f"| with `{m}` (T = {d['threshold']['threshold']:.3f}) | | mask {mean_std(d['mask_match'])}, "
            f"appearance {mean_std(d['appearance_match'])}; {d['threshold']['diagnosis']} |"
        )
    return "\n".join(rows)


def write_report(run: Path, metrics: dict, cfg: TrainConfig, seconds: float, profile_name: str) -> Path:
    """``report.md`` in the run folder: the training, the table beside the paper, the figures."""
    timing = (read_json(run / "config.json") or {}).get("timing", {})
    env = read_json(run / "environment.json") or {}
    cpu = env.get("cpu") or {}
    machine = (
        f" ({cpu['model']}: {', '.join(cpu['features']) or 'none of AVX2, AVX-512, AMX'})"
        if cpu and env.get("device") == "cpu"
        else ""
    )
    lines = [
        f"# bodyimage_lite report: profile `{profile_name}`",
        "",
        f"Training: {cfg.iterations} iterations of batch {cfg.batch_size}, {cfg.filters} filters"
        f"{'' if cfg.filters == ModelConfig.filters else f' (the paper: {ModelConfig.filters})'}, LR "
        f"{cfg.lr_start:g} -> {cfg.lr_end:g}, alpha 0 -> 1 over the first {percent(cfg.alpha_fraction, 0)}; "
        f"{env.get('device', '?')}{machine}, {env.get('precision', '?')}, "
        f"{timing.get('seconds_this_session', float('nan')) / 60:.1f} min "
        f"({timing.get('images_per_second', float('nan')):.0f} images/s). Whole job: {seconds / 60:.1f} min.",
        "",
        f"Test set: {metrics['test_set']} ({metrics['n_test']} samples). Threshold: {metrics['threshold_reason']}.",
        "",
        results_table(metrics),
        "",
        f"Made by `bodyimage reproduce --profile {profile_name}`; all numbers are computed by it.",
        "",
        "## Figures",
        "",
    ]
    for name in ("fig4_results", "fig5_histogram", "fig6_evaluation", "fig7_sweep", "loss_curves"):
        lines += [f"![{name}](figures/{name}.png)", ""]
    return write_text(run / "report.md", "\n".join(lines))


def reproduce(
    profile_name: str = "quick",
    data_dir: Path = Path("data"),
    runs_dir: Path = Path("runs"),
    n_train: int = 8000,
    n_test: int = 2000,
    workers=None,
) -> Path:
    """The main job: data sets (made if missing), training, evaluation, a markdown report.

    Data sets are ``data_dir/pepper_{train,test}.npz`` (seeds 0 and 1); the run is
    ``runs_dir/<profile_name>``, resumed when a checkpoint is there. Returns the report's path.
    """
    for setting, n in (("n_train", n_train), ("n_test", n_test)):
        if int(n) < 1:
            raise SettingError(f"{setting} must be at least 1 sample; got {n}", setting)
    t0 = time.perf_counter()
    sets = {}
    for name, n, seed in (("train", n_train, TRAIN_SEED), ("test", n_test, TEST_SEED)):
        path = Path(data_dir) / f"pepper_{name}.npz"
        print(f"[1/4] {'using' if path.exists() else 'generating'} {path} ({n} samples, seed {seed})")
        sets[name] = ensure_dataset(path, n, seed, workers=workers)
    run = Path(runs_dir) / profile_name
    cfg = profile(profile_name)
    changed = run_settings_changed(run, cfg)
    if changed:  # e.g. a run of the kit's earlier quick profile, kept from before an update
        raise SettingError(
            f"{run} holds a run with other settings than the {profile_name!r} profile's (in "
            f"{', '.join(changed)}), perhaps one of an earlier version of the kit; move it aside (e.g. to "
            f"{run}-old) or delete it, then run again",
            "profile",
        )
    if is_finished(run):
        print(f"[2/4] {run} is already trained; using it (delete the folder to train again)")
    else:
        print(f"[2/4] training the {profile_name!r} profile: {cfg.iterations} iterations of {cfg.batch_size}")
        left = cfg.iterations - _iterations_done(run)
        rate = measure_speed(sets["train"], cfg)
        print(
            f"      expected: about {_duration(left * cfg.batch_size / rate)} on this machine "
            f"({rate:.0f} images/s in a 10 s warm-up on {hardware.cpu().model}, {torch.get_num_threads()} threads)"
        )
    train_or_resume(sets["train"], run, cfg)
    print("[3/4] evaluating on the test set")
    metrics = evaluate(run, sets["test"], sets["train"])
    report = write_report(run, metrics, cfg, time.perf_counter() - t0, profile_name)
    print(results_table(metrics))
    print(f"[4/4] report: {report}")
    return report
