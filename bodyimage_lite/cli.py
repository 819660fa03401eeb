"""The ``bodyimage`` command: setup-pepper, generate, figure-data, train, evaluate, predict, reproduce."""
from __future__ import annotations

import argparse
import os
import sys

from .pipeline import add_method_commands


def _cmd_setup_pepper(args) -> None:
    from .pepper import setup_pepper

    setup_pepper(accept_license=args.accept_license)


def _cmd_generate(args) -> None:
    from .dataset import generate_dataset, parse_size

    path = generate_dataset(args.out, n=args.n, seed=args.seed, backgrounds=args.backgrounds,
                            size=parse_size(args.size), workers=args.workers)
    print(f"wrote {path} ({args.n} samples, seed {args.seed}, backgrounds {args.backgrounds})")


def _cmd_figure_data(args) -> None:
    from .dataset import load_dataset
    from .figures import dataset_figure, save_figure

    ds = load_dataset(args.data)
    print(f"wrote {save_figure(dataset_figure(ds, n=args.samples), args.out)}")


def _cmd_figure_backgrounds(args) -> None:
    import numpy as np

    from .backgrounds import make_backgrounds
    from .dataset import area_downsample, parse_size
    from .figures import background_stats_figure, save_figure

    source, size = make_backgrounds(args.backgrounds), parse_size(args.size)
    rng = np.random.default_rng(args.seed)
    frames = np.stack([area_downsample(source(rng), size) for _ in range(args.n)]).astype(np.float32) / 255.0
    std = frames.std(0)
    print(f"{args.n} {args.backgrounds} backgrounds at {size[0]}x{size[1]}: per-component std min {std.min():.3f}, "
          f"median {np.median(std):.3f}")
    print(f"wrote {save_figure(background_stats_figure(frames), args.out)}")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="bodyimage",
        description="Self-supervised body image acquisition (Laflaquiere & Hafner 2019) with a simulated Pepper.",
    )
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("setup-pepper", help="install Pepper's meshes after you accept SoftBank's licence")
    p.add_argument("--accept-license", action="store_true",
                   help="accept SoftBank's licence non-interactively (or set BODYIMAGE_ACCEPT_PEPPER_LICENSE=1)")
    p.set_defaults(func=_cmd_setup_pepper)

    p = sub.add_parser("generate", help="synthesize a data set of motor states and composite images")
    p.add_argument("--n", type=int, required=True, help="number of samples (the paper: 8000 train, 2000 test)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0; use another for a test set)")
    p.add_argument("--out", required=True, help="output .npz, e.g. data/pepper_train.npz")
    p.add_argument("--backgrounds", default="mixed", help="mixed (default) | photos | rooms | a folder of images")
    p.add_argument("--size", default="60x80", help="output HEIGHTxWIDTH (default 60x80, as the paper)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores)")
    p.set_defaults(func=_cmd_generate)

    p = sub.add_parser("figure-data", help="draw a figure like the paper's Fig. 3 from a data set")
    p.add_argument("--data", required=True, help="a data set .npz")
    p.add_argument("--out", default="data/figures/fig3_dataset.png", help="output image")
    p.add_argument("--samples", type=int, default=6, help="columns (default 6)")
    p.set_defaults(func=_cmd_figure_data)

    p = sub.add_parser("figure-backgrounds", help="mean and standard-deviation maps of a background source")
    p.add_argument("--backgrounds", default="mixed", help="mixed (default) | photos | rooms | a folder")
    p.add_argument("--n", type=int, default=2000, help="how many backgrounds (default 2000)")
    p.add_argument("--size", default="60x80")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="data/figures/backgrounds_stats.png")
    p.set_defaults(func=_cmd_figure_backgrounds)

    add_method_commands(sub)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from .dataset import DatasetError
    from .model import ModelFileError
    from .pepper import PepperSetupError
    from .threshold import ThresholdError

    try:
        args.func(args)
    except KeyboardInterrupt:
        print("\ninterrupted: nothing half-written was left behind", file=sys.stderr)
        return 130
    except (ValueError, PepperSetupError, DatasetError, ModelFileError, ThresholdError, FileNotFoundError) as e:
        if os.environ.get("BODYIMAGE_DEBUG"):
            raise
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
