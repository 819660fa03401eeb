"""The method's commands: train, evaluate, predict, reproduce (generate -> train -> evaluate -> report)."""
from __future__ import annotations

import dataclasses
import json
import os
import time
from pathlib import Path

import numpy as np

from .config import PROFILES, TrainConfig, profile


def add_method_commands(sub) -> None:
    p = sub.add_parser("train", help="train the network on a data set into a run folder")
    p.add_argument("--data", default="data/pepper_train.npz", help="training set (default data/pepper_train.npz)")
    p.add_argument("--out", required=True, help="run folder, e.g. runs/quick")
    p.add_argument("--profile", default="quick", choices=sorted(PROFILES),
                   help="paper (50k x 100), quick (~15 min on a 2-core CPU, default) or ci (seconds)")
    p.add_argument("--resume", action="store_true", help="continue a stopped run exactly where it stopped")
    for f in dataclasses.fields(TrainConfig):
        flag = "--" + f.name.replace("_", "-")
        if f.type in ("bool", bool):
            p.add_argument(flag, type=lambda v: v.lower() in ("1", "true", "yes", "on"), default=None,
                           metavar="BOOL", help=f"override (profile default: see README)")
        else:
            kind = {"int": int, "float": float, "str": str}.get(str(f.type), str)
            p.add_argument(flag, type=kind, default=None, help=f"override the profile's {f.name}")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("evaluate", help="threshold from training data, metrics and figures on a test set")
    p.add_argument("--run", default="pretrained", help="run folder, model.pt, or `pretrained` (default)")
    p.add_argument("--test", default="data/pepper_test.npz", help="test set (default data/pepper_test.npz)")
    p.add_argument("--train", default="data/pepper_train.npz", help="training set, for the threshold")
    p.add_argument("--threshold", default="auto", choices=("auto", "gmm", "gmm-log"),
                   help="auto (default): the paper's GMM when it finds a body mode, else gmm-log")
    p.add_argument("--out", default=None, help="where metrics.json and figures go (default: the run folder)")
    p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser("predict", help="predicted images and errors for joint angles in a .npy file")
    p.add_argument("--model", default="pretrained", help="run folder, model.pt, or `pretrained` (default)")
    p.add_argument("--motor", required=True, help=".npy of shape (N, 4): radians, paper joint order")
    p.add_argument("--out", required=True, help="output .npz with s_hat, e_hat, mask and threshold")
    p.add_argument("--batch-size", type=int, default=500)
    p.set_defaults(func=_cmd_predict)

    p = sub.add_parser("reproduce", help="generate (if missing), train, evaluate, and write a report")
    p.add_argument("--profile", default="quick", choices=("quick", "paper", "ci"))
    p.add_argument("--data-dir", default="data", help="where the data sets are (default data/)")
    p.add_argument("--runs-dir", default="runs", help="where the run goes (default runs/)")
    p.add_argument("--n-train", type=int, default=8000)
    p.add_argument("--n-test", type=int, default=2000)
    p.add_argument("--workers", type=int, default=None)
    p.set_defaults(func=_cmd_reproduce)


def _train_config(args) -> TrainConfig:
    overrides = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig)}
    return profile(args.profile, **overrides)


def _cmd_train(args) -> None:
    from .dataset import load_dataset

    path = run_training(load_dataset(args.data), args.out, _train_config(args), resume=args.resume)
    if path.name != "model.pt":
        raise SystemExit(130)  # interrupted: the checkpoint is saved and the message printed
    print(f"wrote {path}")


def run_training(ds, out, cfg: TrainConfig, resume: bool = False, progress: bool = True) -> Path:
    """Train, then compute and store the threshold beside the model (threshold.json)."""
    from .evaluation import save_threshold
    from .model import load_model
    from .training import train

    path = train(ds, out, cfg, resume=resume, progress=progress)
    if path.name == "model.pt":
        model, _ = load_model(path)
        record = save_threshold(model, ds.motor, path)
        if record.get("threshold") is None:
            print(f"warning: no threshold for this model yet: {record['error']}")
        else:
            print(f"threshold T = {record['threshold']:.4f} ({record['method']}; {record['diagnosis']})")
    return path


def _cmd_evaluate(args) -> None:
    from .dataset import load_dataset
    from .evaluation import evaluate, results_table

    metrics = evaluate(args.run, load_dataset(args.test), load_dataset(args.train), out=args.out,
                       method=args.threshold)
    print(results_table(metrics))
    print(f"\nwrote {Path(args.out or Path(metrics['model']).parent) / 'metrics.json'} and figures/")


