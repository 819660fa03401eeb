"""The explorer's speed: one slider change, in the kernel and from the browser's key press to the screen.

Run:  .venv/bin/python benchmarks/bench_explorer.py [--changes 20] [--no-browser] [--screenshot PATH]

1. In the kernel (no browser): the shipped model's explorer, ``--changes`` slider changes; the
   median time of one redraw of every panel (prediction, render of the truth, the PNGs).
2. In headless Chromium (Debian's, driven by Playwright), the Voila app of ``make explorer``:
   the start-up (Voila started -> the app on screen), then ``--changes`` changes typed into the
   RShoulderPitch entry box, each timed from the Enter key to the frame after the new predicted
   image and true render are decoded (the page's own clock). Target: median under 0.2 s.

Prints the figures and writes them to build/browser/bench_explorer.json; ``--screenshot`` saves a
picture of the app (docs/explorer.md's: docs/figures/explorer.png). The browser test
(tests/test_browser.py) makes the same measurement and writes build/browser/round_trip.json;
its last figure is printed too when present.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

from bodyimage_lite import runs
from bodyimage_lite.explorer import browser as B  # the tests drive the same pages (tests/test_browser.py)

OUT = runs.REPO_ROOT / "build" / "browser"


def in_kernel(n: int) -> dict:
    from bodyimage_lite.explorer import app

    t = time.perf_counter()
    explorer = app.build().explorer
    build_s = time.perf_counter() - t
    slider = explorer.ui.sliders["RShoulderPitch"]
    totals, predict, truth = [], [], []
    for v in B.round_trip_values(n):
        t = time.perf_counter()
        slider.value = v
        totals.append(time.perf_counter() - t)
        predict.append(explorer.timings.get("predict", 0.0))
        truth.append(explorer.timings.get("truth", 0.0))
    return {
        "build_s": build_s,
        "median_s": statistics.median(totals),
        "max_s": max(totals),
        "median_predict_s": statistics.median(predict),
        "median_truth_s": statistics.median(truth),
        "truth": explorer.truth_source.kind,
    }


def in_browser(n: int, screenshot: Path | None) -> dict:
    from playwright.sync_api import sync_playwright

    chromium = B.find_chromium()
    port = B.free_port()
    t0 = time.monotonic()
    with B.serve(B.voila_command(port), port, OUT / "bench_voila.log", timeout=120):
        with sync_playwright() as p:
            browser = B.launch(p, chromium)
            page = browser.new_page(viewport={"width": 1280, "height": 1500})
            page.goto(f"http://127.0.0.1:{port}/", timeout=120_000)
            B.wait_for_app(page, timeout=120)
            startup = time.monotonic() - t0
            if screenshot is not None:
                screenshot.parent.mkdir(parents=True, exist_ok=True)
                time.sleep(0.5)
                page.screenshot(path=str(screenshot), full_page=True)
            results = B.measure_round_trips(page, n)
            browser.close()
    return {"startup_s": startup, **B.summarise_round_trips(results), "results": results}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--changes", type=int, default=20, help="slider changes per measurement")
    ap.add_argument("--no-browser", action="store_true", help="only the in-kernel measurement")
    ap.add_argument("--screenshot", type=Path, help="save a picture of the app here (PNG)")
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    record = {"cpus": os.cpu_count(), "changes": args.changes}

    k = in_kernel(args.changes)
    record["kernel"] = k
    print(f"in the kernel ({k['truth']} truth), median of {args.changes} slider changes:")
    print(f"  one redraw of every panel   {1000 * k['median_s']:6.1f} ms (max {1000 * k['max_s']:.1f} ms)")
    print(f"    of which the prediction   {1000 * k['median_predict_s']:6.1f} ms")
    print(f"    of which the true render  {1000 * k['median_truth_s']:6.1f} ms")
    print(f"  building the explorer       {k['build_s']:6.1f} s (model, data, map, widgets)")

    if not args.no_browser:
        try:
            B.check_playwright()
            b = in_browser(args.changes, args.screenshot)
        except B.BrowserUnavailable as e:
            print(f"in the browser: not measured ({e})")
        else:
            record["browser"] = b
            ok = "under" if b["median_s"] < 0.2 else "OVER"
            print("in headless Chromium (the Voila app of `make explorer`):")
            print(f"  start-up, Voila started -> app on screen   {b['startup_s']:6.1f} s (target < 20 s)")
            print(
                f"  round trip, Enter -> new images painted    {1000 * b['median_s']:6.1f} ms median of "
                f"{b['changes']} ({ok} the 200 ms target; p90 {1000 * b['p90_s']:.0f} ms, max {1000 * b['max_s']:.0f} ms)"
            )
            for label, key in (
                ("Enter -> the kernel starts redrawing", "median_to_kernel_s"),
                ("the kernel's redraw", "median_in_kernel_s"),
                ("Enter -> the status line (sent last)", "median_to_status_s"),
            ):
                print(f"    {label:<40} {1000 * b[key]:6.1f} ms median")
            if args.screenshot:
                print(f"  screenshot: {args.screenshot}")
    test_file = OUT / "round_trip.json"
    if test_file.exists():
        t = json.loads(test_file.read_text())
        print(
            f"the browser test's last measurement ({test_file.relative_to(runs.REPO_ROOT)}): "
            f"{1000 * t['median_s']:.1f} ms median of {t['changes']}, start-up {t['startup_s']:.1f} s"
        )
    (OUT / "bench_explorer.json").write_text(json.dumps(record, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
