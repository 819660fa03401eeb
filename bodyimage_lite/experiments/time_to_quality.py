"""Time to quality: mask match against CPU minutes of training, for a few schedules.

Each schedule trains the network on the kit's training set for the same number of images
(``images`` / batch size iterations), stopping ``points`` times along the way; at each stop the
checkpoint's network gets T from training motor states (the paper's procedure) and is scored on a
**validation** set (seed 2), never the test set, because the quick profile is picked from these
curves. Training minutes exclude the stops. The LR of every schedule falls over its whole run, so a
point halfway along a run is not a run of half the length: it is how far a run of this length has got.

The schedules are one sweep (``experiments.sweep``), so they run side by side, on this machine or
on a Ray cluster. Results go to ``OUT/time_to_quality.json`` and ``OUT/time_to_quality.png``; a
schedule already done is not redone and a stopped one continues from its last point.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from bodyimage_lite.config import EXPERIMENTS_PROFILE, SettingError, profile
from bodyimage_lite.experiments.sweep import DataSpec, RunSpec, run_sweep
from bodyimage_lite.figures import save_figure, time_to_quality_figure
from bodyimage_lite.runs import read_json, write_json


@dataclass(frozen=True)
class Schedule:
    """One curve: a short key (its run folder), a name and the quick profile's settings it changes."""

    key: str
    name: str
    train: dict = field(default_factory=dict)


# The quick profile and, one at a time, the levers of issue "time to quality" (config.TrainConfig's
# fields beyond the paper); then the screened ones combined (docs/experiments.md, "Time to quality").
SCHEDULES = (
    Schedule("quick", "quick: LR 2e-3, batch 32"),
    Schedule("warmup", "LR 4e-3, 5 % warm-up", {"lr_start": 4e-3, "warmup_fraction": 0.05}),
    Schedule("batch64", "batch 64, LR 2e-3", {"batch_size": 64}),
    Schedule("lr4e-3", "LR 4e-3, no warm-up", {"lr_start": 4e-3}),
    Schedule("cosine", "cosine LR 2e-3 -> 1e-5", {"lr_shape": "cosine"}),
    Schedule("ema", "weight average (EMA 0.999)", {"ema_decay": 0.999}),
    Schedule("adamw", "AdamW, weight decay 0.01", {"optimizer": "adamw", "weight_decay": 0.01}),
    Schedule("clip", "LR 4e-3, gradient norm clipped to 1", {"lr_start": 4e-3, "grad_clip": 1.0}),
    Schedule("errlr", "LR 4e-3, error branch at half", {"lr_start": 4e-3, "error_lr_scale": 0.5}),
    Schedule("filters16", "16 filters", {"filters": 16}),
    # the weight average ahead at 352 k, with the higher LR that errlr keeps alive: an average pays most
    # where the weights are noisiest
    Schedule(
        "ema-errlr",
        "EMA 0.999, LR 4e-3, error branch at half",
        {"ema_decay": 0.999, "lr_start": 4e-3, "error_lr_scale": 0.5},
    ),
    # the two levers ahead at 352 k that cost nothing per image; the cosine's LR stays high longer, where
    # an average of the weights has the most noise to take out
    Schedule("ema-cosine", "EMA 0.999, cosine LR", {"ema_decay": 0.999, "lr_shape": "cosine"}),
    # 16 filters (the time lever: about three times the images a second) with the per-image levers, at
    # its own budget of about 1 M images
    Schedule("filters16-ema", "16 filters, EMA 0.999", {"filters": 16, "ema_decay": 0.999}),
    Schedule("filters16-cosine", "16 filters, cosine LR", {"filters": 16, "lr_shape": "cosine"}),
)