def _cmd_predict(args) -> None:
    from .config import ARM
    from .evaluation import load_threshold, model_path
    from .inference import predict
    from .model import load_model

    motor_file = Path(args.motor)
    if not motor_file.exists():
        raise ValueError(f"--motor {motor_file} does not exist")
    try:
        motor = np.load(motor_file, allow_pickle=False)
    except Exception as e:
        raise ValueError(f"--motor {motor_file} is not a readable .npy file: {e}") from None
    if motor.ndim != 2 or motor.shape[1] != ARM.n_joints:
        raise ValueError(f"--motor must hold an array (N, 4) of joint angles in radians "
                         f"({', '.join(ARM.joint_names)}); {motor_file} holds shape {motor.shape}")
    if not np.issubdtype(motor.dtype, np.number):
        raise ValueError(f"--motor {motor_file} holds {motor.dtype}, not numbers")
    mfile = model_path(args.model)
    model, _ = load_model(mfile)
    s_hat, e_hat = predict(model, motor, batch_size=args.batch_size)
    record = load_threshold(mfile) or {}
    t = record.get("threshold")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.stem + ".partial.npz")
    arrays = {"motor": motor.astype(np.float64), "s_hat": s_hat, "e_hat": e_hat,
              "threshold": np.float64(np.nan if t is None else t)}
    if t is not None:
        arrays["mask"] = e_hat <= t
    np.savez(tmp, **arrays)
    os.replace(tmp, out)
    note = f"T = {t:.4f}" if t is not None else "no threshold stored with this model (run `bodyimage evaluate`)"
    print(f"wrote {out}: s_hat, e_hat {s_hat.shape}" + (", mask" if t is not None else "") + f"; {note}")


def _cmd_reproduce(args) -> None:
    reproduce(args.profile, Path(args.data_dir), Path(args.runs_dir), args.n_train, args.n_test, args.workers)


def reproduce(profile_name: str = "quick", data_dir: Path = Path("data"), runs_dir: Path = Path("runs"),
              n_train: int = 8000, n_test: int = 2000, workers=None) -> Path:
    """The main job: data sets (made if missing), training, evaluation, a markdown report."""
    from .dataset import generate_dataset, load_dataset
    from .evaluation import evaluate, results_table

    t0 = time.perf_counter()
    data_dir.mkdir(parents=True, exist_ok=True)
    sets = {}
    for name, n, seed in (("train", n_train, 0), ("test", n_test, 1)):
        path = data_dir / f"pepper_{name}.npz"
        if path.exists():
            ds = load_dataset(path)
            if len(ds) != n or ds.meta["seed"] != seed:
                raise ValueError(f"{path} holds {len(ds)} samples of seed {ds.meta['seed']}, not {n} of seed "
                                 f"{seed}; move it away or pass --data-dir")
            print(f"[1/4] using {path} ({n} samples, seed {seed})")
        else:
            print(f"[1/4] generating {path} ({n} samples, seed {seed})")
            generate_dataset(path, n=n, seed=seed, workers=workers)
        sets[name] = load_dataset(path)
    run = runs_dir / profile_name
    cfg = profile(profile_name)
    if (run / "model.pt").exists():
        print(f"[2/4] {run} is already trained; using it (delete the folder to train again)")
    else:
        print(f"[2/4] training the {profile_name!r} profile: {cfg.iterations} iterations of {cfg.batch_size}")
        path = run_training(sets["train"], run, cfg, resume=(run / "checkpoint.pt").exists())
        if path.name != "model.pt":
            raise KeyboardInterrupt
    print("[3/4] evaluating on the test set")
    metrics = evaluate(run, sets["test"], sets["train"])
    report = write_report(run, metrics, cfg, time.perf_counter() - t0, profile_name)
    print(results_table(metrics))
    print(f"[4/4] report: {report}")
    return report


def write_report(run: Path, metrics: dict, cfg: TrainConfig, seconds: float, profile_name: str) -> Path:
    """A markdown report with the table beside the paper and the figures."""
    from .evaluation import results_table

    config = json.loads((run / "config.json").read_text())
    timing = config.get("timing", {})
    env = json.loads((run / "environment.json").read_text())
    lines = [
        f"# bodyimage_lite report: profile `{profile_name}`", "",
        f"Training: {cfg.iterations} iterations of batch {cfg.batch_size}, {cfg.filters} filters, LR "
        f"{cfg.lr_start:g} -> {cfg.lr_end:g}, alpha 0 -> 1 over the first {cfg.alpha_fraction:.0%}; "
        f"{env['device']}, {env['precision']}, "
        f"{timing.get('seconds_this_session', float('nan')) / 60:.1f} min "
        f"({timing.get('images_per_second', float('nan')):.0f} images/s). Whole job: {seconds / 60:.1f} min.",
        "", f"Test set: {metrics['test_set']} ({metrics['n_test']} samples).", "",
        results_table(metrics), "",
        "Made by `bodyimage reproduce --profile " + profile_name + "`; all numbers are computed by it.", "",
        "## Figures", "",
        "![Fig. 4](figures/fig4_results.png)", "", "![Fig. 5](figures/fig5_histogram.png)", "",
        "![Fig. 6](figures/fig6_evaluation.png)", "", "![Fig. 7](figures/fig7_sweep.png)", "",
        "![losses](figures/loss_curves.png)", "",
    ]
    path = run / "report.md"
    tmp = run / "report.md.partial"
    tmp.write_text("\n".join(lines))
    os.replace(tmp, path)
    return path
