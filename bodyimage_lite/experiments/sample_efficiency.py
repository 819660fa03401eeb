"""How much babbling: mask match against the number of training samples, at 4 and 6 motor dimensions.

Lesson 01 showed why a model-free estimate of Var(s_i | m) needs more samples as the motor space
grows: k nearest neighbours lie further apart. This experiment asks what the network does instead.
Every run trains the same network for the same number of optimiser steps on the first ``n``
samples of one data set, so the runs differ only in how long the robot babbled; it is then
scored on the test set of its dimension (seed 1), T from its own training states as always.

Beside each network, lesson 01's estimate on the same samples (:func:`knn_scores`): for each test
posture, the per-pixel variance of the images of its k nearest training postures, thresholded by
the paper's GMM rule fitted to the same estimate at 100 training states.

4 motor dimensions: the paper's arm (``paper`` scenario); 6: the arm and the head (``head``).
Results go to ``OUT/babbling.json``, ``OUT/babbling.md`` and ``OUT/sample_efficiency.png``; a row
already done is not redone, so an interrupted experiment continues where it stopped.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bodyimage_lite.config import EXPERIMENTS_PROFILE, TEST_SEED, TRAIN_SEED, SettingError, ThresholdConfig
from bodyimage_lite.dataset import parse_size
from bodyimage_lite.experiments.sweep import DataSpec, RunSpec, run_sweep, seed_cell, seed_summary
from bodyimage_lite.figures import sample_efficiency_figure, save_figure
from bodyimage_lite.formatting import mean_std
from bodyimage_lite.masks import body_mask
from bodyimage_lite.metrics import mask_match, summarise
from bodyimage_lite.runs import PRETRAINED, read_json, write_json, write_text
from bodyimage_lite.subsets import random_subset
from bodyimage_lite.threshold import ThresholdError, fit_threshold, threshold_states
from bodyimage_lite.variance import knn_conditional_variance

SCENARIO_OF_DIMENSION = {4: "paper", 6: "head"}
# The shipped experiment's settings (data/pretrained/babbling/): 30x40 images train about 3.4x faster
# than the paper's 60x80, which pays for 5000 steps a run, enough that the small sets are sample-limited.
SIZES = (250, 1000, 4000, 16000)
ITERATIONS = 5000
SIZE = "30x40"
ESTIMATES = ("network", "knn", "knn_truth_t")  # the network; kNN with the paper's rule; kNN, T from truth
SHIPPED = PRETRAINED / "babbling" / "babbling.json"
PAPER_SIZE = "60x80"  # data sets of the paper's size keep their plain names; results without a size are of it


def _knn_variance_at(train_ds, k: int, motor) -> np.ndarray:
    """Lesson 01's Var(s_i | m) at motor states (Q, d) rad from their k nearest training samples."""
    return knn_conditional_variance(
        train_ds.motor, train_ds.images, k, ranges=train_ds.arm.joint_ranges, at=motor
    )


def knn_scores(train_ds, test_ds, k: int = 10, cfg: ThresholdConfig = ThresholdConfig()) -> dict:
    """Lesson 01's model-free body mask, scored like the network's.

    Var(s_i | m) at each test posture: the variance of each pixel component over the images of
    its ``k`` nearest training postures (``variance.knn_conditional_variance``). T: the paper's
    rule (``threshold.fit_threshold``) on the same estimate at ``cfg.n_states`` training states.
    Returns {"threshold", "method", "mask_match": {mean, std, n}} or {"failed": why}.
    """
    try:
        states = threshold_states(train_ds.motor, cfg.n_states, cfg.seed)
        choice = fit_threshold(_knn_variance_at(train_ds, k, states), cfg)
    except ThresholdError as e:
        return {"failed": str(e)}
    pred = body_mask(_knn_variance_at(train_ds, k, test_ds.motor), choice.threshold)
    return {
        "threshold": choice.threshold,
        "method": choice.method,
        "mask_match": summarise(mask_match(pred, test_ds.true_mask())),
    }


def knn_scores_truth_t(train_ds, test_ds, k: int = 10, n_fit: int = 300, seed: int = 0) -> dict:
    """Lesson 01's estimate at its best: T chosen on the ground truth of ``n_fit`` *training* samples.

    The paper's rule finds no body mode in the kNN estimate of these images (its "body" pixels
    vary too), so this gives the estimate the one thing the network never gets: the true masks
    of training samples, to pick the T (of 25, log-spaced 1e-4 .. 0.1) with the best mean mask
    match there. The test set is only scored. Returns {"threshold", "mask_match": {mean, std, n}}.
    """
    ranges = train_ds.arm.joint_ranges
    fit = random_subset(len(train_ds), n_fit, seed)
    var = knn_conditional_variance(train_ds.motor, train_ds.images, k, query=fit, ranges=ranges)
    truth = train_ds.true_mask()[fit]
    grid = np.geomspace(1e-4, 0.1, 25)
    best = float(grid[np.argmax([mask_match(body_mask(var, t), truth).mean() for t in grid])])
    var_test = _knn_variance_at(train_ds, k, test_ds.motor)
    return {
        "threshold": best,
        "mask_match": summarise(mask_match(body_mask(var_test, best), test_ds.true_mask())),
    }


