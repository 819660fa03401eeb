"""A profile's budget in wall time: the experiments' base's training speed against candidates', in one run.

Run:  .venv/bin/python benchmarks/bench_profiles.py [--candidate filters=16 ...] [--rounds 3] [--seconds 10]
      [--threads N] [--data data/pepper_train.npz]

Each profile trains a throwaway network of its size for ``--seconds`` on the path ``train`` takes
(``training.measure_speed``: the kit's memory layout, precision and micro-batch rule), ``--rounds`` times,
interleaved (a shared machine drifts), and its median images/s is reported with its ratio to the base's,
``quick32`` (the paper's 32 filters at batch 32: the quick profile until 16 filters won its budget). The
last column is the budget at equal time: the images a candidate trains in the wall time of the base's
352 k, on this CPU at these threads (docs/experiments.md, "Time to quality at the quick profile's budget":
16 filters are compared there at equal CPU minutes). A candidate is the base with ``FIELD=VALUE`` changes
(``config.TrainConfig``'s fields: ``filters=16``, ``batch_size=64``).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys

import torch

from bodyimage_lite import hardware
from bodyimage_lite.cli import _add_train_overrides
from bodyimage_lite.config import SettingError, TrainConfig, profile
from bodyimage_lite.dataset import DatasetError, load_dataset
from bodyimage_lite.devices import resolve_precision
from bodyimage_lite.training import measure_speed

# the training settings as `bodyimage train` reads them (one flag a TrainConfig field, its type), so that
# a candidate's FIELD=VALUE means what --field VALUE means there
SETTINGS = argparse.ArgumentParser(prog="--candidate", add_help=False, exit_on_error=False)
_add_train_overrides(SETTINGS)


def candidate(text: str) -> tuple[str, TrainConfig]:
    """``"filters=16,batch_size=64"`` -> (that text, the base profile with those fields changed)."""
    argv = []
    for part in text.split(","):
        key, sep, value = part.partition("=")
        argv += ["--" + key.replace("_", "-"), value] if sep else [part]
    known = ", ".join(f.name for f in dataclasses.fields(TrainConfig))
    try:
        changes, unknown = SETTINGS.parse_known_args(argv)
    except argparse.ArgumentError as e:
        raise SettingError(f"candidate {text!r}: {e}") from None
    if unknown:
        raise SettingError(
            f"candidate {text!r}: each change is FIELD=VALUE with a training setting as FIELD (e.g. "
            f"filters=16); known: {known}"
        )
    return text, profile("quick32", **vars(changes))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--candidate", nargs="+", default=["filters=16"], help="FIELD=VALUE[,FIELD=VALUE]")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=10.0, help="timed training a round and profile")
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--data", default="data/pepper_train.npz")
    args = parser.parse_args(argv)
    try:
        profiles = [("quick32", profile("quick32"))] + [candidate(c) for c in args.candidate]
        data = load_dataset(args.data)
    except (SettingError, DatasetError) as e:
        sys.exit(f"bench_profiles: {e}")
    torch.set_num_threads(args.threads)
    info = hardware.cpu()
    print(
        f"CPU: {info.model}; {info.cores} cores; {', '.join(info.features) or 'none of AVX2, AVX-512, AMX'}; "
        f"torch {torch.__version__}, {args.threads} threads, precision {resolve_precision('auto', torch.device('cpu'))}"
    )
    rates = {name: [] for name, _ in profiles}
    for r in range(args.rounds):
        for name, cfg in profiles:
            rates[name].append(measure_speed(data, cfg, seconds=args.seconds))
        print(f"round {r + 1}: " + ", ".join(f"{n} {v[-1]:.1f}" for n, v in rates.items()) + " images/s")
    quick_cfg = profiles[0][1]
    quick_images = quick_cfg.iterations * quick_cfg.batch_size
    quick = statistics.median(rates["quick32"])
    print(
        f"\n| profile | images/s (median of {args.rounds}) | against quick32 | images in quick32's wall time |"
    )
    print("|---|---|---|---|")
    for name, _ in profiles:
        rate = statistics.median(rates[name])
        print(f"| {name} | {rate:.1f} | {rate / quick:.2f}x | {quick_images * rate / quick / 1e3:,.0f} k |")
    print(
        f"\n(quick32: {quick_images / 1e3:,.0f} k images, {quick_images / quick / 60:.0f} min of training at this rate)"
    )


if __name__ == "__main__":
    main()
