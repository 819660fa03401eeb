"""How many students one server serves: the explorer app with many pages open at once.

Run:  .venv/bin/python benchmarks/bench_classroom.py [--pages 30] [--changes 10] [--busy 5]

Starts the Voila app of ``make explorer`` (``--max-pages`` one above ``--pages``), opens ``--pages``
pages one after another in headless Chromium (Debian's, driven by Playwright, as the browser tests
do), and after each records the time the page took to show the explorer, the number of kernels,
their memory together and the machine's memory in use. Then, with every page open, it times
``--changes`` changes on the first page (from the Enter key to the new images on screen, as
bench_explorer.py), first with the other pages idle, then with ``--busy`` other pages changing a joint
just before each measured change (their kernels computing at the same time). The baseline, measured
in the same run, is the first page alone before the others open.

Prints the figures and writes them to build/browser/bench_classroom.json (docs/teaching.md, "A
shared server for the explorer", cites them).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import psutil

from bodyimage_lite import hardware, runs

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import browser_harness as B

OUT = runs.REPO_ROOT / "build" / "browser"
VIEWPORT = {"width": 1280, "height": 1500}


def _trips(page, n: int, others=(), value_of=lambda k: 0.3) -> float:
    """The median round trip (s) of ``n`` changes on ``page``; before each, every page in ``others``
    gets a change too, not waited for (its kernel computes while the measured one does)."""
    trips = []
    for k, value in enumerate(B.round_trip_values(n)):
        for j, other in enumerate(others):
            B.set_slider_by_typing(other, "RElbowYaw", round(((k + j) % 9 - 4) * 0.2, 2))
        trips.append(B.measure_round_trip(page, "RShoulderPitch", value, timeout=60)["round_trip"])
        time.sleep(0.2)
    return statistics.median(trips)


def run(pages: int, changes: int, busy: int) -> dict:
    from playwright.sync_api import sync_playwright

    chromium = B.find_chromium()
    port = B.free_port()
    env = {**os.environ, "BODYIMAGE_KERNEL_IDLE_TIMEOUT": "3600"}
    cmd = B.voila_command(port, "--max-pages", str(pages + 1))
    record = {"pages": [], "cpu": hardware.cpu().model, "cores": os.cpu_count()}
    with B.serve(cmd, port, OUT / "bench_classroom.log", env=env, timeout=120) as server:
        with sync_playwright() as p:
            browser = B.launch(p, chromium)
            opened = []
            for i in range(pages):
                page = browser.new_page(viewport=VIEWPORT)
                t = time.monotonic()
                page.goto(f"http://127.0.0.1:{port}/", timeout=300_000)
                B.wait_for_app(page, timeout=300)
                kernels = B.kernels(server)
                row = {
                    "page": i + 1,
                    "load_s": time.monotonic() - t,
                    "kernels": len(kernels),
                    "kernel_bytes": B.kernels_memory(kernels),
                    "machine_used_bytes": psutil.virtual_memory().used,
                }
                record["pages"].append(row)
                print(
                    f"page {i + 1:2d}: on screen in {row['load_s']:.1f} s; {row['kernels']} kernels, "
                    f"{row['kernel_bytes'] / 2**30:.2f} GiB together; machine {row['machine_used_bytes'] / 2**30:.1f} GiB used",
                    flush=True,
                )
                opened.append(page)
                if i == 0:
                    record["alone_median_s"] = _trips(page, changes)
                    print(
                        f"one page alone: median round trip {1000 * record['alone_median_s']:.0f} ms",
                        flush=True,
                    )
            record["idle_median_s"] = _trips(opened[0], changes)
            record["busy"] = min(busy, pages - 1)
            record["busy_median_s"] = _trips(opened[0], changes, opened[1 : 1 + record["busy"]])
            browser.close()
    last = record["pages"][-1]
    print(
        f"\n{pages} pages open: {last['kernels']} kernels, {last['kernel_bytes'] / 2**30:.1f} GiB together "
        f"({last['kernel_bytes'] / max(last['kernels'], 1) / 2**20:.0f} MiB each); "
        f"page load {min(r['load_s'] for r in record['pages']):.1f}-{max(r['load_s'] for r in record['pages']):.1f} s"
    )
    print(
        f"round trip, median of {changes}: {1000 * record['alone_median_s']:.0f} ms alone (baseline), "
        f"{1000 * record['idle_median_s']:.0f} ms with {pages - 1} idle pages beside it "
        f"({record['idle_median_s'] / record['alone_median_s']:.2f}x), "
        f"{1000 * record['busy_median_s']:.0f} ms with {record['busy']} pages changing at the same time "
        f"({record['busy_median_s'] / record['alone_median_s']:.2f}x)"
    )
    return record


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pages", type=int, default=30, help="pages opened at once (default 30)")
    ap.add_argument("--changes", type=int, default=10, help="measured changes each time (default 10)")
    ap.add_argument("--busy", type=int, default=5, help="pages changing beside the measured one (default 5)")
    args = ap.parse_args()
    record = run(args.pages, args.changes, args.busy)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "bench_classroom.json").write_text(json.dumps(record, indent=1))
    print(f"wrote {OUT / 'bench_classroom.json'}")


if __name__ == "__main__":
    main()