def babbling_sweep(
    out,
    sizes,
    dims,
    iterations: int,
    seeds: int,
    n_test: int,
    data_dir,
    device: str | None = None,
    size: str = SIZE,
) -> list[RunSpec]:
    """The experiment's network runs: (dimension, samples) x training seeds, each in
    ``OUT/<d>d_n<n>/seed<s>``, trained on the first n samples of the largest training set.
    ``size``: the images' "HxW" (the data sets' names carry it unless it is the paper's 60x80)."""
    specs = []
    tag = "" if size == PAPER_SIZE else f"_{size}"
    for d in dims:
        scenario = SCENARIO_OF_DIMENSION[d]
        train, test = (
            DataSpec(
                str(Path(data_dir).resolve() / f"{scenario}_{split}_n{n}{tag}.npz"),
                n,
                seed,
                {"scenario": scenario, "size": size},
            )
            for split, n, seed in (("train", sizes[-1], TRAIN_SEED), ("test", n_test, TEST_SEED))
        )
        settings = {"profile": EXPERIMENTS_PROFILE, "iterations": iterations, "checkpoint_every": 500}
        if device:
            settings["device"] = device
        for n in sizes:
            for seed in range(seeds):
                folder = Path(out).resolve() / f"{d}d_n{n}" / f"seed{seed}"
                specs.append(RunSpec(f"{d}d_n{n}", seed, str(folder), train, test, settings, n_use=n))
    return specs


def _network_cell(runs: list[dict], seeds: int) -> dict:
    """A row's network scores: one seed's as they are; several seeds': the mean over seeds, and
    their summary under ``seeds`` (``experiments.sweep.seed_summary``)."""
    ok = [r for r in runs if "threshold" in r]
    if not ok:
        why = next((r.get("no_body_mode") or r.get("error") for r in runs), "no run finished")
        return {"failed": why}
    if seeds == 1:
        return {"threshold": ok[0]["threshold"], **ok[0]["kit"]}
    mm = seed_summary([r["kit"]["mask_match"]["mean"] for r in ok], seeds)
    return {
        "threshold": float(np.mean([r["threshold"] for r in ok])),
        "mask_match": {"mean": mm["mean"], "std": mm["spread"], "n": mm["n"]},
        "seeds": mm,
    }


def run_sample_efficiency(
    out="runs/babbling",
    sizes=SIZES,
    dims=(4, 6),
    iterations: int = ITERATIONS,
    k: int = 10,
    n_test: int = 2000,
    data_dir="data/babbling",
    workers=None,
    progress: bool = True,
    seeds: int = 1,
    engine: str = "local",
    address=None,
    threads: int = 1,
    device: str | None = None,
    size: str = SIZE,
) -> dict:
    """Train and score one network per (dimension, number of samples, seed), and the kNN estimate
    beside it. The networks are one sweep (``experiments.sweep``; ``engine``, ``address``,
    ``workers`` as there); this measures, it chooses nothing, so the runs are scored on the test set.

    ``iterations``: optimiser steps per run (batch 32, the quick profile's LR peak and schedule
    shapes), the same for every n. ``size``: the images' "HxW" (default 30x40; the paper's is
    60x80; the network adapts to it). Writes and returns the results (see the module docstring).
    """
    sizes = sorted(int(n) for n in sizes)
    if k < 2:  # a kNN variance needs two neighbours (variance.knn)
        raise SettingError(f"k must be at least 2 neighbours; got {k}", "k")
    if seeds < 1:
        raise SettingError(f"seeds must be at least 1; got {seeds}", "seeds")
    if n_test < 1:
        raise SettingError(f"n_test must be at least 1 sample; got {n_test}", "n_test")
    if not sizes or sizes[0] < k:
        raise SettingError(f"sizes must be numbers of samples of at least k = {k}; got {sizes}", "sizes")
    unknown = sorted(set(dims) - set(SCENARIO_OF_DIMENSION))
    if unknown:
        raise SettingError(f"dims must be among {sorted(SCENARIO_OF_DIMENSION)}; got {unknown}", "dims")
    out = Path(out)
    size = "x".join(map(str, parse_size(size)))
    results = read_json(out / "babbling.json") or {"iterations": iterations, "k": k, "size": size, "rows": {}}
    held = (results["iterations"], results["k"], results.get("size", PAPER_SIZE))
    if held != (iterations, k, size):
        raise SettingError(
            f"{out} holds runs of {held[0]} iterations, k = {held[1]} and {held[2]} images, not "
            f"{iterations}, {k} and {size}; use another output folder",
            "out",
        )
    results["seeds"] = seeds
    specs = babbling_sweep(out, sizes, dims, iterations, seeds, n_test, data_dir, device, size)
    runs = run_sweep(
        specs, engine=engine, workers=workers, address=address, progress=progress, threads=threads
    )
    by_row: dict = {}
    for spec, r in zip(specs, runs):
        by_row.setdefault(spec.name, (spec, []))[1].append(r)
    for key, (spec, row_runs) in by_row.items():
        row = results["rows"].get(key, {"dims": int(key.split("d_")[0]), "n": spec.n_use})
        row["network"] = _network_cell(row_runs, seeds)
        row["minutes"] = max(r.get("minutes", 0) for r in row_runs)
        if "knn" not in row or "knn_truth_t" not in row:
            ds, test_ds = spec.train.ensure(workers).subset(spec.n_use), spec.score_on.ensure(workers)
            row["knn"] = knn_scores(ds, test_ds, k)
            row["knn_truth_t"] = knn_scores_truth_t(ds, test_ds, k)
        results["rows"][key] = row
    for d in dims:
        # the score of predicting no body anywhere: the test images without the arm (IoU 1 each)
        test_ds = next(s.score_on for s in specs if s.name.startswith(f"{d}d_")).ensure(workers)
        results.setdefault("empty_mask", {})[str(d)] = float(np.mean(~test_ds.true_mask().any((1, 2))))
    write_json(out / "babbling.json", results)
    write_text(out / "babbling.md", babbling_table(results))

    save_figure(sample_efficiency_figure(curves(results), results), out / "sample_efficiency.png")
    return results


