"""Training speed: the kit's step against a plain reference, measured in the same run.

Run:  .venv/bin/python benchmarks/bench_training.py [--images 320] [--rounds 3] [--batch 100 32 ...] [--threads N]
      [--no-compile] [--quick-run]

The plain reference is the same network as anyone would first write it: eager fp32, NCHW,
out-of-place SELU, the whole batch at once. Against it, on the same batch of the same network:

- ``channels_last``: the kit's memory layout and precision (bf16 autocast where the CPU has
  AVX512_BF16 or AMX-BF16), in-place SELU, the whole batch;
- ``kit``: what a long run chooses on this machine: on a CPU in fp32 it times the whole batch and
  near-equal chunks of at most 8, 16, 32 and 64 images at its start and keeps the fastest
  (``training.choose_micro_batch``; the benchmark makes the choice the same way, then times it afresh
  in the rounds); with bf16 or on a GPU, the whole batch: the step ``train`` runs;
- ``kit + torch.compile``: the kit's step with the network compiled by inductor (tried, reported;
  the kit keeps it off unless it measures faster here). Its compile time is printed.
- ``kit in fp32`` (only where the kit chose bf16): the kit's step as ``--precision fp32`` runs it
  (micro-batches of at most 16), so the choice of bf16 is measured on each CPU, not assumed;
- ``chunks of N``: the kit's step in the micro-batch sizes it did not choose, so that the choice is
  checked at each batch on each CPU. The last line of each batch compares the kit's choice with the
  fastest simpler variant (channels_last and every other chunking).

Every variant runs ``--rounds`` times, interleaved (shared machines drift), and its median is
reported, at batch 100 (the paper's) and at the quick profile's 32. Then the quick profile's
wall time and mask match: read from runs/quick (what ``make reproduce`` trained) when it is
there, or, with ``--quick-run``, trained anew on data/pepper_train.npz (tens of minutes).
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import torch

from bodyimage_lite import flops, hardware
from bodyimage_lite.config import ModelConfig, profile
from bodyimage_lite.dataset import load_dataset
from bodyimage_lite.devices import (
    micro_batch_candidates,
    prepare_model,
    resolve_micro_batch,
    resolve_precision,
)
from bodyimage_lite.evaluation import evaluate
from bodyimage_lite.formatting import mean_std, percent
from bodyimage_lite.losses import paper_losses
from bodyimage_lite.model import BodyImageNet
from bodyimage_lite.training import run_training, time_micro_batches, training_step

CPU = torch.device("cpu")
# The targets (kit / plain, each a median of three): (batch 100, batch 32)
TARGETS = {"AMX-BF16": (6.0, 5.0), "AVX2": (1.8, 1.8)}


class Variant:
    """One way to run the training step, set up once and timed over several rounds."""

    def __init__(
        self,
        name: str,
        batch: int,
        filters: int,
        kit: bool,
        micro_batch: int,
        compile_: bool = False,
        precision: str = "auto",
    ):
        self.name, self.batch = name, batch
        torch.manual_seed(0)
        net = BodyImageNet(ModelConfig(filters=filters))
        if kit:
            net = prepare_model(net, CPU)
            self.precision = resolve_precision(precision, CPU)
        else:  # the plain reference: NCHW, fp32, out-of-place SELU
            for branch in (net.image_branch, net.error_branch):
                branch.act = torch.nn.SELU()
            self.precision = "fp32"
        self.micro_batch = micro_batch
        self.opt = torch.optim.Adam(net.parameters(), 1e-3)
        self.net = torch.compile(net) if compile_ else net
        self.m = torch.rand(batch, 4) * 2 - 1
        x = torch.rand(batch, 3, 60, 80)
        self.x = x.contiguous(memory_format=torch.channels_last) if kit else x
        t = time.perf_counter()
        for _ in range(2):  # sets the kernels up (and, compiled, compiles)
            self.step()
        self.setup_seconds = time.perf_counter() - t
        self.rates: list[float] = []

    def step(self):
        loss, _, _ = training_step(
            self.net, self.opt, self.m, self.x, 0.5, paper_losses, CPU, self.precision, self.micro_batch
        )
        return loss

    def time(self, images: int) -> None:
        steps = max(3, round(images / self.batch))
        t = time.perf_counter()
        for _ in range(steps):
            self.step()
        self.rates.append(steps * self.batch / (time.perf_counter() - t))

    @property
    def rate(self) -> float:
        return statistics.median(self.rates)


def describe_machine(threads: int) -> tuple[hardware.CPU, str, dict]:
    info = hardware.cpu()
    precision = resolve_precision("auto", CPU)
    why = "the CPU has AVX512_BF16 or AMX-BF16" if info.has_bf16 else "no AVX512_BF16 or AMX-BF16 on this CPU"
    print(
        f"CPU: {info.model}; {info.cores} cores at {info.mhz or float('nan'):.0f} MHz; "
        f"{', '.join(info.features) or 'none of AVX2, AVX-512, AMX'}"
    )
    print(
        f"torch {torch.__version__} (kernels: {torch.backends.cpu.get_cpu_capability()}), {threads} threads, "
        f"kit precision: {precision} ({why})"
    )
    peaks = {p: hardware.peak_flops(info, threads, p) for p in ("fp32", precision)}
    for p, (peak, how) in peaks.items():
        print(f"peak {p}: {peak / 1e9:.0f} GFLOP/s ({how})" if peak else f"peak {p}: unknown ({how})")
    measured = hardware.matmul_flops(threads, repeats=10)
    print(
        f"measured fp32 matrix product: {measured / 1e9:.0f} GFLOP/s (1536 x 1536, best of 10; on a shared VM "
        "it drifts by tens of per cent, so the shares below are of the clock's peak)"
    )
    return info, precision, {"clock": peaks, "matmul": measured}


def _peak(peaks: dict, precision: str) -> float:
    """The clock's peak for ``precision`` (FLOP/s), or the measured matrix product where it is unknown."""
    return peaks["clock"].get(precision, (None,))[0] or peaks["matmul"]


