"""The renderer question: TinyRenderer (the kit's) against pybullet's OpenGL renderer on EGL (Mesa).

Run:  .venv/bin/python benchmarks/bench_renderer.py [--n 20] [--out docs/figures/renderer_compare.png]
Renders the same postures with both, prints ms a frame for each and their ratio (measured in the
same run), and writes a side-by-side figure. The authors rendered with hardware OpenGL in a GUI
session; their arm shows dark joint bands (docs/authors_pipeline.md). The question is whether the
EGL renderer reproduces them headless on a CPU.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from bodyimage_lite.config import ARM, SCENE
from bodyimage_lite.dataset import sample_rng
from bodyimage_lite.figures import image_grid, save_figure
from bodyimage_lite.scene import PepperScene


def time_frames(scene: PepperScene, motors) -> tuple[float, list]:
    frames, t0 = [], time.perf_counter()
    for m in motors:
        frames.append(scene.render(m)[0])
    return (time.perf_counter() - t0) / len(motors) * 1000, frames


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=20, help="postures per renderer")
    ap.add_argument("--out", default="docs/figures/renderer_compare.png")
    args = ap.parse_args()
    motors = [ARM.sample(sample_rng(0, i)) for i in range(args.n)]
    results = {}
    for name in ("tiny", "egl"):
        scene = PepperScene(dataclasses.replace(SCENE, renderer=name))
        scene.render(motors[0])  # warm up
        results[name] = time_frames(scene, motors)
        scene.close()
    (t_tiny, tiny), (t_egl, egl) = results["tiny"], results["egl"]
    print(f"TinyRenderer:      {t_tiny:7.1f} ms a frame (320x240 with segmentation)")
    print(f"OpenGL on EGL:     {t_egl:7.1f} ms a frame")
    print(f"ratio egl / tiny:  {t_egl / t_tiny:7.2f}")
    wall = [np.unique(f[:20, :20].reshape(-1, 3), axis=0).shape[0] for f in (tiny[0], egl[0])]
    print(
        f"distinct colours in a 20x20 wall patch: tiny {wall[0]}, egl {wall[1]} (exact-green compositing needs 1)"
    )
    pick = [i for i in range(args.n) if (tiny[i] != tiny[i][0, 0]).any()][:5]
    rows = [
        ("TinyRenderer", np.stack([tiny[i] for i in pick])),
        ("OpenGL (EGL)", np.stack([egl[i] for i in pick])),
    ]
    print(f"wrote {save_figure(image_grid(rows, cell=(2.2, 1.7)), args.out)}")


if __name__ == "__main__":
    main()
