"""The ``bodyimage`` command: all of the kit's argument parsing, and nothing else.

Each sub-command calls one library function. Library errors speak in parameter names; here
they are printed without a traceback, with the matching flag added (exit code 2). Ctrl-C
prints a message and exits with 130 (training has saved its checkpoint by then).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

import numpy as np

from bodyimage_lite.backgrounds import SOURCES, background_samples
from bodyimage_lite.config import (
    EXPERIMENTS_PROFILE,
    N_TEST,
    N_TRAIN,
    N_VALIDATION,
    PROFILES,
    TRAIN_SEED,
    VALIDATION_SEED,
    SettingError,
    ThresholdConfig,
    TrainConfig,
    profile,
)
from bodyimage_lite.dataset import (
    PIPELINES,
    DatasetError,
    drawn_backgrounds,
    ensure_dataset,
    generate_dataset,
    load_dataset,
    parse_size,
)
from bodyimage_lite.evaluation import evaluate
from bodyimage_lite.experiments.ablation import run_ablation
from bodyimage_lite.experiments.ceiling import run_ceiling
from bodyimage_lite.experiments.comparison import comparison_table, run_comparison
from bodyimage_lite.experiments.decomposition import run_decomposition
from bodyimage_lite.experiments.error_branch import DEAD_RULE, watch_error_branch
from bodyimage_lite.experiments.sample_efficiency import (
    ITERATIONS,
    SCENARIO_OF_DIMENSION,
    SIZE,
    SIZES,
    run_sample_efficiency,
)
from bodyimage_lite.experiments.sweep import ENGINES, check_engine
from bodyimage_lite.experiments.time_to_quality import SCHEDULES, combine_curves, run_time_to_quality
from bodyimage_lite.figures import (
    background_stats_figure,
    dataset_figure,
    save_figure,
    time_to_quality_figure,
)
from bodyimage_lite.formatting import percent
from bodyimage_lite.inference import predict, predict_file
from bodyimage_lite.meshes import setup_pepper
from bodyimage_lite.metrics import PROTOCOLS
from bodyimage_lite.render_check import check_renders, summary
from bodyimage_lite.report import reproduce, results_table
from bodyimage_lite.runs import (
    MODEL_FILE,
    ModelFileError,
    is_finished,
    model_path,
    open_model,
    run_settings_changed,
    stored_threshold,
)
from bodyimage_lite.scenarios import SCENARIOS
from bodyimage_lite.simulator import PepperSetupError
from bodyimage_lite.threshold import METHODS, ThresholdError, component_fits, threshold_states
from bodyimage_lite.training import run_training, train_or_resume


def _cmd_setup_pepper(args) -> None:
    setup_pepper(accept_license=args.accept_license, install_python=args.install_python)


def _cmd_gmm_components(args) -> None:
    model = open_model(args.model, need_threshold=False).model  # its own T is not used here
    _, errors = predict(model, threshold_states(load_dataset(args.data).motor))
    print(
        f"GMMs on the predicted errors of 100 training motor states ({errors.size:,} values, a "
        f"{min(errors.size, ThresholdConfig().max_values):,}-value subset; 5 starts, seed 0); T stays the "
        "2-component rule's:"
    )
    for f in component_fits(errors, args.k):
        cross = "none" if f["lowest_crossing"] is None else f"{f['lowest_crossing']:.3f}"
        means = ", ".join(f"{m:.3f}" for m in f["means"])
        weights = ", ".join(f"{w:.2f}" for w in f["weights"])
        print(
            f"  k = {f['k']}: means {means}; weights {weights}; BIC {f['bic']:.4g}; lowest crossing {cross}"
        )


def _cmd_ceiling(args) -> None:
    t = stored_threshold(model_path(args.model), required=False)[0] if args.model else None  # mark only
    r = run_ceiling(args.out, args.postures, args.k, args.backgrounds, args.pipeline, args.seed, t)
    print(
        f"the data's ceiling ({args.postures} postures, {args.k} backgrounds each; mean mask match of e* <= T):"
    )
    for protocol in ("kit", "authors"):
        cells = ", ".join(f"T = {k}: {percent(v)}" for k, v in r[protocol]["table"].items())
        print(f"  {protocol:7s} protocol: {cells}")
    print(
        f"  mean e* in the world {r['world_e_star_mean']:.3f}; wrote {Path(args.out) / 'ceiling.json'}, ceiling.png"
    )


def _cmd_decompose(args) -> None:
    run_decomposition(args.run, args.out, args.postures, args.k, args.seed)
    print((Path(args.out) / "decomposition.md").read_text())
    print(f"wrote {Path(args.out) / 'decomposition.json'}, decomposition.md, decomposition.png")


def _cmd_compare(args) -> None:
    result = run_comparison(args.evaluations[0], args.evaluations[1:], args.out)
    print(comparison_table(result))
    if args.out:
        print(f"wrote {Path(args.out) / 'comparison.json'}, comparison.md, comparison.png")


def _cmd_check_render(args) -> None:
    checks = check_renders()
    print(summary(checks))
    if not all(c.identical for c in checks):
        raise SystemExit(1)


def _cmd_generate(args) -> None:
    options = dict(backgrounds=args.backgrounds, pipeline=args.pipeline, scenario=args.scenario)
    if args.if_missing:
        # the file is kept when it is this set; one that holds another set is an error naming what it holds
        ds = ensure_dataset(args.out, args.n, args.seed, size=args.size, workers=args.workers, **options)
        print(f"using {ds.path} ({len(ds)} samples, seed {args.seed}: the set asked for)")
        return
    path = generate_dataset(
        args.out, n=args.n, seed=args.seed, size=parse_size(args.size), workers=args.workers, **options
    )
    print(
        f"wrote {path} ({args.n} samples, seed {args.seed}, backgrounds {args.backgrounds}, "
        f"{args.pipeline} pipeline, {args.scenario} scenario)"
    )


def _cmd_figure_data(args) -> None:
    ds = load_dataset(args.data)
    print(f"wrote {save_figure(dataset_figure(ds, drawn_backgrounds(ds, args.samples)), args.out)}")


def _cmd_figure_backgrounds(args) -> None:

    size = parse_size(args.size)
    frames = background_samples(args.backgrounds, args.n, size, args.seed)
    std = frames.std(0)
    print(
        f"{args.n} {args.backgrounds} backgrounds at {size[0]}x{size[1]}: per-component std "
        f"min {std.min():.3f}, median {np.median(std):.3f}"
    )
    print(f"wrote {save_figure(background_stats_figure(frames), args.out)}")


def _cmd_train(args) -> None:
    overrides = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig)}
    ds = load_dataset(args.data)
    ds = ds.subset(args.samples) if args.samples is not None else ds  # --samples 0 is refused, not "all"
    cfg = profile(args.profile, **overrides)
    if args.if_unfinished:
        _train_if_unfinished(ds, Path(args.out), cfg)
        return
    result = run_training(ds, args.out, cfg, resume=args.resume)
    print(f"wrote {result.model_file}")


def _train_if_unfinished(ds, out: Path, cfg) -> None:
    """``train --if-unfinished``: a finished run of these settings is kept, a stopped one continues from
    its checkpoint, else training starts (``training.train_or_resume``)."""
    if is_finished(out):
        changed = run_settings_changed(out, cfg)
        if changed:
            raise SettingError(
                f"{out} holds a finished run of other settings ({', '.join(changed)} differ); "
                "use another --out, or move that folder away to train again"
            )
        print(
            f"kept {out}: its model.pt is there, trained with these settings (move the folder away to train again)"
        )
        return
    print(f"training {out} (continuing from its checkpoint when it has one)")
    train_or_resume(ds, out, cfg)
    print(f"wrote {out / MODEL_FILE}")


def _cmd_error_branch(args) -> None:
    if args.every < 1 or args.until < args.every:
        raise SettingError(f"--every must be at least 1 and at most --until; got {args.every}, {args.until}")
    overrides = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig)}
    record = watch_error_branch(
        load_dataset(args.data), args.out, profile(args.profile, **overrides), args.until, args.every
    )
    dead = record["dead_from"]
    state = f"dead from iteration {dead:,} ({DEAD_RULE})" if dead else "alive"
    print(
        f"error branch {state} (probed {len(record['iteration'])} times); wrote {Path(args.out) / 'error_branch.json'}"
    )


def _cmd_evaluate(args) -> None:
    metrics = evaluate(
        args.run,
        load_dataset(args.test),
        load_dataset(args.train),
        out=args.out,
        method=args.threshold,
        protocol=args.protocol,
        require_body_mode=not args.allow_no_body_mode,
    )
    print(results_table(metrics))
    print(f"\nwrote {Path(args.out or Path(metrics['model']).parent) / 'metrics.json'} and figures/")


def _cmd_predict(args) -> None:
    arrays = predict_file(args.model, args.motor, args.out, batch_size=args.batch_size)
    t = float(arrays["threshold"])
    note = (
        "no threshold stored with this model (run `bodyimage evaluate`)" if t != t else f"T = {t:.4f}, mask"
    )
    print(f"wrote {args.out}: s_hat, e_hat {arrays['s_hat'].shape}; {note}")


def _cmd_reproduce(args) -> None:
    reproduce(args.profile, Path(args.data_dir), Path(args.runs_dir), args.n_train, args.n_test, args.workers)


def _cmd_ablate(args) -> None:
    results = run_ablation(
        args.out,
        args.iterations,
        args.seeds,
        data_dir=args.data_dir,
        n_train=args.n_train,
        n_val=args.n_val,
        only=args.only,
        **_sweep_kwargs(args),
    )
    print((Path(args.out) / "ablation.md").read_text())
    print(f"wrote {Path(args.out) / 'ablation.md'} ({len(results['rows'])} variants x {args.seeds} seed(s))")


def _sweep_arguments(p) -> None:
    """A sweep's engine flags (experiments.sweep.run_sweep)."""
    p.add_argument(
        "--engine",
        default="local",
        choices=ENGINES,
        help="local: a process pool on this machine (default); ray: Ray tasks (docs/experiments.md)",
    )
    p.add_argument(
        "--address", default=None, help="with --engine ray: a running cluster (auto, or HOST:PORT)"
    )
    p.add_argument(
        "--workers", type=int, default=None, help="runs at a time, one thread each (default: the cores)"
    )
    p.add_argument("--threads", type=int, default=1, help="CPU threads a run (a Ray task asks for as many)")
    p.add_argument(
        "--device",
        default=None,
        choices=["auto", "cpu", "cuda"],
        help="every run's (cuda: a Ray task asks for a GPU)",
    )