def load_results(path=None) -> dict:
    """The results of :func:`run_sample_efficiency` (default: the shipped ones)."""
    path = Path(path) if path else SHIPPED
    results = read_json(path)
    if results is None:
        raise FileNotFoundError(f"no sample-efficiency results at {path}; run `bodyimage babbling`")
    return results


def curves(results: dict) -> dict:
    """{dims: {"n": (R,), "network": (R,), "knn": (R,), "knn_truth_t": (R,)}} mean mask match in
    [0, 1], NaN where a run found no body mode (or was not scored that way), rows sorted by n."""
    out: dict = {}
    for row in sorted(results["rows"].values(), key=lambda r: (r["dims"], r["n"])):
        c = out.setdefault(row["dims"], {"n": [], **{what: [] for what in ESTIMATES}})
        c["n"].append(row["n"])
        for what in ESTIMATES:
            r = row.get(what, {})
            c[what].append(r["mask_match"]["mean"] if "mask_match" in r else np.nan)
    return {d: {k: np.asarray(v, np.float64) for k, v in c.items()} for d, c in out.items()}


def samples_to_reach(n, match, target: float) -> float | None:
    """The fewest babbled samples at which a curve reaches ``target`` (lesson 08, Exercise 8.2).

    ``n`` (R,) numbers of samples, increasing; ``match`` (R,) mask matches, NaN (a run with no body
    mode) counting as 0, as :func:`figures.sample_efficiency_figure` draws it. The first point at or
    above ``target``, interpolated linearly in log2(n) from the point before it; ``n[0]`` when the
    first point already reaches it; None when no point does.
    """
    n = np.asarray(n, np.float64)
    m = np.nan_to_num(np.asarray(match, np.float64), nan=0.0)
    hit = np.flatnonzero(m >= target)
    if not hit.size:
        return None
    i = int(hit[0])
    if i == 0:
        return float(n[0])
    f = (target - m[i - 1]) / (m[i] - m[i - 1])
    return float(2 ** (np.log2(n[i - 1]) + f * (np.log2(n[i]) - np.log2(n[i - 1]))))


def babbling_table(results: dict) -> str:
    """A markdown table of the results: one row per (dimension, samples)."""

    def cell(r: dict | None) -> str:
        if r is None:
            return "not scored"
        if "failed" in r:
            return "no body mode"
        t = f" (T = {r['threshold']:.3g})" if "threshold" in r else ""
        if "seeds" in r:  # several training seeds: the spread over seeds
            return f"{seed_cell(r['seeds'])}{t}"
        return f"{mean_std(r['mask_match'])}{t}"

    lines = [
        f"Each network: {results['iterations']} iterations of 32 on the first n samples (seed 0), "
        f"images of {results.get('size', PAPER_SIZE)}; kNN: "
        f"k = {results['k']}; test sets of seed 1. Mask match, kit protocol"
        + (
            f"; networks: mean ± spread over {results['seeds']} training seeds (n)."
            if results.get("seeds", 1) > 1
            else " (± the spread over the test samples)."
        ),
        "",
        "| motor dims | samples | network (T: paper's rule) | kNN estimate (T: paper's rule) "
        "| kNN estimate (T from training truth) | train min |",
        "|---|---|---|---|---|---|",
    ]
    for r in sorted(results["rows"].values(), key=lambda r: (r["dims"], r["n"])):
        cells = " | ".join(cell(r.get(what)) for what in ESTIMATES)
        lines.append(f"| {r['dims']} | {r['n']} | {cells} | {r.get('minutes', 0):.1f} |")
    return "\n".join(lines) + "\n"
