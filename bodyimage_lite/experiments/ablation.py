"""The ablation: each of the kit's deviations from the authors' pipeline switched alone.

Every variant trains the same network on the same budget (the quick profile's settings with a
given number of iterations) and is evaluated on a test set made the same way as its training
set; the default is trained with two seeds so that a reader sees what is noise. The threshold
variants need no training: they are read off the default run's evaluation. Results go to
``OUT/ablation.json`` and ``OUT/ablation.md``; a variant already evaluated is not redone, so an
interrupted ablation continues where it stopped.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from bodyimage_lite.config import PAPER_THRESHOLD, TEST_SEED, TRAIN_SEED, profile
from bodyimage_lite.dataset import ensure_dataset
from bodyimage_lite.evaluation import evaluate
from bodyimage_lite.runs import read_json, write_json, write_text
from bodyimage_lite.threshold import ThresholdError
from bodyimage_lite.training import train_or_resume


@dataclass(frozen=True)
class Variant:
    """One row: what differs from the kit's default (data options, training overrides)."""

    name: str
    what: str
    data: dict = field(default_factory=dict)  # generate_dataset options: pipeline, backgrounds
    train: dict = field(default_factory=dict)  # TrainConfig overrides: seed, init, precision


VARIANTS = (
    Variant("default", "the kit's choices (area-averaged data, PyTorch init, mixed backgrounds, bf16)"),
    Variant("default, seed 1", "the same, another training seed: the run-to-run spread", train={"seed": 1}),
    Variant(
        "nearest downsampling",
        "the authors' nearest-neighbour resize, composite at 60x80",
        data={"pipeline": "paper"},
    ),
    Variant("Glorot init", "the authors' Glorot-uniform weights and zero biases", train={"init": "glorot"}),
    Variant("photos only", "backgrounds: package photographs only", data={"backgrounds": "photos"}),
    Variant("rooms only", "backgrounds: procedural rooms only", data={"backgrounds": "rooms"}),
    Variant("fp32", "full precision instead of bf16 autocast", train={"precision": "fp32"}),
)


def _data_sets(data_dir: Path, options: dict, n_train: int, n_test: int, workers):
    """The (train, test) pair for these data options, generated once into ``data_dir``."""
    tag = "_".join(f"{k}-{v}" for k, v in sorted(options.items())) or "default"
    return [
        ensure_dataset(Path(data_dir) / f"{split}_{tag}_n{n}.npz", n, seed, workers=workers, **options)
        for split, n, seed in (("train", n_train, TRAIN_SEED), ("test", n_test, TEST_SEED))
    ]


def run_ablation(
    out="runs/ablation",
    iterations: int = 3000,
    data_dir="data/ablation",
    n_train: int = 8000,
    n_test: int = 2000,
    workers=None,
    only=None,
) -> dict:
    """Train and evaluate every variant (or those named in ``only``); write and return the table.

    ``iterations``: the training budget per variant (batch 32, the quick profile's LR peak and
    schedule shapes). The default variant's data are the kit's own ``data/pepper_*.npz`` when
    they are the standard sets, else they are generated into ``data_dir`` like the others.
    """
    out = Path(out)
    results = read_json(out / "ablation.json") or {"iterations": iterations, "rows": {}}
    if results["iterations"] != iterations:
        raise ValueError(f"{out} holds an ablation at {results['iterations']} iterations; use another folder")
    for v in VARIANTS:
        if (only and v.name not in only) or v.name in results["rows"]:
            continue
        print(f"--- {v.name}: {v.what}")
        train_ds, test_ds = _data_sets(data_dir, v.data, n_train, n_test, workers)
        run = out / v.name.replace(" ", "_").replace(",", "")
        cfg = profile("quick", iterations=iterations, checkpoint_every=500, **v.train)
        train_or_resume(train_ds, run, cfg)
        try:
            m = evaluate(run, test_ds, train_ds, figures=False)
        except ThresholdError as e:  # an honest row: this budget found no body mode for this variant
            results["rows"][v.name] = {"what": v.what, "failed": str(e)}
            write_json(out / "ablation.json", results)
            continue
        results["rows"][v.name] = {
            "what": v.what,
            "threshold": m["threshold"],
            "kit": m["protocols"]["kit"],
            "authors": m["protocols"]["authors"],
            "by_method": {
                k: {"threshold": d["threshold"]["threshold"], "mask_match": d["mask_match"]}
                for k, d in m["by_method"].items()
            },
            "at_paper_threshold": m["at_paper_threshold"]["kit"],
            "minutes": read_json(run / "config.json").get("timing", {}).get("seconds_this_session", 0) / 60,
        }
        write_json(out / "ablation.json", results)
    write_text(out / "ablation.md", ablation_table(results))
    return results


def _pct(s: dict) -> str:
    return f"{100 * s['mean']:.1f} ± {100 * s['std']:.1f} %"


def ablation_table(results: dict) -> str:
    """The markdown table of :func:`run_ablation`'s results, threshold rows from the default run."""
    rows = results["rows"]
    lines = [
        f"Each variant: {results['iterations']} iterations of 32 ({results['iterations'] * 32 // 1000} k images), "
        "the quick profile's LR peak and schedule shapes; test set of seed 1, made like its training set.",
        "",
        "| variant | what changes | T | mask match (kit) | appearance (kit) | mask match (authors) | train min |",
        "|---|---|---|---|---|---|---|",
    ]
    order = [v.name for v in VARIANTS if v.name in rows] + [
        n for n in rows if n not in {v.name for v in VARIANTS}
    ]
    for name, r in ((n, rows[n]) for n in order):
        if "failed" in r:
            lines.append(f"| {name} | {r['what']} | no body mode found at this budget | | | | |")
            continue
        lines.append(
            f"| {name} | {r['what']} | {r['threshold']:.3f} | {_pct(r['kit']['mask_match'])} | "
            f"{_pct(r['kit']['appearance_match'])} | {_pct(r['authors']['mask_match'])} | {r['minutes']:.1f} |"
        )
    if "failed" not in rows.get("default", {"failed": ""}):
        d = rows["default"]
        for method, b in d["by_method"].items():
            lines.append(
                f"| threshold `{method}` | default run | {b['threshold']:.3f} | {_pct(b['mask_match'])} | | | |"
            )
        t = PAPER_THRESHOLD
        lines.append(
            f"| threshold {t} | default run, the paper's fixed T | {t} | {_pct(d['at_paper_threshold']['mask_match'])} "
            f"| {_pct(d['at_paper_threshold']['appearance_match'])} | | |"
        )
    return "\n".join(lines) + "\n"
