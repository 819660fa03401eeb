"""Candidates against a baseline, sample by sample, on one evaluation set.

Two evaluations of the same samples (``bodyimage evaluate ... --out FOLDER``: its ``metrics.json`` and
``per_sample_metrics.npz``) are compared pair by pair: for each sample the candidate's score minus the
baseline's, then the mean of those differences and its standard error (their standard deviation over
the square root of N). Both models meet the same postures and backgrounds, so the samples' own
difficulty cancels and a difference of two standard errors is visible where the two means' spreads
(about 18 points each) would hide it (docs/fidelity.md, "The seed spread at 640 k images").
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bodyimage_lite import figures
from bodyimage_lite.config import SettingError
from bodyimage_lite.formatting import mean_std, percent
from bodyimage_lite.runs import read_json, write_json, write_text

MEASURES = ("mask_match", "appearance_match")


@dataclass(frozen=True)
class Evaluation:
    """One evaluation folder: its per-sample scores (fractions in [0, 1], shape (N,)) and its record."""

    folder: Path
    label: str
    test_set: str
    protocol: str
    threshold: float
    scores: dict  # measure -> (N,) float
    arm_share: np.ndarray  # (N,) share of each image the arm covers: identifies the samples

    @property
    def n(self) -> int:
        return len(self.arm_share)


def _label(record: dict, folder: Path) -> str:
    """The run's name (the model file's folder), with the iteration of a checkpoint look or, for a
    finished run, its schedule ("pretrained, 20,000 x 32"): a shipped model replaced later keeps its name."""
    name = Path(record.get("model", str(folder))).parent.name or folder.name
    training = record.get("training") or {}
    iteration = training.get("checkpoint_iteration")
    if iteration is not None:
        return f"{name}, iteration {iteration:,}"
    config = training.get("train_config") or {}
    if config.get("iterations") and config.get("batch_size"):
        return f"{name}, {config['iterations']:,} x {config['batch_size']}"
    return name


def load_evaluation(folder) -> Evaluation:
    """Read an evaluation folder written by ``bodyimage evaluate --out FOLDER``.

    Raises SettingError, saying which command makes it, when the folder holds no evaluation.
    """
    folder = Path(folder)
    record = read_json(folder / "metrics.json")
    per_sample = folder / "per_sample_metrics.npz"
    if record is None or not per_sample.exists():
        raise SettingError(
            f"{folder} holds no evaluation (metrics.json and per_sample_metrics.npz): make one with "
            f"`bodyimage evaluate --run RUN --test data/pepper_val.npz --out {folder}`"
        )
    with np.load(per_sample) as z:
        scores = {m: np.asarray(z[m], np.float64) for m in MEASURES}
        arm_share = np.asarray(z["arm_share"], np.float64)
    return Evaluation(
        folder=folder,
        label=_label(record, folder),
        test_set=str(record.get("test_set", "?")),
        protocol=str(record.get("protocol", "kit")),
        threshold=float(record["threshold"]),
        scores=scores,
        arm_share=arm_share,
    )


def paired_difference(candidate: np.ndarray, baseline: np.ndarray) -> dict:
    """Mean of ``candidate - baseline`` over the samples and its standard error (both (N,), N >= 2).

    Returns ``{"mean": .., "se": .., "n": N}`` in the scores' units (fractions).
    """
    d = np.asarray(candidate, np.float64) - np.asarray(baseline, np.float64)
    if d.ndim != 1 or len(d) < 2:
        raise ValueError(
            f"a paired difference needs two equal-length score vectors of 2 or more, got {d.shape}"
        )
    return {"mean": float(d.mean()), "se": float(d.std(ddof=1) / np.sqrt(len(d))), "n": len(d)}


def _check_same_samples(base: Evaluation, other: Evaluation) -> None:
    """Refuse a comparison of evaluations made on different samples or under different protocols."""
    same = other.n == base.n and np.array_equal(other.arm_share, base.arm_share)
    if not same:
        raise SettingError(
            f"{other.folder} was scored on other samples than {base.folder} ({other.n} samples of "
            f"{other.test_set} against {base.n} of {base.test_set}): evaluate both on the same set, "
            "e.g. --test data/pepper_val.npz"
        )
    if other.protocol != base.protocol:
        raise SettingError(
            f"{other.folder} was scored under the {other.protocol} protocol, {base.folder} under the "
            f"{base.protocol} one: evaluate both with the same --protocol"
        )


def compare(baseline, candidates) -> dict:
    """Each candidate evaluation against the baseline, sample by sample.

    ``baseline``, ``candidates``: evaluation folders (see :func:`load_evaluation`). Returns a record:
    the baseline's and each candidate's means, and per candidate and measure the paired difference
    (:func:`paired_difference`, fractions).
    """
    if not candidates:
        raise SettingError("give at least one candidate evaluation after the baseline")
    base = load_evaluation(baseline)
    if base.n < 2:  # a standard error needs two samples
        raise SettingError(
            f"{base.folder} was scored on {base.n} sample: comparing sample by sample needs at least 2; "
            "evaluate on a larger set, e.g. --test data/pepper_val.npz"
        )
    rows = []
    for folder in candidates:
        ev = load_evaluation(folder)
        _check_same_samples(base, ev)
        rows.append(
            {
                "label": ev.label,
                "folder": str(ev.folder),
                "threshold": ev.threshold,
                "means": {m: float(ev.scores[m].mean()) for m in MEASURES},
                "paired": {m: paired_difference(ev.scores[m], base.scores[m]) for m in MEASURES},
            }
        )
    return {
        "baseline": {
            "label": base.label,
            "folder": str(base.folder),
            "threshold": base.threshold,
            "means": {m: float(base.scores[m].mean()) for m in MEASURES},
        },
        "test_set": base.test_set,
        "n": base.n,
        "protocol": base.protocol,
        "candidates": rows,
    }


def comparison_table(result: dict) -> str:
    """The comparison as a Markdown table, in percentage points."""
    b = result["baseline"]
    lines = [
        f"Against {b['label']} ({result['n']} samples of {result['test_set']}, {result['protocol']} protocol; "
        "paired: the mean of candidate minus baseline, sample by sample, ± its standard error):",
        "",
        "| evaluation | T | mask match | paired, points | appearance | paired, points |",
        "|---|---|---|---|---|---|",
        f"| {b['label']} (baseline) | {b['threshold']:.3f} | {percent(b['means']['mask_match'])} | | "
        f"{percent(b['means']['appearance_match'])} | |",
    ]
    for r in result["candidates"]:
        m, a = r["paired"]["mask_match"], r["paired"]["appearance_match"]
        lines.append(
            f"| {r['label']} | {r['threshold']:.3f} | {percent(r['means']['mask_match'])} | "
            f"{mean_std(m['mean'], m['se'], 2, signed=True, unit='')} | {percent(r['means']['appearance_match'])} | "
            f"{mean_std(a['mean'], a['se'], 2, signed=True, unit='')} |"
        )
    lines += ["", "A difference under two standard errors is not a difference."]
    return "\n".join(lines) + "\n"


def run_comparison(baseline, candidates, out=None) -> dict:
    """:func:`compare`, and with ``out`` also ``comparison.json``, ``comparison.md`` and ``comparison.png``."""
    result = compare(baseline, candidates)
    if out is not None:
        out = Path(out)
        fig = figures.comparison_figure(result)  # drawn first: a failure leaves no files behind
        write_json(out / "comparison.json", result)
        write_text(out / "comparison.md", comparison_table(result))
        figures.save_figure(fig, out / "comparison.png")
    return result
