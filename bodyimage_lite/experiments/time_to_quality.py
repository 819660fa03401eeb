"""Time to quality: mask match against CPU minutes of training, for a few schedules.

Each schedule trains the network on the kit's training set for the same number of images
(``images`` / batch size iterations), stopping ``points`` times along the way; at each stop the
checkpoint's network gets T from training motor states (the paper's procedure) and is scored on a
**validation** set (seed 2), never the test set, because the quick profile is picked from these
curves. Training minutes exclude the stops. The LR of every schedule falls over its whole run, so a
point halfway along a run is not a run of half the length: it is how far a run of this length has got.

Results go to ``OUT/time_to_quality.json`` and ``OUT/time_to_quality.png``; a schedule already
done is not redone and a stopped one continues from its checkpoint.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from bodyimage_lite.config import SettingError, profile
from bodyimage_lite.evaluation import score_model
from bodyimage_lite.figures import save_figure, time_to_quality_figure
from bodyimage_lite.runs import load_checkpoint_model, read_json, write_json
from bodyimage_lite.threshold import ThresholdError, threshold_for_model
from bodyimage_lite.training import DeadErrorBranchError, train


@dataclass(frozen=True)
class Schedule:
    """One curve: a short key (its run folder), a name and the quick profile's settings it changes."""

    key: str
    name: str
    train: dict = field(default_factory=dict)


SCHEDULES = (
    Schedule("quick", "quick: LR 2e-3, batch 32"),
    Schedule("warmup", "LR 4e-3, 5 % warm-up", {"lr_start": 4e-3, "warmup_fraction": 0.05}),
    Schedule("batch64", "batch 64, LR 2e-3", {"batch_size": 64}),
    Schedule("lr4e-3", "LR 4e-3, no warm-up", {"lr_start": 4e-3}),
)


def _save_curve(out: Path, results: dict, name: str, curve: dict) -> dict:
    """Write one schedule's curve into the results file, keeping the curves another process (running
    another schedule into the same folder) has written meanwhile; returns the merged results."""
    merged = read_json(out / "time_to_quality.json") or results
    merged["curves"][name] = curve
    write_json(out / "time_to_quality.json", merged)
    return merged


def run_time_to_quality(
    train_ds,
    val_ds,
    out="runs/time_to_quality",
    images: int = 96_000,
    points: int = 4,
    schedules=SCHEDULES,
    progress: bool = True,
) -> dict:
    """Train every schedule for ``images`` images, scoring ``points`` times; write and return the curves.

    Returns {"images", "points", "curves": {name: {"iteration", "minutes", "mask_match",
    "appearance_match", "threshold"} lists, "died": None or a message}}; a point where no body
    mode was found yet has mask match None.
    """
    if points < 1 or images < points:
        raise SettingError(f"points must be at least 1 and at most images; got {points}", "points")
    out = Path(out)
    results = read_json(out / "time_to_quality.json") or {"images": images, "points": points, "curves": {}}
    if (results["images"], results["points"]) != (images, points):
        raise SettingError(f"{out} holds curves of another budget; use another output folder", "out")
    for s in schedules:
        curve = results["curves"].get(s.name)
        if curve and curve.get("done"):
            continue
        batch = s.train.get("batch_size", profile("quick").batch_size)
        # checkpoints only at the stops (train writes one whenever it stops)
        cfg = profile("quick", **{**s.train, "iterations": images // batch, "checkpoint_every": 10**9})
        run = out / s.key
        curve = curve or {
            "iteration": [],
            "minutes": [],
            "mask_match": [],
            "appearance_match": [],
            "threshold": [],
        }
        curve["died"] = None
        stops = [round(cfg.iterations * (i + 1) / points) for i in range(points)]
        print(f"--- {s.name}: {cfg.iterations} iterations of {cfg.batch_size}")
        for stop in stops[len(curve["iteration"]) :]:
            t0 = time.process_time()
            try:
                train(
                    train_ds, run, cfg, resume=(run / "checkpoint.pt").exists(), progress=progress, until=stop
                )
            except DeadErrorBranchError as e:
                curve["died"] = str(e)
                break
            minutes = (time.process_time() - t0) / 60 + (curve["minutes"][-1] if curve["minutes"] else 0.0)
            model, _ = load_checkpoint_model(run)
            try:
                choice, _ = threshold_for_model(model, train_ds.motor)
                summary = score_model(model, choice.threshold, val_ds).summary()
                scores = (
                    summary["mask_match"]["mean"],
                    summary["appearance_match"]["mean"],
                    choice.threshold,
                )
            except ThresholdError:
                scores = (None, None, None)
            for k, v in zip(
                ("iteration", "minutes", "mask_match", "appearance_match", "threshold"),
                (stop, minutes, *scores),
            ):
                curve[k].append(v)
            results = _save_curve(out, results, s.name, curve)
        curve["done"] = True
        results = _save_curve(out, results, s.name, curve)

    save_figure(time_to_quality_figure(results), out / "time_to_quality.png")
    return results