def run_time_to_quality(
    train_path,
    val_path,
    out="runs/time_to_quality",
    images: int = 96_000,
    points: int = 4,
    schedules=SCHEDULES,
    progress: bool = True,
    engine: str = "local",
    address=None,
    workers=None,
    threads: int = 1,
    device: str | None = None,
    seeds=(0,),
) -> dict:
    """Train every schedule for ``images`` images, scoring ``points`` times; write and return the curves.

    ``train_path``, ``val_path``: the data set files (the validation set made if missing is the
    caller's job). The schedules are one sweep (``experiments.sweep``: ``engine``, ``address``,
    ``workers`` as there), each run a curve. ``seeds``: training seeds of every schedule (the data are the
    same); each seed's curve and folder are named by :func:`curve_name_and_key`. Returns {"images",
    "points", "curves": {name: {"iteration", "minutes", "mask_match", "appearance_match", "threshold"}
    lists, "died": None or a message}}; a point where no body mode was found yet has mask match None.
    """
    if not seeds or any(int(k) < 0 for k in seeds):
        raise SettingError(f"seeds must be one or more training seeds >= 0; got {list(seeds)}", "seeds")
    if points < 1 or images < points:
        raise SettingError(f"points must be at least 1 and at most images; got {points}", "points")
    out = Path(out)
    results = read_json(out / "time_to_quality.json") or {"images": images, "points": points, "curves": {}}
    if (results["images"], results["points"]) != (images, points):
        raise SettingError(f"{out} holds curves of another budget; use another output folder", "out")
    train, val = DataSpec.of(train_path), DataSpec.of(val_path)
    specs = []
    for s in schedules:
        batch = s.train.get("batch_size", profile(EXPERIMENTS_PROFILE).batch_size)
        iterations = images // batch
        if iterations < points:  # each point needs an iteration of its own
            raise SettingError(
                f"images must be at least {points} batches of {batch} ({points * batch}) for {points} "
                f"points of schedule {s.name!r}; got {images}",
                "images",
            )
        # checkpoints only at the stops (train writes one whenever it stops)
        settings = {
            "profile": EXPERIMENTS_PROFILE,
            **s.train,
            "iterations": iterations,
            "checkpoint_every": 10**9,
        }
        if device:
            settings["device"] = device
        stops = tuple(round(iterations * (i + 1) / points) for i in range(points))
        for seed in seeds:
            name, key = curve_name_and_key(s, seed)
            specs.append(
                RunSpec(name, int(seed), str((out / key).resolve()), train, val, settings, stops=stops)
            )
    for spec, r in zip(
        specs,
        run_sweep(specs, engine=engine, workers=workers, address=address, progress=progress, threads=threads),
    ):
        if "curve" in r:
            results["curves"][spec.name] = {**r["curve"], "done": True}
    write_json(out / "time_to_quality.json", results)
    save_figure(time_to_quality_figure(results), out / "time_to_quality.png")
    return results


def curve_name_and_key(s: Schedule, seed: int) -> tuple[str, str]:
    """A schedule's curve name and run folder for a training seed: seed 0's are the schedule's own,
    seed k's add ", seed k" and "-seedk" ("16 filters, seed 1", "filters16-seed1")."""
    return (s.name, s.key) if seed == 0 else (f"{s.name}, seed {seed}", f"{s.key}-seed{seed}")


def curve_key(name: str) -> str:
    """The run folder of a curve named by :func:`curve_name_and_key`: ``"16 filters, seed 1"`` ->
    ``"filters16-seed1"``. A name no schedule has is its own key."""
    last = name.rsplit(" ", 1)[-1]
    seeds = (0, int(last)) if last.isdigit() else (0,)
    for s in SCHEDULES:
        for seed in seeds:
            named, key = curve_name_and_key(s, seed)
            if named == name:
                return key
    return name


def combine_curves(paths, keys=None) -> dict:
    """The curves of several sweeps (their ``time_to_quality.json``) as one results dict for
    :func:`bodyimage_lite.figures.time_to_quality_figure`. Each curve keeps its own ``images`` and
    ``points``; one of another budget than the first file's is labelled with it ("16 filters (1056 k
    images)"). ``keys``: the curves to keep, by run folder (``quick``, ``filters16-seed1``), in this order;
    default all, file by file."""
    if not paths:
        raise SettingError("give one or more time_to_quality.json files")
    results, found = None, {}
    for path in map(Path, paths):
        try:
            sweep = read_json(path)
        except ValueError:  # not text, or not JSON (a figure given for its data)
            sweep = {}
        if sweep is None:
            raise SettingError(
                f"{path} does not exist; a sweep writes it: bodyimage time-to-quality --out {path.parent}"
            )
        if not (isinstance(sweep, dict) and {"images", "points", "curves"} <= sweep.keys()):
            raise SettingError(f"{path} is not a sweep's time_to_quality.json (no images, points and curves)")
        results = results or {"images": sweep["images"], "points": sweep["points"], "curves": {}}
        other = (sweep["images"], sweep["points"]) != (results["images"], results["points"])
        for name, c in sweep["curves"].items():
            key = curve_key(name)
            if key in found:
                raise SettingError(f"curve {key} is in {found[key][0]} and in {path}; give each file once")
            label = f"{name} ({sweep['images'] // 1000} k images)" if other else name
            found[key] = (path, label, {**c, "images": sweep["images"], "points": sweep["points"]})
    missing = [k for k in keys or () if k not in found]
    if missing:
        raise SettingError(
            f"no curve {', '.join(missing)} in {', '.join(map(str, paths))}; they hold {', '.join(found)}",
            "curves",
        )
    for key in keys or found:
        _, label, c = found[key]
        results["curves"][label] = c
    return results
