"""How many students one server serves: the explorer app with many pages open at once, before and
after the explorer's kernel lost torch (bodyimage_lite.numpy_net), measured in one run.

Run:  .venv/bin/python benchmarks/bench_classroom.py [--pages 10] [--changes 10] [--busy 5]
                                                     [--setup torch numpy]

For each kernel setup (``--setup``; both by default, the baseline first):

- ``torch``, the baseline: the kernel as it was before, kept runnable here without git: a notebook
  written to build/browser/ imports what the kernel used to import (torch, ``runs``, ``inference``,
  ``dataset`` with its background libraries), makes the explorer predict with torch
  (``inference.predict``: one thread, all of a map's postures in one batch) and builds the app;
  each page its own simulated scene (the app's ``--own-simulators``);
- ``numpy``, the app as shipped (``notebooks/explorer/app.ipynb``): no torch in the kernel, the
  network in numpy, a few postures at a time, one render server for every page's true render
  (``bodyimage_lite/explorer/renderer.py``).

it starts the Voila app of ``make explorer`` (``--max-pages`` one above ``--pages``), opens ``--pages``
pages one after another in headless Chromium (Debian's, driven by Playwright, as the browser tests
do), and records the time each page took to show the explorer. It times ``--changes`` changes on the
first page alone (from the Enter key to the new images on screen, as bench_explorer.py), then, with
every page open, again with the other pages idle, then with ``--busy`` other pages changing a joint
just before each measured change (their kernels computing at the same time). Last, each kernel's
memory: resident (RSS), unique (USS: freed when it ends) and proportional (PSS: its own pages plus
its share of those it shares, e.g. libraries; the sum over processes is what they take of the
machine). Pages per GiB = pages / (the PSS of the kernels and of the render server together).

Prints the figures and writes them to build/browser/bench_classroom.json (docs/explorer.md, "Kernels
on a shared machine", and docs/teaching.md, "A shared server for the explorer", cite them).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import time
from pathlib import Path

import nbformat
import psutil

from bodyimage_lite import hardware, runfiles
from bodyimage_lite.explorer import browser as B  # the tests drive the same pages (tests/test_browser.py)

OUT = runfiles.REPO_ROOT / "build" / "browser"
VIEWPORT = {"width": 1280, "height": 1500}
SETUPS = ("torch", "numpy")

# The baseline kernel: the explorer as it ran before bodyimage_lite.numpy_net (the same app, the
# network run by torch, and what the kernel imported then).
TORCH_KERNEL = """\
# The explorer's kernel before numpy_net (benchmarks/bench_classroom.py --setup torch): torch and the
# data set's modules imported, the network run by torch on one thread, a map's postures in one batch.
import torch

from bodyimage_lite import dataset, inference, runs  # noqa: F401 (what the kernel imported then)
from bodyimage_lite.explorer import app
from bodyimage_lite.explorer.core import MotorExplorer

_MODEL = runs.load_model(runs.PRETRAINED / "model.pt")[0]


def _torch_predict(self, motors):
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return inference.predict(_MODEL, motors)
    finally:
        torch.set_num_threads(n)


MotorExplorer.predict = _torch_predict
app.build()
"""


def torch_notebook(path: Path) -> Path:
    """Write the baseline's one-cell notebook to ``path``."""
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(TORCH_KERNEL)])
    nb.metadata["kernelspec"] = {"display_name": "Python 3", "language": "python", "name": "python3"}
    path.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, str(path))
    return path


def _trips(page, n: int, others=()) -> float:
    """The median round trip (s) of ``n`` changes on ``page``; before each, every page in ``others``
    gets a change too, not waited for (its kernel computes while the measured one does)."""
    trips = []
    for k, value in enumerate(B.round_trip_values(n)):
        for j, other in enumerate(others):
            B.set_slider_by_typing(other, "RElbowYaw", round(((k + j) % 9 - 4) * 0.2, 2))
        trips.append(B.measure_round_trip(page, "RShoulderPitch", value, timeout=60)["round_trip"])
        time.sleep(0.2)
    return statistics.median(trips)


def _memory(procs) -> list[dict]:
    """RSS, USS and PSS (bytes) of each process (one that has exited is left out)."""
    out = []
    for p in procs:
        with contextlib.suppress(psutil.Error):
            m = p.memory_full_info()
            out.append({"pid": p.pid, "rss": m.rss, "uss": m.uss, "pss": m.pss})
    return out


def _render_servers(server) -> list:
    """The render server processes (explorer/renderer.py) a Voila server (a Popen) has started."""
    out = []
    for c in psutil.Process(server.pid).children(recursive=True):
        with contextlib.suppress(psutil.Error):
            if "explorer import renderer" in " ".join(c.cmdline()):
                out.append(c)
    return out


