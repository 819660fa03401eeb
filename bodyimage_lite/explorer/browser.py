"""Driving the explorer in a real headless browser: Debian's Chromium under Playwright.

Used by ``tests/test_browser.py``, ``benchmarks/bench_explorer.py`` and ``benchmarks/bench_classroom.py``
(``from bodyimage_lite.explorer import browser``); nothing the explorer runs imports it:

- :func:`find_chromium` finds ``/usr/bin/chromium`` (and, asked to, installs Debian's package with
  apt-get as root); :func:`launch` starts it headless with the flags a closed network needs;
- :func:`serve` runs a server (Voila, JupyterLab) on a free local port and stops it;
- :func:`wait_for_app` waits until the explorer's sliders (one per joint of the model) and every
  panel are on the page;
- :func:`measure_round_trip` types an angle into a slider's readout, presses Enter and times how
  long until the new predicted image and true render are decoded and painted.

Playwright never downloads a browser here: it is given Chromium's path.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
# Without the background-networking flags Chromium keeps dialling out, which a closed network refuses.
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# The panels a change of posture must redraw (the truth panel only when the truth is the render).
MUST_CHANGE = (".bi-panel-image", ".bi-panel-render")


class BrowserUnavailable(RuntimeError):
    """No headless browser can be had here; the message says why and how to get one."""


def find_chromium(install: bool = False, timeout: float = 900) -> str:
    """The path of Debian's Chromium; with ``install``, apt-get installs it when missing (root only).

    Raises :class:`BrowserUnavailable` with the reason when there is none.
    """
    for path in (shutil.which("chromium"), CHROMIUM):
        if path and Path(path).exists():
            return path
    how = "apt-get install -y chromium (Debian's package, as root)"
    if not install:
        raise BrowserUnavailable(f"Chromium is not installed: {how}")
    if not hasattr(os, "geteuid") or os.geteuid() != 0:
        raise BrowserUnavailable(f"Chromium is not installed and installing it needs root: {how}")
    if shutil.which("apt-get") is None:
        raise BrowserUnavailable("Chromium is not installed and there is no apt-get to install it with")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    log = []
    for cmd in (["apt-get", "update", "-qq"], ["apt-get", "install", "-y", "-qq", "chromium"]):
        try:
            r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
        except (OSError, subprocess.TimeoutExpired) as e:
            raise BrowserUnavailable(f"installing Chromium failed ({' '.join(cmd)}: {e})") from None
        log.append(r.stdout[-2000:] + r.stderr[-2000:])
        if r.returncode != 0:
            raise BrowserUnavailable(
                f"installing Chromium failed ({' '.join(cmd)} exited {r.returncode}): {log[-1][-600:]}"
            )
    if not Path(CHROMIUM).exists():
        raise BrowserUnavailable(f"apt-get installed chromium but {CHROMIUM} is not there")
    return CHROMIUM


def check_playwright() -> None:
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        raise BrowserUnavailable(
            "Playwright for Python is not installed (it is pinned in environment.txt)"
        ) from None


def launch(playwright, chromium: str | None = None):
    """Headless Chromium (Playwright gives it a fresh temporary profile each launch)."""
    return playwright.chromium.launch(
        executable_path=chromium or find_chromium(), headless=True, args=CHROMIUM_ARGS
    )


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _port_open(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


@contextlib.contextmanager
def serve(cmd, port: int, log_path, env=None, cwd=None, timeout: float = 90):
    """Run ``cmd`` (a server that listens on ``port``), wait until the port accepts connections,
    yield the process; then stop it (its whole process group: the server's kernels too).

    Only a TCP connection probes readiness: a request to Voila's page would start a kernel.
    """
    log_path = Path(log_path)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(
            cmd, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=cwd, start_new_session=True
        )
        try:
            deadline = time.monotonic() + timeout
            while not _port_open(port):
                if proc.poll() is not None:
                    raise RuntimeError(f"{cmd[0]} exited with {proc.returncode}: {_tail(log_path)}")
                if time.monotonic() > deadline:
                    raise RuntimeError(
                        f"{' '.join(map(str, cmd))} did not listen on {port} in {timeout:.0f} s: {_tail(log_path)}"
                    )
                time.sleep(0.1)
            yield proc
        finally:
            _stop(proc)


def _tail(path, n: int = 3000) -> str:
    with contextlib.suppress(OSError):
        return Path(path).read_text(errors="replace")[-n:]
    return ""


def _stop(proc) -> None:
    if proc.poll() is not None:
        return
    if os.name == "nt":  # no process groups: taskkill ends the server and its kernels (/T)
        subprocess.run(["taskkill", "/PID", str(proc.pid), "/T", "/F"], capture_output=True)
        proc.wait(10)
        return
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)  # the group this Popen started (start_new_session)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)


def kernels(server) -> list:
    """The kernel processes (psutil.Process) a server (a Popen) has started and still runs."""
    import psutil  # a test and benchmark tool: the explorer itself runs without it

    children = psutil.Process(server.pid).children(recursive=True)
    out = []
    for c in children:
        with contextlib.suppress(psutil.Error):
            if "ipykernel" in " ".join(c.cmdline()):
                out.append(c)
    return out


def kernels_memory(procs) -> int:
    """The resident memory (bytes) of these processes together (one that has exited counts 0)."""
    import psutil  # as in kernels

    total = 0
    for p in procs:
        with contextlib.suppress(psutil.Error):
            total += p.memory_info().rss
    return total


def voila_command(port: int, *extra: str) -> list[str]:
    """The command ``make explorer`` runs, on ``port`` (``extra``: more of its flags)."""
    return [sys.executable, "-m", "bodyimage_lite.explorer.app", "--port", str(port), *extra]


# --- in the page ---------------------------------------------------------------------------------
PANEL_SELECTORS = tuple(
    f".bi-panel-{n}"
    for n in ("image", "error", "mask", "masked", "render", "true_mask", "agreement", "posture")
)

# The status line's data-joints is the model's joint count (4, or 6 for a ``head`` model): every
# slider must be there, not just the first few Voila has drawn.
_READY_JS = """({panels, joints}) => {
  const imgs = panels.map(s => document.querySelector(s));
  const sliders = document.querySelectorAll('.bi-joint .bi-entry input');
  const status = document.querySelector('.bi-status .bi-update');
  const want = joints === null ? (status ? +status.dataset.joints : NaN) : joints;
  return status !== null && sliders.length === want &&
         imgs.every(i => i && i.getAttribute('src') && i.complete && i.naturalWidth > 0);
}"""


def wait_for_app(page, timeout: float = 120, n_joints: int | None = None) -> float:
    """Wait until the explorer shows its joint sliders (``n_joints`` of them; None: as many as the
    model has joints, which the status line says), the status line and every panel (decoded);
    returns the seconds waited."""
    t = time.monotonic()
    arg = {"panels": list(PANEL_SELECTORS), "joints": None if n_joints is None else int(n_joints)}
    page.wait_for_function(_READY_JS, arg=arg, timeout=timeout * 1000, polling=100)
    return time.monotonic() - t


def update_count(page) -> int:
    return int(page.eval_on_selector(".bi-status .bi-update", "e => e.dataset.count"))


# Armed before the key press: records when Enter goes down (capture phase) and, by a
# MutationObserver, when the status line's update count passes `count` and each panel of `must`
# gets a new image; then waits for those images to decode and for the next frame.
_ARM_JS = """({count, must, timeoutMs}) => {
  const bi = window.__bi || (window.__bi = {});
  if (!bi.listening) {
    document.addEventListener('keydown', e => { if (e.key === 'Enter') bi.t0 = performance.now(); }, true);
    bi.listening = true;
  }
  bi.t0 = null;
  const before = must.map(s => document.querySelector(s).getAttribute('src'));
  bi.done = new Promise((resolve, reject) => {
    let tStatus = null, finished = false;
    const tImg = {};
    const timer = setTimeout(() => { finished = true; obs.disconnect();
      reject(new Error('no update within ' + timeoutMs + ' ms: ' + JSON.stringify({tStatus, tImg}))); }, timeoutMs);
    const check = () => {
      if (finished) return;
      const now = performance.now();
      const st = document.querySelector('.bi-status .bi-update');
      if (tStatus === null && st && +st.dataset.count > count) tStatus = now;
      must.forEach((s, i) => {
        if (!(s in tImg) && document.querySelector(s).getAttribute('src') !== before[i]) tImg[s] = now;
      });
      if (tStatus === null || Object.keys(tImg).length < must.length) return;
      finished = true; obs.disconnect(); clearTimeout(timer);
      Promise.all(must.map(s => document.querySelector(s).decode().catch(() => null))).then(() => {
        const tDecoded = performance.now();
        const st = document.querySelector('.bi-status .bi-update');
        requestAnimationFrame(() => setTimeout(() => resolve({t0: bi.t0, tStatus, tImg, tDecoded,
          tPainted: performance.now(), count: +st.dataset.count, origin: performance.timeOrigin,
          kernelStart: +st.dataset.kernelStart, kernelEnd: +st.dataset.kernelEnd}), 0));
      });
    };
    const obs = new MutationObserver(check);
    obs.observe(document.body, {subtree: true, childList: true, attributes: true, characterData: true});
  });
}"""


def set_slider_by_typing(page, joint: str, value: float) -> None:
    """Type ``value`` into ``joint``'s entry box and press Enter (as a student would)."""
    readout = page.locator(f".bi-joint-{joint} .bi-entry input")
    readout.fill(f"{value:.2f}")
    readout.press("Enter")


def measure_round_trip(page, joint: str, value: float, must=MUST_CHANGE, timeout: float = 15) -> dict:
    """Set ``joint`` to ``value`` by its entry box and time it: seconds from the Enter key to the
    frame after the new images of ``must`` are decoded (``round_trip``), and to the status line's
    update (``to_status``), as the page's own clock (performance.now) measures them."""
    count = update_count(page)
    readout = page.locator(f".bi-joint-{joint} .bi-entry input")
    readout.fill(f"{value:.2f}")
    page.evaluate(_ARM_JS, {"count": count, "must": list(must), "timeoutMs": int(timeout * 1000)})
    readout.press("Enter")
    r = page.evaluate("window.__bi.done")
    if r["t0"] is None:
        raise RuntimeError("the Enter key was not seen by the page")
    return {
        "joint": joint,
        "value": value,
        "round_trip": (r["tPainted"] - r["t0"]) / 1000,
        "to_status": (r["tStatus"] - r["t0"]) / 1000,
        "to_images": {k: (v - r["t0"]) / 1000 for k, v in r["tImg"].items()},
        "count": r["count"],
        # the same machine's wall clock in the kernel: Enter -> the kernel starts redrawing -> done
        "to_kernel": (r["kernelStart"] - r["origin"] - r["t0"]) / 1000,
        "in_kernel": (r["kernelEnd"] - r["kernelStart"]) / 1000,
    }


def panel_digests(page, panels=PANEL_SELECTORS) -> dict:
    """{selector: SHA-256 of the image bytes the panel shows} (fetched from its blob URL)."""
    return page.evaluate(
        """async (panels) => {
          const out = {};
          for (const s of panels) {
            const img = document.querySelector(s);
            const buf = await (await fetch(img.getAttribute('src'))).arrayBuffer();
            const h = await crypto.subtle.digest('SHA-256', buf);
            out[s] = Array.from(new Uint8Array(h)).map(b => b.toString(16).padStart(2, '0')).join('');
          }
          return out;
        }""",
        list(panels),
    )


def readout_text(page, name: str) -> str:
    return page.inner_text(f".bi-readout-{name}")


def round_trip_values(n: int = 20) -> list[float]:
    """``n`` RShoulderPitch angles (rad) at which the arm is in view at the reference posture (so the
    true render changes at every step), in an order of long moves (7 steps of 20 forward, or 13 back)."""
    return [round(-0.6 + 0.045 * ((7 * k) % n) * 20 / n, 2) for k in range(n)]


def measure_round_trips(page, n: int = 20, joint: str = "RShoulderPitch", pause: float = 0.15) -> list[dict]:
    """:func:`measure_round_trip` for each of :func:`round_trip_values` (``n`` changes), ``pause``
    seconds apart; the other joints are first put at the reference posture."""
    for other, value in (("RShoulderRoll", -0.5), ("RElbowRoll", 0.5), ("RElbowYaw", 0.0)):
        if abs(_readout_value(page, other) - value) > 1e-9:
            measure_round_trip(page, other, value, must=(".bi-panel-image",))
    results = []
    for value in round_trip_values(n):
        results.append(measure_round_trip(page, joint, value))
        time.sleep(pause)
    return results


def _readout_value(page, joint: str) -> float:
    return joint_value(page, joint)


def joint_value(page, joint: str) -> float:
    """The angle ``joint``'s entry box shows (rad)."""
    return float(page.input_value(f".bi-joint-{joint} .bi-entry input").strip().replace("\u2212", "-"))


def summarise_round_trips(results: list[dict]) -> dict:

    trips = sorted(r["round_trip"] for r in results)
    return {
        "changes": len(trips),
        "median_s": statistics.median(trips),
        "p90_s": trips[min(len(trips) - 1, int(0.9 * len(trips)))],
        "max_s": trips[-1],
        "median_to_status_s": statistics.median(r["to_status"] for r in results),
        "median_to_kernel_s": statistics.median(r["to_kernel"] for r in results),
        "median_in_kernel_s": statistics.median(r["in_kernel"] for r in results),
    }