def _sweep_kwargs(args) -> dict:
    """The engine flags of :func:`_sweep_arguments` as the experiments' keyword arguments."""
    return {k: getattr(args, k) for k in ("engine", "address", "workers", "threads", "device")}


def _cmd_babbling(args) -> None:
    run_sample_efficiency(
        args.out,
        args.sizes,
        args.dims,
        args.iterations,
        args.k,
        args.n_test,
        args.data_dir,
        seeds=args.seeds,
        size=args.size,
        **_sweep_kwargs(args),
    )
    print((Path(args.out) / "babbling.md").read_text())
    print(f"wrote {Path(args.out) / 'babbling.md'} and {Path(args.out) / 'sample_efficiency.png'}")


def _cmd_time_to_quality(args) -> None:
    check_engine(args.engine, args.address)  # before the data sets are made
    # Either set is made when missing (the kit's sizes and seeds); one that exists is used as it is.
    for path, what, n, seed in (
        (args.data, "training", N_TRAIN, TRAIN_SEED),
        (args.val, "validation", N_VALIDATION, VALIDATION_SEED),
    ):
        if not Path(path).exists():
            print(f"{path} is missing: generating the {what} set ({n} samples, seed {seed})")
            ensure_dataset(path, n, seed, workers=args.workers)
    only = [s for s in SCHEDULES if s.key in args.only] if args.only else SCHEDULES
    run_time_to_quality(
        args.data, args.val, args.out, args.images, args.points, only, seeds=args.seeds, **_sweep_kwargs(args)
    )
    print(f"wrote {Path(args.out) / 'time_to_quality.json'} and {Path(args.out) / 'time_to_quality.png'}")