def run(setup: str, pages: int, changes: int, busy: int) -> dict:
    """One setup's figures (module docstring)."""
    from playwright.sync_api import sync_playwright

    chromium = B.find_chromium()
    port = B.free_port()
    env = {**os.environ, "BODYIMAGE_KERNEL_IDLE_TIMEOUT": "3600"}
    extra = ["--max-pages", str(pages + 1)]
    if setup == "torch":
        extra += ["--own-simulators", "--notebook", str(torch_notebook(OUT / "bench_classroom_torch.ipynb"))]
    cmd = B.voila_command(port, *extra)
    record = {"setup": setup, "pages": [], "cpu": hardware.cpu().model, "cores": os.cpu_count()}
    with B.serve(cmd, port, OUT / f"bench_classroom_{setup}.log", env=env, timeout=120) as server:
        with sync_playwright() as p:
            browser = B.launch(p, chromium)
            opened = []
            for i in range(pages):
                page = browser.new_page(viewport=VIEWPORT)
                t = time.monotonic()
                page.goto(f"http://127.0.0.1:{port}/", timeout=300_000)
                B.wait_for_app(page, timeout=300)
                kernels = B.kernels(server)
                row = {"page": i + 1, "load_s": time.monotonic() - t, "kernels": len(kernels)}
                row["kernel_rss_bytes"] = B.kernels_memory(kernels)
                record["pages"].append(row)
                print(
                    f"[{setup}] page {i + 1:2d}: on screen in {row['load_s']:.1f} s; {row['kernels']} kernels, "
                    f"{row['kernel_rss_bytes'] / 2**30:.2f} GiB resident together",
                    flush=True,
                )
                opened.append(page)
                if i == 0:
                    record["alone_median_s"] = _trips(page, changes)
                    print(
                        f"[{setup}] one page alone: median round trip {1000 * record['alone_median_s']:.0f} ms",
                        flush=True,
                    )
            record["idle_median_s"] = _trips(opened[0], changes)
            record["busy"] = min(busy, pages - 1)
            record["busy_median_s"] = _trips(opened[0], changes, opened[1 : 1 + record["busy"]])
            kernels = B.kernels(server)
            record["kernels"] = _memory(kernels)
            record["server"] = _memory([psutil.Process(server.pid)])
            record["shared"] = _memory(_render_servers(server))
            browser.close()
    mem = record["kernels"]
    for key in ("rss", "uss", "pss"):
        record[f"kernel_{key}_mib"] = statistics.mean(k[key] for k in mem) / 2**20
    shared = record["shared"]
    record["shared_pss_mib"] = sum(k["pss"] for k in shared) / 2**20
    record["pages_per_gib"] = len(mem) / (sum(k["pss"] for k in mem + shared) / 2**30)
    record["pages_per_gib_rss"] = len(mem) / (sum(k["rss"] for k in mem + shared) / 2**30)
    loads = [r["load_s"] for r in record["pages"]]
    print(
        f"[{setup}] {pages} pages open: {len(mem)} kernels of {record['kernel_rss_mib']:.0f} MiB resident, "
        f"{record['kernel_uss_mib']:.0f} MiB unique, {record['kernel_pss_mib']:.0f} MiB proportional each "
        f"(mean); render server {record['shared_pss_mib']:.0f} MiB proportional; "
        f"{record['pages_per_gib']:.2f} pages per GiB; page load {min(loads):.1f}-{max(loads):.1f} s"
    )
    print(
        f"[{setup}] round trip, median of {changes}: {1000 * record['alone_median_s']:.0f} ms alone, "
        f"{1000 * record['idle_median_s']:.0f} ms with {pages - 1} idle pages beside it "
        f"({record['idle_median_s'] / record['alone_median_s']:.2f}x), "
        f"{1000 * record['busy_median_s']:.0f} ms with {record['busy']} pages changing at the same time "
        f"({record['busy_median_s'] / record['alone_median_s']:.2f}x)",
        flush=True,
    )
    return record


# The round trips side by side: each setup's server with one page, the changes taken in turn (a
# change on each page, then the next), so that the machine's other work weighs on all alike.
SIDE_BY_SIDE = {
    "torch": ("--own-simulators", "--notebook", "TORCH"),
    "numpy, own simulators": ("--own-simulators",),
    "numpy": (),
}


