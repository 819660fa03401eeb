"""The ablation: each of the kit's deviations from the authors' pipeline switched alone.

Every variant trains the same network on the same budget (the quick profile's settings with a
given number of iterations), with ``seeds`` training seeds, and is scored on a validation set
(seed 2) made the same way as its training set: the variants are compared, so the test set is
left alone. The threshold variants need no training: they are read off the default runs. The runs
are one sweep (``experiments.sweep``: on this machine or on a Ray cluster); results go to
``OUT/ablation.json`` and ``OUT/ablation.md``, each row the mean and spread over its seeds. A run
already done is not redone, so an interrupted ablation continues where it stopped.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from bodyimage_lite.config import (
    EXPERIMENTS_PROFILE,
    PAPER_THRESHOLD,
    TRAIN_SEED,
    VALIDATION_SEED,
    SettingError,
)
from bodyimage_lite.experiments.sweep import DataSpec, RunSpec, run_sweep, seed_cell, seed_summary
from bodyimage_lite.runs import write_json, write_text


@dataclass(frozen=True)
class Variant:
    """One row: what differs from the kit's default (data options, training overrides)."""

    name: str
    what: str
    data: dict = field(default_factory=dict)  # generate_dataset options: pipeline, backgrounds
    train: dict = field(default_factory=dict)  # TrainConfig overrides: init, precision


VARIANTS = (
    Variant(
        "default",
        "the kit's choices (area-averaged data, PyTorch init, mixed backgrounds, precision auto: bf16 "
        "where the CPU has it)",
    ),
    Variant(
        "nearest downsampling",
        "the authors' nearest-neighbour resize, composite at 60x80",
        data={"pipeline": "paper"},
    ),
    Variant("Glorot init", "the authors' Glorot-uniform weights and zero biases", train={"init": "glorot"}),
    Variant("photos only", "backgrounds: package photographs only", data={"backgrounds": "photos"}),
    Variant("rooms only", "backgrounds: procedural rooms only", data={"backgrounds": "rooms"}),
    Variant(
        "fp32",
        "full precision always (on a CPU without bf16, the default is fp32 too)",
        train={"precision": "fp32"},
    ),
)


def _data(data_dir: Path, options: dict, n_train: int, n_val: int) -> tuple[DataSpec, DataSpec]:
    """The (train, validation) data sets of these data options, made once into ``data_dir``."""
    tag = "_".join(f"{k}-{v}" for k, v in sorted(options.items())) or "default"
    return tuple(
        DataSpec(str(Path(data_dir).resolve() / f"{split}_{tag}_n{n}.npz"), n, seed, dict(options))
        for split, n, seed in (("train", n_train, TRAIN_SEED), ("val", n_val, VALIDATION_SEED))
    )


def ablation_sweep(
    out, iterations: int, seeds: int, data_dir, n_train: int, n_val: int, only=None, device: str | None = None
):
    """The ablation's runs: every variant (or those in ``only``) x training seeds 0 .. seeds-1,
    each in ``OUT/<variant>/seed<s>``."""
    names = [v.name for v in VARIANTS]
    unknown = sorted(set(only or ()) - set(names))
    if unknown:
        raise SettingError(f"unknown variant(s) {unknown}; the variants are: {', '.join(names)}", "only")
    if seeds < 1:
        raise SettingError(f"seeds must be at least 1; got {seeds}", "seeds")
    for setting, n in (("n_train", n_train), ("n_val", n_val)):
        if int(n) < 1:
            raise SettingError(f"{setting} must be at least 1 sample; got {n}", setting)
    out = Path(out).resolve()
    specs = []
    for v in VARIANTS:
        if only and v.name not in only:
            continue
        train, val = _data(data_dir, v.data, n_train, n_val)
        settings = {
            "profile": EXPERIMENTS_PROFILE,
            "iterations": iterations,
            "checkpoint_every": 500,
            **v.train,
        }
        if device:
            settings["device"] = device
        for seed in range(seeds):
            folder = out / v.name.replace(" ", "_").replace(",", "") / f"seed{seed}"
            specs.append(RunSpec(v.name, seed, str(folder), train, val, settings))
    return specs


