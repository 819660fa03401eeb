"""Training speed: the kit's step against a plain reference, measured in the same run.

Run:  .venv/bin/python benchmarks/bench_training.py [--steps 8] [--quick-run]
The plain reference is the same network as anyone would first write it: eager fp32, NCHW,
out-of-place SELU. The kit's step: channels_last, bf16 autocast (where the CPU has it),
in-place SELU. Both at batch 100 (the paper's) and at the quick profile's batch.
Then the quick profile's wall time and mask match: read from runs/quick (what
``make reproduce`` trained and evaluated) when it is there, or, with ``--quick-run``, trained
anew on data/pepper_train.npz and evaluated on data/pepper_test.npz (about 15 minutes).
"""

from __future__ import annotations

import argparse
import time

import torch

from bodyimage_lite import hardware
from bodyimage_lite.config import ModelConfig, profile
from bodyimage_lite.losses import paper_losses
from bodyimage_lite.model import BodyImageNet
from bodyimage_lite.training import autocast, resolve_precision


def plain_network(filters: int = 32) -> BodyImageNet:
    net = BodyImageNet(ModelConfig(filters=filters))
    for branch in (net.image_branch, net.error_branch):
        branch.act = torch.nn.SELU()  # out of place, as written by default
    return net


def images_per_second(net, batch: int, channels_last: bool, precision: str, steps: int) -> float:
    torch.manual_seed(0)
    if channels_last:
        net = net.to(memory_format=torch.channels_last)
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    x = torch.rand(batch, 3, 60, 80)
    if channels_last:
        x = x.contiguous(memory_format=torch.channels_last)
    m = torch.rand(batch, 4) * 2 - 1
    dev = torch.device("cpu")

    def step():
        with autocast(dev, precision):
            l_rec, l_err = paper_losses(*net(m), x)
            loss = l_rec + 0.5 * l_err
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    for _ in range(2):
        step()
    t = time.perf_counter()
    for _ in range(steps):
        step()
    return steps * batch / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--quick-run", action="store_true")
    args = ap.parse_args()
    quick = profile("quick")
    precision = resolve_precision("auto", torch.device("cpu"))
    info, threads = hardware.cpu(), torch.get_num_threads()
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
    for batch, filters in ((100, 32), (quick.batch_size, quick.filters)):
        flops = hardware.training_step_flops(BodyImageNet(ModelConfig(filters=filters)), batch, paper_losses)
        per_image = flops["total"] / batch
        ref = kit = 0.0
        for _ in range(2):  # alternate, keep the best: shared machines are noisy
            ref = max(ref, images_per_second(plain_network(filters), batch, False, "fp32", args.steps))
            kit = max(
                kit,
                images_per_second(
                    BodyImageNet(ModelConfig(filters=filters)), batch, True, precision, args.steps
                ),
            )
        print(
            f"batch {batch:3d}, {filters} filters: plain reference {ref:6.1f} images/s, kit {kit:6.1f} images/s, "
            f"ratio {kit / ref:.2f}x"
        )

        def share(rate, p, per_image=per_image):
            peak = peaks[p][0]
            return f"{rate * per_image / peak:.1%}" if peak else "n/a"

        print(
            f"    one step {flops['total'] / 1e9:.2f} GFLOP ({per_image / 1e6:.1f} MFLOP an image, backward "
            f"{flops['backward'] / flops['forward']:.1f}x forward; torch's FlopCounterMode); of peak: plain "
            f"{share(ref, 'fp32')} (fp32), kit {share(kit, precision)} ({precision})"
        )
    import json
    from pathlib import Path

    done = Path("runs/quick")
    if not args.quick_run and (done / "metrics.json").exists():
        timing = json.loads((done / "config.json").read_text()).get("timing", {})
        mm = json.loads((done / "metrics.json").read_text())["mask_match"]
        print(
            f"quick profile (from {done}, made by `make reproduce`): "
            f"{timing.get('seconds_this_session', float('nan')) / 60:.1f} min of training at "
            f"{timing.get('images_per_second', float('nan')):.0f} images/s, "
            f"mask match {mm['mean']:.1%} ± {mm['std']:.1%} on {mm['n']} test samples"
        )
    elif not args.quick_run:
        print("quick profile: no runs/quick yet; run `make reproduce`, or pass --quick-run to train it here")
    if args.quick_run:
        import tempfile

        from bodyimage_lite.dataset import load_dataset
        from bodyimage_lite.evaluation import evaluate
        from bodyimage_lite.training import run_training

        with tempfile.TemporaryDirectory() as tmp:
            train_ds = load_dataset("data/pepper_train.npz")
            t = time.perf_counter()
            run_training(train_ds, Path(tmp) / "quick", quick, progress=False)
            minutes = (time.perf_counter() - t) / 60
            metrics = evaluate(
                Path(tmp) / "quick",
                load_dataset("data/pepper_test.npz"),
                train_ds,
                figures=False,
                progress=False,
            )
        mm = metrics["mask_match"]
        print(
            f"quick profile: {minutes:.1f} min of training, mask match {mm['mean']:.1%} ± {mm['std']:.1%} "
            f"(threshold {metrics['threshold_method']}, T = {metrics['threshold']:.3f})"
        )


if __name__ == "__main__":
    main()
