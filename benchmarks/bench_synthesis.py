"""Data-synthesis speed: a whole sample against the bare pybullet render of the same frame.

Run:  .venv/bin/python benchmarks/bench_synthesis.py [--n 300] [--full] [--scenarios] [--command]
Prints ms per sample per worker, total samples/s with all workers, the bare render measured
in the same run, their ratio (target <= 1.3), and the authors' floor of 0.8 s a sample.
``--full`` also times 8000 + 2000 samples with 2 workers (target <= 4 minutes).
``--command`` also times the ``bodyimage generate`` command end to end as a user runs it, one
worker, paper scenario and each other scenario: its marginal cost a sample, (time for N samples
- time for 50) / (N - 50), so that start-up cancels, against two bare renders measured in the
same run: the paper scene's, and the same frames' (the scenario's postures with its tool,
distractors or light in place, which pybullet takes longer to draw), target <= 1.2 each.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bodyimage_lite.config import ARM
from bodyimage_lite.dataset import _WORKER, _init_worker, _make_sample, generate_arrays, sample_rng
from bodyimage_lite.scenarios import make_scenario
from bodyimage_lite.scene import PepperScene


def bare_render(scene, light: dict | None = None) -> None:
    """pybullet's render of the current frame with segmentation, nothing done with its buffers."""
    pb = scene.pb
    pb.getCameraImage(
        320,
        240,
        scene._view,
        scene._projection,
        renderer=pb.ER_TINY_RENDERER,
        flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
        physicsClientId=scene.client,
        **(light or {}),
    )


def frame_render(scenario: str, n: int, start: int = 50):
    """A timer of the bare render of the frames ``start`` .. ``start + n - 1`` of ``scenario`` as
    ``generate`` makes them (seed 0; the frames a marginal cost covers): seconds a frame for setting
    the posture and pybullet's render with segmentation, with the scenario's objects placed and its
    light drawn as ``generate`` does, untimed."""
    kind = make_scenario(scenario)
    scene = PepperScene(arm=kind.arm)
    kind.attach(scene)
    frames = []
    for i in range(start, start + n):
        rng = sample_rng(0, i)
        motor = kind.arm.sample(rng)
        _WORKER["backgrounds"](rng)  # a sample's stream draws the background before the scenario
        frames.append((motor, rng.bit_generator.state))

    def timer() -> float:
        total = 0.0
        for motor, state in frames:
            scene.set_posture(motor)
            rng = np.random.default_rng()
            rng.bit_generator.state = state
            light = kind.arrange(scene, motor, rng)
            t = time.perf_counter()
            scene.set_posture(motor)
            bare_render(scene, light)
            total += time.perf_counter() - t
        return total / len(frames)

    return timer


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=300, help="samples per measurement")
    ap.add_argument("--full", action="store_true", help="also time 8000 + 2000 samples with 2 workers")
    ap.add_argument("--scenarios", action="store_true", help="also time each scenario against the paper's")
    ap.add_argument("--command", action="store_true", help="also time `bodyimage generate` end to end")
    args = ap.parse_args()

    _init_worker("mixed", 0, (60, 80))
    scene = _WORKER["scene"]
    motors = [ARM.sample(sample_rng(0, i)) for i in range(args.n)]
    for i in range(10):  # warm up both paths
        _make_sample(i)

    def bare():
        t = time.perf_counter()
        for m in motors:
            scene.set_posture(m)
            bare_render(scene)
        return (time.perf_counter() - t) / args.n

    def whole():
        t = time.perf_counter()
        for i in range(args.n):
            _make_sample(i)
        return (time.perf_counter() - t) / args.n

    # Interleave the two measurements and keep the best of three: the machines are shared and noisy.
    r, s = [], []
    for _ in range(3):
        r.append(bare())
        s.append(whole())
    render_s, sample_s = min(r), min(s)
    workers = os.cpu_count() or 1
    t = time.perf_counter()
    generate_arrays(args.n * workers, seed=5, workers=workers, progress=False)
    total = args.n * workers / (time.perf_counter() - t)

    print(f"bare pybullet render (TinyRenderer 320x240 + segmentation): {render_s * 1e3:6.1f} ms")
    print(
        f"whole sample (render + background + composite + downsample): {sample_s * 1e3:6.1f} ms per sample per worker"
    )
    print(f"ratio whole / bare render: {sample_s / render_s:.2f}  (target <= 1.30)")
    print(f"throughput with {workers} workers (pool start included): {total:6.1f} samples/s")
    print(
        f"authors' floor (800 ms a posture, real-time physics): {1 / 0.8:.2f} samples/s -> "
        f"{0.8 / sample_s:.0f}x slower than one worker here"
    )
    if args.scenarios:
        # Each scenario's whole sample against the paper scenario's, interleaved, best of three.
        from bodyimage_lite.scenarios import SCENARIOS

        best = {}
        for _ in range(3):
            for name in SCENARIOS:
                _WORKER.pop("scene").close()
                _init_worker("mixed", 0, (60, 80), "kit", name)
                best[name] = min(best.get(name, float("inf")), whole())
        for name in SCENARIOS:
            print(
                f"scenario {name:10s}: {best[name] * 1e3:6.1f} ms a sample, {best[name] / best['paper']:.2f}x the paper's"
            )
    if args.command:
        command_costs(args.n, bare)
    if args.full:
        t = time.perf_counter()
        generate_arrays(8000, seed=0, workers=2, progress=False)
        generate_arrays(2000, seed=1, workers=2, progress=False)
        print(f"8000 + 2000 samples with 2 workers: {(time.perf_counter() - t) / 60:.2f} min  (target <= 4)")


def command_costs(n: int, bare, scenarios=("paper", "tool", "distractor", "lighting", "head")) -> None:
    """`bodyimage generate --workers 1` timed from outside: marginal seconds a sample against the
    paper scene's bare render (``bare``) and the same frames' (:func:`frame_render`), each
    measured three times interleaved, best of three."""
    exe = Path(sys.executable).with_name("bodyimage")
    tmp = Path(tempfile.mkdtemp())

    def run(count: int, scenario: str) -> float:
        out = tmp / f"{scenario}_{count}.npz"
        cmd = [
            str(exe),
            "generate",
            "--n",
            str(count),
            "--workers",
            "1",
            "--scenario",
            scenario,
            "--out",
            str(out),
        ]
        t = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        out.unlink()
        return time.perf_counter() - t

    try:
        for scenario in scenarios:
            same_frames = frame_render(scenario, n)
            marginal, render, frame = [], [], []
            for _ in range(3):
                render.append(bare())
                frame.append(same_frames())
                marginal.append((run(n + 50, scenario) - run(50, scenario)) / n)
            m, r, f = min(marginal), min(render), min(frame)
            print(
                f"`bodyimage generate --scenario {scenario}`: {m * 1e3:6.1f} ms a sample (marginal); bare "
                f"render {r * 1e3:.1f} ms (paper scene), {f * 1e3:.1f} ms (same frames): {m / r:.2f}x "
                f"the paper scene's, {m / f:.2f}x the same frames'  (target <= 1.20)"
            )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
