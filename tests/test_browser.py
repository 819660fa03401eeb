"""The explorer in a real headless browser: Debian's Chromium driven by Playwright.

- the Voila app (``make explorer``) loads and shows its sliders and every panel; typing an angle
  into a slider's readout, or dragging a slider, changes the predicted image and the true render,
  and the mask-match readout follows;
- the round trip from a slider change to the new images on screen, 20 changes, is measured and
  written to build/browser/round_trip.json (the benchmark prints the same measurement);
- lesson 06 opened in a real JupyterLab runs all its cells and renders the widget itself, not a
  text fallback such as "VBox(children=...)".

Chromium comes from Debian's packages: when it is missing the set-up installs it (root, apt-get);
where it cannot, these tests skip and say why. Screenshots and server logs go to build/browser/
(git-ignored), whether a test passes or fails.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
import sys
import time

import pytest

from bodyimage_lite import runs
from bodyimage_lite.explorer import browser as B

pytestmark = pytest.mark.browser

OUT = runs.REPO_ROOT / "build" / "browser"
STARTUP_LIMIT = 20.0  # seconds from starting Voila to the app on screen (the figure)
# How fast a slider change comes back (target: a median under 0.2 s) is benchmarks/bench_explorer.py's
# to say: these tests check that each change comes back, and write its times down.
N_CHANGES = 20
VIEWPORT = {"width": 1280, "height": 1500}


@pytest.fixture(scope="module")
def browser():
    try:
        B.check_playwright()
        chromium = B.find_chromium(install=True)
    except B.BrowserUnavailable as e:
        pytest.skip(f"no headless browser here: {e}")
    from playwright.sync_api import sync_playwright  # optional: the test skips without a browser

    OUT.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as p:
        b = B.launch(p, chromium)
        yield b
        b.close()


@contextlib.contextmanager
def screenshots(page, name: str):
    """Save build/browser/<name>.png when the block ends, passed or failed."""
    try:
        yield
    finally:
        with contextlib.suppress(Exception):
            page.screenshot(path=str(OUT / f"{name}.png"), full_page=True)


def _wait_until_quiet(page, quiet: float = 0.8, timeout: float = 20) -> None:
    """Until the status line's update count has not moved for ``quiet`` seconds (a drag's last updates)."""
    deadline = time.monotonic() + timeout
    last, since = B.update_count(page), time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(0.1)
        now = B.update_count(page)
        if now != last:
            last, since = now, time.monotonic()
        elif time.monotonic() - since >= quiet:
            return


def _number(text: str) -> float:
    return float(text.strip().replace("\u2212", "-"))  # the readout writes a minus sign


@pytest.fixture(scope="class")
def app(browser):
    """The app served by Voila on a free port, open in a page: (page, startup seconds, page errors)."""
    port = B.free_port()
    t0 = time.monotonic()
    with B.serve(B.voila_command(port), port, OUT / "voila.log", timeout=120):
        page = browser.new_page(viewport=VIEWPORT)
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        with screenshots(page, "app_start"):
            page.goto(f"http://127.0.0.1:{port}/", timeout=120_000)
            B.wait_for_app(page, timeout=120)
        startup = time.monotonic() - t0
        (OUT / "startup.json").write_text(json.dumps({"seconds": startup}, indent=1))
        yield page, startup, errors
        page.close()


RELOADS = 10
IDLE_TIMEOUT = 20  # seconds: the app's culling of a kernel without a page, shortened for the test


def test_reloading_or_closing_the_page_leaves_no_kernel_behind(browser):
    """Each page load starts a kernel (about 440 MB); a reload or a closed tab must shut the old one
    down (the page's shutdown request), so the kernels stay bounded however often students reload."""
    port = B.free_port()
    env = {**os.environ, "BODYIMAGE_KERNEL_IDLE_TIMEOUT": str(IDLE_TIMEOUT)}
    with B.serve(B.voila_command(port), port, OUT / "voila_reloads.log", env=env, timeout=120) as server:
        page = browser.new_page(viewport=VIEWPORT)
        counts, memory = [], []
        for _ in range(RELOADS):
            page.goto(f"http://127.0.0.1:{port}/", timeout=120_000)
            B.wait_for_app(page, timeout=120)
            alive = B.kernels(server)
            counts.append(len(alive))
            memory.append(B.kernels_memory(alive))
        # A closed tab: a real browser's goodbye (the shutdown beacon) may not come from headless
        # Chromium, so what is tested here is the backstop, a kernel without a page culled.
        page.close(run_before_unload=True)
        deadline = time.monotonic() + 3 * IDLE_TIMEOUT
        while B.kernels(server) and time.monotonic() < deadline:
            time.sleep(0.5)
        left = len(B.kernels(server))
    (OUT / "reloads.json").write_text(json.dumps({"kernels": counts, "kernel_bytes": memory, "left": left}))
    # the new page's kernel, and the old one for the moment its shutdown takes
    assert max(counts) <= 2, f"kernels after each of {RELOADS} loads: {counts}"
    assert max(memory) <= 2 * 1.5 * 2**30, f"kernels' memory after each load (bytes): {memory}"
    assert left == 0, f"{left} kernel(s) still running {3 * IDLE_TIMEOUT} s after the page was closed"


def test_a_full_server_says_so_and_serves_again_when_a_page_closes(browser):
    """One page more than --max-pages gets a page saying the explorer is full and what to do; once the
    first page is gone (closed, its kernel culled), a reload gets the explorer."""
    port = B.free_port()
    env = {**os.environ, "BODYIMAGE_KERNEL_IDLE_TIMEOUT": str(IDLE_TIMEOUT)}
    cmd = B.voila_command(port, "--max-pages", "1")
    with B.serve(cmd, port, OUT / "voila_full.log", env=env, timeout=120) as server:
        first, second = browser.new_page(viewport=VIEWPORT), browser.new_page(viewport=VIEWPORT)
        first.goto(f"http://127.0.0.1:{port}/", timeout=120_000)
        B.wait_for_app(first, timeout=120)
        reply = second.goto(f"http://127.0.0.1:{port}/", timeout=120_000)
        text = second.inner_text("body")
        second.screenshot(path=str(OUT / "explorer_full.png"))
        assert reply.status == 503 and "The explorer is full: 1 page is open" in text, text[:500]
        assert "Close an explorer tab" in text and "then reload this page" in text and "Traceback" not in text
        assert len(B.kernels(server)) == 1
        first.close(run_before_unload=True)
        deadline = time.monotonic() + 3 * IDLE_TIMEOUT
        while B.kernels(server) and time.monotonic() < deadline:
            time.sleep(0.5)
        # the kernel's process ends a moment before its manager lets go of it: reload, as a student would
        for _ in range(20):
            if second.goto(f"http://127.0.0.1:{port}/", timeout=120_000).status != 503:
                break
            time.sleep(1)
        B.wait_for_app(second, timeout=120)
        second.close()


class TestVoilaApp:
    def test_app_starts_and_shows_the_sliders_and_every_panel(self, app):
        page, startup, errors = app
        with screenshots(page, "app_loaded"):
            assert startup < STARTUP_LIMIT, f"the app took {startup:.1f} s to show (limit {STARTUP_LIMIT} s)"
            for joint in ("RShoulderPitch", "RShoulderRoll", "RElbowRoll", "RElbowYaw"):
                assert page.locator(f".bi-joint-{joint} .bi-entry input").is_visible(), joint
            # the slider starts at the shipped model's T
            shipped_t = runs.load_threshold(runs.model_path("pretrained"))["threshold"]
            assert _number(page.locator(".bi-threshold .widget-readout").inner_text()) == round(shipped_t, 3)
            for sel in B.PANEL_SELECTORS:
                img = page.locator(sel)
                assert img.is_visible(), sel
                assert img.evaluate("e => e.naturalWidth") > 0, sel
            assert "%" in B.readout_text(page, "mask_match") and "rad" in B.readout_text(page, "nearest")
            # every colour in the page has a legend
            legends = {
                ".bi-mask-legend": ("all three are body", "none is", "only R is"),
                ".bi-posture-legend": ("upper arm", "forearm", "hand", "camera", "nearest training posture"),
                ".bi-explorer": ("correct: world", "correct: body", "missed", "extra"),
            }
            for where, words in legends.items():
                text = page.inner_text(where)
                assert all(w in text for w in words), (where, text[:300])
            assert page.locator(".bi-map button").count() == 13 * 13
            assert page.locator(".bi-colour-bar .bi-t-marker").count() == 1
            assert "correct: body" in page.inner_text(".bi-explorer") and "missed" in page.inner_text(
                ".bi-explorer"
            )
            body = page.inner_text("body")
            assert "Box(children" not in body and "Traceback" not in body
            assert not errors, errors

    def test_typing_an_angle_or_dragging_a_slider_changes_prediction_truth_and_scores(self, app):
        page, _, _ = app
        with screenshots(page, "app_after_changes"):
            before, mask_before = B.panel_digests(page), B.readout_text(page, "mask_match")
            count = B.update_count(page)
            B.set_slider_by_typing(page, "RShoulderPitch", -0.3)
            page.wait_for_function(
                f"() => +document.querySelector('.bi-status .bi-update').dataset.count > {count}"
            )
            _wait_until_quiet(page, quiet=0.3)
            after = B.panel_digests(page)
            assert after[".bi-panel-image"] != before[".bi-panel-image"], "the predicted image did not change"
            assert after[".bi-panel-render"] != before[".bi-panel-render"], "the true render did not change"
            assert after[".bi-panel-posture"] != before[".bi-panel-posture"]
            assert B.readout_text(page, "mask_match") != mask_before
            assert B.joint_value(page, "RShoulderPitch") == -0.3
            # drag the RElbowYaw handle to the right
            handle = page.locator(".bi-joint-RElbowYaw .noUi-handle")
            box = handle.bounding_box()
            count, before = B.update_count(page), after
            page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
            page.mouse.down()
            for dx in range(10, 70, 10):
                page.mouse.move(box["x"] + box["width"] / 2 + dx, box["y"] + box["height"] / 2)
                time.sleep(0.05)
            page.mouse.up()
            _wait_until_quiet(page)
            assert B.update_count(page) > count
            assert B.joint_value(page, "RElbowYaw") > 0.1
            after = B.panel_digests(page)
            assert after[".bi-panel-image"] != before[".bi-panel-image"]
            assert after[".bi-panel-render"] != before[".bi-panel-render"]

    def test_typed_angles_are_checked_a_comma_is_a_point_and_play_starts_where_the_arm_is(self, app):
        page, _, _ = app
        _wait_until_quiet(page, quiet=0.3)
        with screenshots(page, "app_entry"):
            entry = page.locator(".bi-joint-RShoulderPitch .bi-entry input")
            error = ".bi-joint-RShoulderPitch .bi-entry-error"
            count = B.update_count(page)
            B.set_slider_by_typing(page, "RShoulderPitch", -0.3)
            _wait_until_quiet(page, quiet=0.5)
            before = B.update_count(page)
            assert before > count or B.joint_value(page, "RShoulderPitch") == -0.3
            for typed, said in (("9", "9 rad is outside RShoulderPitch's range"), ("abc", "is not a number")):
                entry.fill(typed)
                entry.press("Enter")
                page.wait_for_function(
                    "([sel, said]) => document.querySelector(sel).innerText.includes(said)", arg=[error, said]
                )
                assert B.joint_value(page, "RShoulderPitch") == -0.3  # the box shows the posture again
            assert "to" in page.inner_text(".bi-joint-RShoulderPitch .bi-range")  # the joint's range
            time.sleep(0.5)
            assert B.update_count(page) == before  # a refused value redraws nothing
            entry.fill("-0,5")  # a decimal comma
            entry.press("Enter")
            page.wait_for_function(
                f"() => +document.querySelector('.bi-status .bi-update').dataset.count > {before}"
            )
            assert B.joint_value(page, "RShoulderPitch") == -0.5 and page.inner_text(error).strip() == ""
            count = B.update_count(page)
            page.locator(".bi-play button").first.click()  # play: sweeps RShoulderPitch from -0.5
            page.wait_for_function(
                f"() => +document.querySelector('.bi-status .bi-update').dataset.count >= {count + 2}",
                timeout=30_000,
            )
            page.locator(".bi-play button").nth(1).click()
            _wait_until_quiet(page)
            stopped = B.joint_value(page, "RShoulderPitch")
            assert -0.5 < stopped <= 1.0, (
                f"play should go on from -0.5, not from the range's start: {stopped}"
            )
            time.sleep(1.0)
            assert B.joint_value(page, "RShoulderPitch") == stopped  # stopping keeps the posture

    def test_the_map_is_recomputed_only_when_asked(self, app):
        page, _, _ = app
        _wait_until_quiet(page, quiet=0.3)
        with screenshots(page, "app_map_request"):
            assert "colour: body fraction" in page.inner_text(".bi-map-legend")
            page.select_option(".bi-map-colour select", "mask match")
            page.wait_for_function(
                "() => document.querySelector('.bi-readout-map_note').innerText.includes('update map')"
            )
            time.sleep(1.0)
            assert "colour: body fraction" in page.inner_text(".bi-map-legend")  # not recomputed yet
            page.click(".bi-update-map")
            page.wait_for_function(
                "() => document.querySelector('.bi-map-legend').innerText.includes('colour: mask match')",
                timeout=60_000,
            )
            assert "update map" not in page.inner_text(".bi-readout-map_note")
            page.select_option(".bi-map-colour select", "body fraction")  # as the other tests expect it
            page.click(".bi-update-map")
            page.wait_for_function(
                "() => document.querySelector('.bi-map-legend').innerText.includes('colour: body fraction')",
                timeout=60_000,
            )

    def test_worst_sample_map_cell_and_play_move_the_posture(self, app):
        page, _, _ = app
        _wait_until_quiet(page, quiet=0.3)
        with screenshots(page, "app_controls"):
            count = B.update_count(page)
            page.click(".bi-worst")
            page.wait_for_function(
                f"() => +document.querySelector('.bi-status .bi-update').dataset.count > {count}"
            )
            worst = B.readout_text(page, "worst")  # among the frames that show the arm, not almost empty ones
            assert "the worst of the" in worst and "where the arm covers at least 2 % of the image" in worst
            count = B.update_count(page)
            page.click(".bi-empty")  # the (almost) empty frames, on their own
            page.wait_for_function(
                f"() => +document.querySelector('.bi-status .bi-update').dataset.count > {count}"
            )
            empty = B.readout_text(page, "worst")
            assert "empty frames: the arm covers" in empty and "leaves these out" in empty
            count = B.update_count(page)
            page.click(".bi-cell-0-0")  # top left: RShoulderPitch at its lowest, RShoulderRoll at its highest
            page.wait_for_function(
                f"() => +document.querySelector('.bi-status .bi-update').dataset.count > {count}"
            )
            assert B.joint_value(page, "RShoulderPitch") == -1.0
            assert B.joint_value(page, "RShoulderRoll") == 0.0
            assert page.inner_text(".bi-cell-0-0").strip() == "●"
            count = B.update_count(page)
            page.locator(".bi-play button").first.click()  # play: sweeps RShoulderPitch
            page.wait_for_function(
                f"() => +document.querySelector('.bi-status .bi-update').dataset.count >= {count + 3}",
                timeout=30_000,
            )
            page.locator(".bi-play button").nth(1).click()  # stop
            _wait_until_quiet(page)

    def test_each_slider_change_paints_new_images(self, app):
        """20 changes typed into a joint's entry box: each one ends with a new predicted image and true
        render decoded and painted (``browser.measure_round_trip`` waits for both and fails when they
        do not come), and the entry box shows the last value. The times are printed and written to
        build/browser/round_trip.json; whether they meet the 0.2 s target is the benchmark's question
        (benchmarks/bench_explorer.py), since a shared machine's load is not the app's speed."""
        page, startup, _ = app
        _wait_until_quiet(page)
        with screenshots(page, "app_round_trip"):
            results = B.measure_round_trips(page, N_CHANGES)
        summary = B.summarise_round_trips(results)
        record = {
            "what": "Enter in a slider's readout -> new predicted image and true render decoded and painted",
            "measured_by": "tests/test_browser.py",
            **summary,
            "startup_s": startup,
            "cpus": os.cpu_count(),
            "results": results,
        }
        (OUT / "round_trip.json").write_text(json.dumps(record, indent=1))
        print(
            f"\nround trip, median of {N_CHANGES}: {1000 * summary['median_s']:.0f} ms "
            f"(max {1000 * summary['max_s']:.0f} ms; the target of 0.2 s is benchmarks/bench_explorer.py's)"
        )
        assert [r["value"] for r in results] == B.round_trip_values(N_CHANGES)
        assert all(r["round_trip"] > 0 and r["to_status"] <= r["round_trip"] for r in results), results
        assert B.joint_value(page, "RShoulderPitch") == pytest.approx(results[-1]["value"], abs=0.005)


# --- lesson 06 in JupyterLab ------------------------------------------------------------------------
_KERNEL_IDLE_JS = """() => {
  const w = window.jupyterapp && window.jupyterapp.shell.currentWidget;
  const k = w && w.sessionContext && w.sessionContext.session && w.sessionContext.session.kernel;
  return !!k && k.status === 'idle';
}"""
_CELLS_JS = """() => Array.from(window.jupyterapp.shell.currentWidget.content.model.cells)
  .filter(c => c.type === 'code')
  .map(c => ({count: c.executionCount, outputs: c.outputs.toJSON()}))"""


def test_lesson_06_runs_in_jupyterlab_and_renders_the_explorer(browser, tmp_path):
    lesson = runs.REPO_ROOT / "notebooks" / "06_motor_space_explorer.ipynb"
    root = tmp_path / "lab"
    root.mkdir()
    shutil.copy(lesson, root / lesson.name)  # a copy: JupyterLab may save what it runs
    settings = tmp_path / "settings" / "@jupyterlab"
    for ext, name, value in (
        ("apputils-extension", "notification", {"fetchNews": "false", "checkForUpdates": False}),
        ("notebook-extension", "tracker", {"windowingMode": "none"}),  # every cell in the page
    ):
        (settings / ext).mkdir(parents=True)
        (settings / ext / f"{name}.jupyterlab-settings").write_text(json.dumps(value))
    env = {
        **os.environ,
        "BODYIMAGE_FAST": os.environ.get("BODYIMAGE_FAST", "1"),
        "JUPYTER_CONFIG_DIR": str(tmp_path / "config"),
        "JUPYTERLAB_SETTINGS_DIR": str(tmp_path / "settings"),
        "JUPYTERLAB_WORKSPACES_DIR": str(tmp_path / "workspaces"),
        "JUPYTER_RUNTIME_DIR": str(tmp_path / "runtime"),
    }
    port, token = B.free_port(), secrets.token_hex(16)
    cmd = [
        sys.executable,
        "-m",
        "jupyter",
        "lab",
        "--no-browser",
        f"--port={port}",
        "--ServerApp.ip=127.0.0.1",
        f"--IdentityProvider.token={token}",
        f"--ServerApp.root_dir={root}",
        "--LabApp.expose_app_in_browser=True",
    ]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-root")
    with B.serve(cmd, port, OUT / "jupyterlab.log", env=env, timeout=120):
        page = browser.new_page(viewport={"width": 1400, "height": 2200})  # the whole widget in view
        with screenshots(page, "lesson06_jupyterlab"):
            page.goto(f"http://127.0.0.1:{port}/lab/tree/{lesson.name}?token={token}", timeout=120_000)
            page.wait_for_function(_KERNEL_IDLE_JS, timeout=180_000, polling=250)
            page.evaluate(
                """async () => {
                  await window.jupyterapp.commands.execute('notebook:clear-all-cell-outputs');
                  await window.jupyterapp.commands.execute('notebook:run-all-cells');
                }"""
            )
            page.wait_for_function(
                f"() => ({_CELLS_JS})().every(c => c.count !== null)", timeout=600_000, polling=500
            )
            page.wait_for_function(_KERNEL_IDLE_JS, timeout=120_000, polling=250)
            cells = page.evaluate(_CELLS_JS)
            errors = [o for c in cells for o in c["outputs"] if o["output_type"] == "error"]
            assert not errors, f"a cell failed: {errors[0].get('ename')}: {errors[0].get('evalue')}"
            widget = page.locator(".jp-OutputArea-output .bi-explorer")
            widget.wait_for(state="visible", timeout=60_000)
            assert widget.count() == 1
            assert widget.locator(".bi-joint .bi-entry input").count() == 4
            assert widget.locator(".bi-panel-image").evaluate("e => e.naturalWidth") > 0
            assert widget.locator(".bi-panel-render").evaluate("e => e.naturalWidth") > 0
            shown = page.locator(".jp-OutputArea-output").all_inner_texts()
            assert not [t for t in shown if "Box(children=" in t], "a widget was shown as text"
            widget.screenshot(path=str(OUT / "lesson06_widget.png"))


# --- getting a browser (no browser needed) ----------------------------------------------------------
def _no_chromium(monkeypatch):
    monkeypatch.setattr(B.shutil, "which", lambda name: None if name == "chromium" else "/usr/bin/" + name)
    monkeypatch.setattr(B, "CHROMIUM", "/nonexistent/chromium")


def test_without_chromium_and_root_the_reason_says_how_to_install(monkeypatch):
    _no_chromium(monkeypatch)
    with pytest.raises(B.BrowserUnavailable, match="not installed: apt-get install -y chromium"):
        B.find_chromium(install=False)
    monkeypatch.setattr(B.os, "geteuid", lambda: 1000)
    with pytest.raises(B.BrowserUnavailable, match="needs root"):
        B.find_chromium(install=True)


def test_a_failed_apt_get_is_a_reason_to_skip_not_a_crash(monkeypatch):
    _no_chromium(monkeypatch)
    monkeypatch.setattr(B.os, "geteuid", lambda: 0)
    calls = []

    def fake_run(cmd, **kw):
        calls.append(cmd)
        return B.subprocess.CompletedProcess(cmd, 100, "", "E: Unable to locate package chromium")

    monkeypatch.setattr(B.subprocess, "run", fake_run)
    with pytest.raises(B.BrowserUnavailable, match=r"apt-get update -qq exited 100.*Unable to locate"):
        B.find_chromium(install=True)
    assert calls == [["apt-get", "update", "-qq"]]