def run_ablation(
    out="runs/ablation",
    iterations: int = 3000,
    seeds: int = 1,
    engine: str = "local",
    address=None,
    workers=None,
    data_dir="data/ablation",
    n_train: int = 8000,
    n_val: int = 2000,
    only=None,
    progress: bool = True,
    threads: int = 1,
    device: str | None = None,
) -> dict:
    """Train and score every variant with ``seeds`` seeds (a sweep on ``engine``); write and return
    the table's data: ``{"iterations", "seeds", "rows": {variant: {"what", "runs", ...summaries}}}``.

    ``iterations``: the training budget per run (batch 32, the quick profile's LR peak and
    schedule shapes). ``engine``, ``address``, ``workers``, ``threads``: as
    :func:`experiments.sweep.run_sweep`; ``device``: every run's (``cuda``: a Ray task asks for a GPU).
    """
    specs = ablation_sweep(out, iterations, seeds, data_dir, n_train, n_val, only, device)
    runs = run_sweep(
        specs, engine=engine, workers=workers, address=address, progress=progress, threads=threads
    )
    what = {v.name: v.what for v in VARIANTS}
    rows: dict = {}
    for spec, r in zip(specs, runs):
        rows.setdefault(spec.name, {"what": what[spec.name], "runs": []})["runs"].append(r)
    for row in rows.values():
        row.update(_summaries(row["runs"], seeds))
    results = {"iterations": iterations, "seeds": seeds, "n_val": n_val, "rows": rows}
    out = Path(out)
    write_json(out / "ablation.json", results)
    write_text(out / "ablation.md", ablation_table(results))
    return results


def _summaries(runs: list[dict], asked: int) -> dict:
    """A row's scores over its seeds: runs that failed or found no body mode count as missing."""
    ok = [r for r in runs if "threshold" in r]

    def over(get):
        return seed_summary([get(r) for r in ok], asked)

    return {
        "threshold": over(lambda r: r["threshold"]),
        "mask_match": over(lambda r: r["kit"]["mask_match"]["mean"]),
        "appearance_match": over(lambda r: r["kit"]["appearance_match"]["mean"]),
        "authors_mask_match": over(lambda r: r["authors"]["mask_match"]["mean"]),
        "paper_t_mask_match": over(lambda r: r["at_paper_threshold"]["mask_match"]["mean"]),
        "paper_t_appearance_match": over(lambda r: r["at_paper_threshold"]["appearance_match"]["mean"]),
        "by_method": {
            m: {
                "threshold": over(lambda r, m=m: r["by_method"][m]["threshold"]),
                "mask_match": over(lambda r, m=m: r["by_method"][m]["mask_match"]["mean"]),
            }
            for m in (ok[0]["by_method"] if ok else {})
        },
        "no_body_mode": sum("no_body_mode" in r for r in runs),
        "errors": [f"seed {r['seed']}: {r['error']}" for r in runs if "error" in r],
        "minutes": max((r.get("minutes", 0) for r in runs), default=0),
        "precision": "/".join(sorted({r["machine"]["precision"] for r in runs if "machine" in r})) or "?",
    }


def _images(n: int) -> str:
    return f"{n // 1000} k images" if n >= 10_000 else f"{n:,} images"


def ablation_table(results: dict) -> str:
    """The markdown table of :func:`run_ablation`'s results, threshold rows from the default runs.

    Each score: the mean over seeds of the validation set's mean, ± the sample standard deviation
    over seeds, and n (the seeds in; "n = 2 of 3" when a row is short: no body mode, or failed).
    """
    rows, seeds = results["rows"], results["seeds"]
    lines = [
        f"Each run: {results['iterations']} iterations of 32 ({_images(results['iterations'] * 32)}), "
        f"the quick profile's LR peak and schedule shapes; {seeds} training seed(s) a variant; scored on "
        f"a validation set ({results['n_val']} samples, seed {VALIDATION_SEED}) made like its training set. "
        "Each cell: mean over seeds ± their standard deviation (n seeds).",
        "",
        "| variant | what changes | precision | T | mask match (kit) | appearance (kit) | mask match (authors) "
        "| no body mode |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        lines.append(
            f"| {name} | {r['what']} | {r['precision']} | {seed_cell(r['threshold'], percent=False)} "
            f"| {seed_cell(r['mask_match'])} | {seed_cell(r['appearance_match'])} "
            f"| {seed_cell(r['authors_mask_match'])} | {r['no_body_mode']} of {seeds} |"
        )
    d = rows.get("default")
    if d and d["mask_match"]["n"]:
        for method, b in d["by_method"].items():
            lines.append(
                f"| threshold `{method}` | default runs | | {seed_cell(b['threshold'], percent=False)} "
                f"| {seed_cell(b['mask_match'])} | | | |"
            )
        lines.append(
            f"| threshold {PAPER_THRESHOLD} | default runs, the paper's fixed T | | {PAPER_THRESHOLD} "
            f"| {seed_cell(d['paper_t_mask_match'])} | {seed_cell(d['paper_t_appearance_match'])} | | |"
        )
    # the cost, outside the table: it is the one thing two engines (or machines) do not share
    longest = max((r["minutes"] for r in rows.values()), default=0)
    lines += [
        "",
        f"Training: at most {longest:.1f} min a run (its last sitting; each run's result.json has its own).",
    ]
    errors = [f"- {name}, {e}" for name, r in rows.items() for e in r["errors"]]
    if errors:
        lines += [
            "",
            "Runs that failed (each run's `run.log` says why; run the ablation again to retry):",
            *errors,
        ]
    return "\n".join(lines) + "\n"