def side_by_side(changes: int) -> dict:
    """The median round trip (s) of ``changes`` changes of one page alone, for each of
    :data:`SIDE_BY_SIDE` (the baseline, the app with a scene in its kernel, the app as shipped),
    measured in turn."""
    from playwright.sync_api import sync_playwright

    chromium = B.find_chromium()
    env = {**os.environ, "BODYIMAGE_KERNEL_IDLE_TIMEOUT": "3600"}
    notebook = str(torch_notebook(OUT / "bench_classroom_torch.ipynb"))
    trips = {name: [] for name in SIDE_BY_SIDE}
    with contextlib.ExitStack() as stack, sync_playwright() as p:
        browser = B.launch(p, chromium)
        pages = {}
        for i, (name, flags) in enumerate(SIDE_BY_SIDE.items()):
            port = B.free_port()
            cmd = B.voila_command(port, "--max-pages", "2", *(notebook if f == "TORCH" else f for f in flags))
            stack.enter_context(
                B.serve(cmd, port, OUT / f"bench_classroom_side_{i}.log", env=env, timeout=120)
            )
            page = browser.new_page(viewport=VIEWPORT)
            page.goto(f"http://127.0.0.1:{port}/", timeout=300_000)
            B.wait_for_app(page, timeout=300)
            pages[name] = page
        for value in B.round_trip_values(changes):
            for name, page in pages.items():
                trips[name].append(
                    B.measure_round_trip(page, "RShoulderPitch", value, timeout=60)["round_trip"]
                )
                time.sleep(0.2)
        browser.close()
    out = {name: statistics.median(t) for name, t in trips.items()}
    for name, t in out.items():
        print(
            f"side by side, one page alone, median of {changes}: {name}: {1000 * t:.0f} ms "
            f"({t / out['torch']:.2f}x the baseline's)",
            flush=True,
        )
    return out


def summary(records: dict) -> dict:
    """Before (torch) against after (numpy), where both ran: the ratios, and the pages that 24 GiB
    would hold at each kernel's PSS, the render server's once (the system and Voila's server aside)."""
    out = {}
    for setup, r in records.items():
        out[setup] = {
            "pages_per_gib": r["pages_per_gib"],
            "pages_in_24_gib": int((24 * 1024 - r["shared_pss_mib"]) / r["kernel_pss_mib"]),
            "kernel_pss_mib": r["kernel_pss_mib"],
            "alone_ms": 1000 * r["alone_median_s"],
            "idle_ms": 1000 * r["idle_median_s"],
        }
    if len(records) == 2:
        before, after = records["torch"], records["numpy"]
        out["pages_per_gib_ratio"] = after["pages_per_gib"] / before["pages_per_gib"]
        out["pages_per_gib_rss_ratio"] = after["pages_per_gib_rss"] / before["pages_per_gib_rss"]
        out["alone_ratio"] = after["alone_median_s"] / before["alone_median_s"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pages", type=int, default=10, help="pages opened at once, each setup (default 10)")
    ap.add_argument("--changes", type=int, default=10, help="measured changes each time (default 10)")
    ap.add_argument("--busy", type=int, default=5, help="pages changing beside the measured one (default 5)")
    ap.add_argument(
        "--setup",
        nargs="+",
        choices=SETUPS,
        default=list(SETUPS),
        help="the kernels to measure: torch (the baseline, before numpy_net), numpy (the app); default both",
    )
    ap.add_argument(
        "--side-by-side",
        type=int,
        default=0,
        metavar="N",
        help="then N changes of one page alone on each setup's server, in turn (default 0: not done)",
    )
    args = ap.parse_args()
    records = {s: run(s, args.pages, args.changes, args.busy) for s in SETUPS if s in args.setup}
    result = {"setups": records, "summary": summary(records)}
    if args.side_by_side:
        result["side_by_side_s"] = side_by_side(args.side_by_side)
    s = result["summary"]
    for setup in records:
        print(
            f"{setup:5s}: {s[setup]['pages_per_gib']:.2f} pages per GiB (kernel PSS {s[setup]['kernel_pss_mib']:.0f} MiB; "
            f"24 GiB would hold {s[setup]['pages_in_24_gib']}); one page alone {s[setup]['alone_ms']:.0f} ms, "
            f"with the others idle {s[setup]['idle_ms']:.0f} ms"
        )
    if "pages_per_gib_ratio" in s:
        print(
            f"pages per GiB: {s['pages_per_gib_ratio']:.2f}x the baseline's ({s['pages_per_gib_rss_ratio']:.2f}x by "
            f"resident memory); one page alone: {s['alone_ratio']:.2f}x the baseline's round trip"
        )
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "bench_classroom.json").write_text(json.dumps(result, indent=1))
    print(f"wrote {OUT / 'bench_classroom.json'}")


if __name__ == "__main__":
    main()