def _cmd_time_to_quality_figure(args) -> None:
    results = combine_curves(args.files, args.curves)
    save_figure(time_to_quality_figure(results), args.out)
    print(f"wrote {args.out} ({len(results['curves'])} curves)")


def _add_train_overrides(p) -> None:
    """One flag per TrainConfig field (``--batch-size 64``), None meaning "the profile's value"."""
    for f in dataclasses.fields(TrainConfig):
        flag = "--" + f.name.replace("_", "-")
        if f.type in ("bool", bool):
            p.add_argument(
                flag,
                type=lambda v: v.lower() in ("1", "true", "yes", "on"),
                default=None,
                metavar="BOOL",
                help="override the profile's value",
            )
        else:
            kind = {"int": int, "float": float, "str": str}.get(str(f.type), str)
            p.add_argument(flag, type=kind, default=None, help=f"override the profile's {f.name}")


BACKGROUNDS_HELP = " | ".join(SOURCES).replace("mixed", "mixed (default)", 1) + " | a folder of images"


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="bodyimage",
        description="Self-supervised body image acquisition (Laflaquiere & Hafner 2019) with a simulated Pepper.",
    )
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("setup-pepper", help="install Pepper's meshes after you accept SoftBank's licence")
    p.add_argument(
        "--accept-license",
        action="store_true",
        help="accept SoftBank's licence non-interactively (or set BODYIMAGE_ACCEPT_PEPPER_LICENSE=1)",
    )
    p.add_argument(
        "--install-python",
        action="store_true",
        help="if no Python 3.5-3.9 is found, let uv install one without asking (or BODYIMAGE_INSTALL_PYTHON=1)",
    )
    p.set_defaults(func=_cmd_setup_pepper)

    p = sub.add_parser(
        "gmm-components", help="what GMMs of 2, 3, 4 components make of a model's errors (lesson 04)"
    )
    p.add_argument("--model", default="pretrained", help="a run folder, a model.pt or 'pretrained'")
    p.add_argument("--data", default="data/pepper_train.npz", help="its training set (the motor states)")
    p.add_argument("--k", type=int, nargs="+", default=[2, 3, 4], help="numbers of components")
    p.set_defaults(func=_cmd_gmm_components)

    p = sub.add_parser("ceiling", help="the best mask match the data allow: e* from K backgrounds a posture")
    p.add_argument("--postures", type=int, default=100, help="random postures (default 100)")
    p.add_argument("--k", type=int, default=64, help="backgrounds composited with each posture (default 64)")
    p.add_argument("--backgrounds", default="mixed", help=BACKGROUNDS_HELP)
    p.add_argument("--pipeline", default="kit", choices=PIPELINES, help="kit (area average) or paper")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--model",
        default="pretrained",
        help="mark this run's T on the curve (default pretrained; '' for none)",
    )
    p.add_argument("--out", default="runs/ceiling", help="where ceiling.json and ceiling.png go")
    p.set_defaults(func=_cmd_ceiling)

    p = sub.add_parser(
        "decompose", help="which components a model gets wrong, and whether the data allowed better"
    )
    p.add_argument("--run", default="pretrained", help="run folder, model.pt, or `pretrained` (default)")
    p.add_argument("--postures", type=int, default=200, help="random postures (default 200)")
    p.add_argument("--k", type=int, default=64, help="backgrounds a posture for e* (default 64)")
    p.add_argument("--seed", type=int, default=2, help="posture seed (default 2, the validation seed)")
    p.add_argument("--out", default="runs/decomposition", help="where decomposition.json/.md/.png go")
    p.set_defaults(func=_cmd_decompose)

    p = sub.add_parser(
        "compare", help="candidates against a baseline, sample by sample, on one evaluation set"
    )
    p.add_argument(
        "evaluations",
        nargs="+",
        metavar="FOLDER",
        help="evaluation folders (`bodyimage evaluate ... --out FOLDER`): the baseline first, then the candidates",
    )
    p.add_argument("--out", help="where comparison.json/.md/.png go (default: print only)")
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser(
        "check-render", help="does this machine's pybullet draw the kit's reference pixels? (8 postures)"
    )
    p.set_defaults(func=_cmd_check_render)

    p = sub.add_parser("generate", help="synthesize a data set of motor states and composite images")
    p.add_argument(
        "--n", type=int, required=True, help="number of samples (the paper: 8000 train, 2000 test)"
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0; use another for a test set)")
    p.add_argument("--out", required=True, help="output .npz, e.g. data/pepper_train.npz")
    p.add_argument(
        "--if-missing",
        action="store_true",
        help="keep the file when it is this set (an error when it holds another), else make it",
    )
    p.add_argument("--backgrounds", default="mixed", help=BACKGROUNDS_HELP)
    p.add_argument("--size", default="60x80", help="output HEIGHTxWIDTH (default 60x80, as the paper)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument(
        "--pipeline",
        default="kit",
        choices=PIPELINES,
        help="kit (default): composite at 240x320, area-average; paper: the authors' nearest-neighbour resize",
    )
    p.add_argument(
        "--scenario",
        default="paper",
        choices=SCENARIOS,
        help="paper (default): the authors' scene; tool, distractor, lighting, head: see docs/scenarios.md",
    )
    p.set_defaults(func=_cmd_generate)

    p = sub.add_parser("figure-data", help="draw a figure like the paper's Fig. 3 from a data set")
    p.add_argument("--data", required=True, help="a data set .npz")
    p.add_argument("--out", default="data/figures/fig3_dataset.png", help="output image")
    p.add_argument("--samples", type=int, default=6, help="columns (default 6)")
    p.set_defaults(func=_cmd_figure_data)

    p = sub.add_parser("figure-backgrounds", help="mean and standard-deviation maps of a background source")
    p.add_argument("--backgrounds", default="mixed", help=BACKGROUNDS_HELP)
    p.add_argument("--n", type=int, default=2000, help="how many backgrounds (default 2000)")
    p.add_argument("--size", default="60x80")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="data/figures/backgrounds_stats.png")
    p.set_defaults(func=_cmd_figure_backgrounds)

    p = sub.add_parser("train", help="train the network on a data set into a run folder")
    p.add_argument(
        "--data", default="data/pepper_train.npz", help="training set (default data/pepper_train.npz)"
    )
    p.add_argument("--out", required=True, help="run folder, e.g. runs/quick")
    p.add_argument(
        "--profile",
        default="quick",
        choices=sorted(PROFILES),
        help="paper (50k x 100), quick (a class's CPU, default: 16 filters, 33k x 32), quick32 (the "
        "experiments' base: the paper's network, 11k x 32), lesson or ci (seconds)",
    )
    again = p.add_mutually_exclusive_group()
    again.add_argument(
        "--resume", action="store_true", help="continue a stopped run exactly where it stopped"
    )
    again.add_argument(
        "--if-unfinished",
        action="store_true",
        help="keep a finished run of these settings, continue a stopped one, else start (for scripts)",
    )
    p.add_argument(
        "--samples", type=int, default=None, help="train on the first N samples only (default all)"
    )
    _add_train_overrides(p)
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser(
        "error-branch", help="train a run, probing the error branch on the way (why it dies at a high LR)"
    )
    p.add_argument(
        "--data", default="data/pepper_train.npz", help="training set (default data/pepper_train.npz)"
    )
    p.add_argument("--out", default="runs/error_branch", help="run folder (default runs/error_branch)")
    p.add_argument(
        "--profile",
        default=EXPERIMENTS_PROFILE,
        choices=sorted(PROFILES),
        help=f"the run's profile (default {EXPERIMENTS_PROFILE}, the paper's network: the experiments' base)",
    )
    p.add_argument("--until", type=int, default=1500, help="stop after this iteration (default 1500)")
    p.add_argument("--every", type=int, default=50, help="probe every this many iterations (default 50)")
    _add_train_overrides(p)
    p.set_defaults(func=_cmd_error_branch)

    p = sub.add_parser("evaluate", help="threshold from training data, metrics and figures on a test set")
    p.add_argument("--run", default="pretrained", help="run folder, model.pt, or `pretrained` (default)")
    p.add_argument("--test", default="data/pepper_test.npz", help="test set (default data/pepper_test.npz)")
    p.add_argument("--train", default="data/pepper_train.npz", help="training set, for the threshold")
    p.add_argument(
        "--threshold",
        default="auto",
        choices=METHODS,
        help="auto (default): the paper's GMM when it finds a body mode, else gmm-log",
    )
    p.add_argument(
        "--protocol",
        default="kit",
        choices=PROTOCOLS,
        help="the headline's ground truth: kit (segmentation, default) or authors (their test_network.py)",
    )
    p.add_argument("--out", default=None, help="where metrics.json and figures go (default: the run folder)")
    p.add_argument(
        "--allow-no-body-mode",
        action="store_true",
        help="score a model whose errors show no body mode yet, at its mixture's crossing (flagged)",
    )
    p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser("predict", help="predicted images and errors for joint angles in a .npy file")
    p.add_argument("--model", default="pretrained", help="run folder, model.pt, or `pretrained` (default)")
    p.add_argument(
        "--motor",
        required=True,
        help=".npy of shape (N, n_joints): radians, in the model's joint order (the paper's four for pretrained)",
    )
    p.add_argument("--out", required=True, help="output .npz with s_hat, e_hat, mask and threshold")
    p.add_argument("--batch-size", type=int, default=500)
    p.set_defaults(func=_cmd_predict)

    p = sub.add_parser("reproduce", help="generate (if missing), train, evaluate, and write a report")
    p.add_argument("--profile", default="quick", choices=sorted(PROFILES))
    p.add_argument("--data-dir", default="data", help="where the data sets are (default data/)")
    p.add_argument("--runs-dir", default="runs", help="where the run goes (default runs/)")
    p.add_argument("--n-train", type=int, default=N_TRAIN)
    p.add_argument("--n-test", type=int, default=N_TEST)
    p.add_argument("--workers", type=int, default=None)
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("ablate", help="each deviation from the authors' pipeline switched alone, same budget")
    p.add_argument(
        "--out", default="runs/ablation", help="where runs and the table go (default runs/ablation)"
    )
    p.add_argument("--iterations", type=int, default=3000, help="training budget per run (batch 32)")
    p.add_argument("--seeds", type=int, default=1, help="training seeds a variant (default 1)")
    _sweep_arguments(p)
    p.add_argument("--data-dir", default="data/ablation", help="where the variants' data sets go")
    p.add_argument("--n-train", type=int, default=N_TRAIN)
    p.add_argument(
        "--n-val", type=int, default=2000, help="validation samples (seed 2) each run is scored on"
    )
    p.add_argument("--only", nargs="*", default=None, help="variant names to run (default: all)")
    p.set_defaults(func=_cmd_ablate)

    p = sub.add_parser(
        "babbling", help="mask match against the number of babbled samples, at 4 and 6 motor dims"
    )
    p.add_argument(
        "--out", default="runs/babbling", help="where runs, table and plot go (default runs/babbling)"
    )
    p.add_argument(
        "--sizes", type=int, nargs="+", default=list(SIZES), help=f"numbers of samples (default {SIZES})"
    )
    p.add_argument(
        "--dims",
        type=int,
        nargs="+",
        default=[4, 6],
        choices=sorted(SCENARIO_OF_DIMENSION),
        help="4: the arm; 6: arm and head",
    )
    p.add_argument(
        "--iterations",
        type=int,
        default=ITERATIONS,
        help=f"optimiser steps per run, the same for every size (default {ITERATIONS})",
    )
    p.add_argument("--k", type=int, default=10, help="neighbours of lesson 01's kNN estimate (default 10)")
    p.add_argument("--n-test", type=int, default=2000)
    p.add_argument(
        "--data-dir", default="data/babbling", help="where its data sets go (default data/babbling)"
    )
    p.add_argument("--seeds", type=int, default=1, help="training seeds a row (default 1)")
    p.add_argument(
        "--size",
        default=SIZE,
        help=f"image size HxW of its data sets (default {SIZE}, about 3.4x faster to train than the paper's 60x80)",
    )
    _sweep_arguments(p)
    p.set_defaults(func=_cmd_babbling)

    p = sub.add_parser(
        "time-to-quality", help="validation mask match against CPU minutes for a few schedules"
    )
    p.add_argument(
        "--data",
        default="data/pepper_train.npz",
        help="training set (default data/pepper_train.npz; made if missing)",
    )
    p.add_argument("--val", default="data/pepper_val.npz", help="validation set, seed 2 (made if missing)")
    p.add_argument("--out", default="runs/time_to_quality", help="where runs, curves and plot go")
    p.add_argument("--images", type=int, default=96_000, help="images per schedule (default 96,000)")
    p.add_argument("--points", type=int, default=4, help="evaluations along each run (default 4)")
    p.add_argument(
        "--only", nargs="*", choices=[s.key for s in SCHEDULES], help="schedules to run (default all)"
    )
    p.add_argument(
        "--seeds", type=int, nargs="+", default=[0], help="training seeds of each schedule (default 0)"
    )
    _sweep_arguments(p)
    p.set_defaults(func=_cmd_time_to_quality)

    p = sub.add_parser(
        "time-to-quality-figure",
        help="draw the curves of several time-to-quality sweeps (other budgets) in one figure",
    )
    p.add_argument(
        "files", nargs="+", help="time_to_quality.json files (the first one's budget is the plain one)"
    )
    p.add_argument(
        "--curves",
        nargs="+",
        metavar="KEY",
        help="curves to draw by run folder, in this order (quick, filters16-seed1; default all)",
    )
    p.add_argument("--out", required=True, help="the figure (.png)")
    p.set_defaults(func=_cmd_time_to_quality_figure)
    return ap


def _with_flag(e: Exception) -> str:
    """The library's message, with the flag that sets the named setting."""
    setting = getattr(e, "setting", None)
    if not setting:
        return str(e)
    return f"{e} (command line: --{setting.replace('_', '-')})"


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)

    try:
        args.func(args)
    except KeyboardInterrupt:
        print(
            "\ninterrupted: nothing half-written was left behind (training continues with --resume)",
            file=sys.stderr,
        )
        return 130
    except (
        SettingError,
        ValueError,
        PepperSetupError,
        DatasetError,
        ModelFileError,
        ThresholdError,
        OSError,
    ) as e:
        if os.environ.get("BODYIMAGE_DEBUG"):
            raise
        print(f"error: {_with_flag(e)}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