def bench_batch(batch: int, filters: int, args, precision: str, peaks: dict, target: float | None) -> dict:
    step = flops.training_step_flops(BodyImageNet(ModelConfig(filters=filters)), batch, paper_losses)
    per_image = step["total"] / batch
    # the kit's choice, made as a long run makes it at its start (training.choose_micro_batch): each
    # candidate timed on a network of its own, the fastest kept; the rounds below time it afresh
    candidates = micro_batch_candidates(batch, CPU, precision)
    kit = Variant("kit", batch, filters, kit=True, micro_batch=batch)
    chosen_by = time_micro_batches(kit.net, kit.opt, kit.m, kit.x, CPU, precision, candidates)
    micro = kit.micro_batch = max(candidates, key=chosen_by.__getitem__)
    if len(candidates) > 1:
        print(
            f"batch {batch:3d}: the kit's own timing at a run's start, images/s: "
            + ", ".join(
                f"{'whole batch' if c == batch else f'chunks of {c}'} {r:.1f}" for c, r in chosen_by.items()
            )
            + f" -> {'the whole batch' if micro == batch else f'chunks of {micro}'}"
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # inductor's notes on this CPU
        variants = [
            Variant("plain", batch, filters, kit=False, micro_batch=batch),
            Variant("channels_last", batch, filters, kit=True, micro_batch=batch),
            kit,
        ]
        if not args.no_compile:
            variants.append(
                Variant("kit + torch.compile", batch, filters, kit=True, micro_batch=micro, compile_=True)
            )
        if precision != "fp32":  # is bf16 the faster choice on this CPU? (AMX and AVX512_BF16 differ)
            fp32_micro = resolve_micro_batch(0, batch, CPU, "fp32")
            variants.append(
                Variant("kit in fp32", batch, filters, kit=True, micro_batch=fp32_micro, precision="fp32")
            )
        others = [c for c in candidates if c not in (micro, batch)]
        variants += [Variant(f"chunks of {c}", batch, filters, kit=True, micro_batch=c) for c in others]
        for _ in range(args.rounds):
            for v in variants:
                v.time(args.images)
    plain = variants[0].rate
    print(
        f"batch {batch:3d}, {filters} filters ({step['total'] / 1e9:.1f} GFLOP a step, {per_image / 1e6:.0f} MFLOP "
        f"an image, backward {step['backward'] / step['forward']:.1f}x forward; torch's FlopCounterMode):"
    )
    for v in variants:
        extra = f", micro-batches of {v.micro_batch}" if v.micro_batch < batch else ""
        setup = f", compile {v.setup_seconds:.0f} s" if "compile" in v.name else ""
        print(
            f"    {v.name:20s} {v.rate:6.1f} images/s (runs: {', '.join(f'{r:.0f}' for r in v.rates)}) "
            f"ratio {v.rate / plain:.2f}x; {percent(v.rate * per_image / _peak(peaks, v.precision), 0)} of the "
            f"{v.precision} peak{extra}{setup}"
        )
    kit = variants[2].rate
    simpler = [v for v in variants if v.name == "channels_last" or v.name.startswith("chunks of")]
    best = max(simpler, key=lambda v: v.rate)
    print(
        f"    the kit's choice ({'the whole batch' if micro == batch else f'micro-batches of {micro}'}) against "
        f"the fastest simpler variant ({best.name}): {kit / best.rate:.2f}x"
        + ("" if kit >= best.rate else "  <- the kit's rule loses here")
    )
    ceiling = _peak(peaks, precision) / per_image
    if target:
        verdict = "met" if kit / plain >= target else "NOT met"
        print(
            f"    target kit >= {target:.1f}x plain: {verdict} ({kit / plain:.2f}x). At the {precision} peak a step "
            f"would run {ceiling:.0f} images/s, {ceiling / plain:.1f}x plain; the plain step uses "
            f"{percent(plain * per_image / _peak(peaks, 'fp32'), 0)} of the fp32 peak, and {target:.1f}x needs the kit at "
            f"{percent(target * plain / ceiling, 0)} of the {precision} peak"
        )
    return {
        "batch": batch,
        **{v.name: v.rate for v in variants},
        "ceiling": ceiling,
        "kit_micro_batch": micro,
    }


def quick_profile(args) -> None:
    quick = profile("quick")
    done = Path("runs/quick")
    if not args.quick_run and (done / "metrics.json").exists():
        timing = json.loads((done / "config.json").read_text()).get("timing", {})
        mm = json.loads((done / "metrics.json").read_text())["mask_match"]
        print(
            f"quick profile (from {done}, made by `make reproduce`): "
            f"{timing.get('seconds_this_session', float('nan')) / 60:.1f} min of training at "
            f"{timing.get('images_per_second', float('nan')):.0f} images/s, "
            f"mask match {mean_std(mm)} on {mm['n']} test samples"
        )
        return
    if not args.quick_run:
        print("quick profile: no runs/quick yet; run `make reproduce`, or pass --quick-run to train it here")
        return
    with tempfile.TemporaryDirectory() as tmp:
        train_ds = load_dataset("data/pepper_train.npz")
        t = time.perf_counter()
        run_training(train_ds, Path(tmp) / "quick", quick, progress=False)
        minutes = (time.perf_counter() - t) / 60
        metrics = evaluate(
            Path(tmp) / "quick", load_dataset("data/pepper_test.npz"), train_ds, figures=False, progress=False
        )
    mm = metrics["mask_match"]
    print(
        f"quick profile: {minutes:.1f} min of training, mask match {mean_std(mm)} "
        f"(threshold {metrics['threshold_method']}, T = {metrics['threshold']:.3f})"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--images", type=int, default=320, help="images a timed round trains (at least 3 steps)")
    ap.add_argument("--rounds", type=int, default=3, help="timed rounds per variant; the median is reported")
    ap.add_argument("--no-compile", action="store_true", help="skip the torch.compile variant")
    ap.add_argument(
        "--batch",
        type=int,
        nargs="+",
        help="these batches (default: 100, the paper's, and the quick profile's)",
    )
    ap.add_argument("--threads", type=int, help="torch's threads (default: torch's choice, one a core)")
    ap.add_argument("--quick-run", action="store_true")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    threads = torch.get_num_threads()
    info, precision, peaks = describe_machine(threads)
    kind = "AMX-BF16" if "AMX-BF16" in info.features else "AVX2" if "AVX2" in info.features else None
    targets = TARGETS.get(kind, (None, None))
    quick = profile("quick32")  # the paper's network at batch 32, the step the tables below measure
    paper = ModelConfig().filters
    known = {100: (paper, targets[0]), quick.batch_size: (quick.filters, targets[1])}
    for batch in args.batch or (100, quick.batch_size):
        filters, target = known.get(batch, (quick.filters, None))
        bench_batch(batch, filters, args, precision, peaks, target)
    quick_profile(args)


if __name__ == "__main__":
    main()
