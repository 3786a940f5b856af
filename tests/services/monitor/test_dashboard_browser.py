"""``seiko monitor --serve`` seen in a real browser: the robot, the kinematic adapter and an
operator scenario run, the monitor serves the live web viewer on 127.0.0.1, and headless
chromium loads it. Screenshots prove that the 3D view and the plots are drawn (pixels, not just a
page) and that the plots move with the robot.

Needs Debian's chromium (``apt-get install chromium``) and playwright (``pip install
'.[browser]'``; its own browser download is not used): skipped without them.
"""

from __future__ import annotations

import io
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from seiko.services.launch.local_stack import free_port
from test_monitor import start_monitor

CHROMIUM = os.environ.get("SEIKO_CHROMIUM", "/usr/bin/chromium")

pytestmark = [pytest.mark.integration, pytest.mark.browser]

playwright_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip install '.[browser]')")
if not os.access(CHROMIUM, os.X_OK):
    pytest.skip(f"no chromium at {CHROMIUM} (apt-get install chromium, or set SEIKO_CHROMIUM)", allow_module_level=True)

SCENARIO = str(Path(__file__).resolve().parents[3] / "seiko/scenarios/talos_reach_contact_lift.toml")
WIDTH, HEIGHT = 1280, 800  # small: SwiftShader renders on the CPU
# Where the blueprint puts its views, as fractions of the page (x0, y0, x1, y1), kept well inside
# them: the 3D scene at the top of the left column (3/5 of the width, 4.6/9.2 of the height, under
# the viewer's top bar), the six plots stacked in the right column.
SCENE_REGION = (0.05, 0.12, 0.55, 0.45)
PLOTS_REGION = (0.63, 0.06, 0.98, 0.95)


def region(image: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    height, width = image.shape[:2]
    x0, y0, x1, y1 = box
    return image[int(y0 * height) : int(y1 * height), int(x0 * width) : int(x1 * width)]


def drawn_fraction(pixels: np.ndarray) -> float:
    """The fraction of pixels unlike the region's background (its most common colour): an empty
    view is uniform, a drawn one has meshes, grid lines or curves on it."""
    flat = pixels.reshape(-1, 3).astype(int)
    colours, counts = np.unique(flat, axis=0, return_counts=True)
    background = colours[np.argmax(counts)]
    return float(np.mean(np.abs(flat - background).sum(axis=1) > 30))


def coloured_fraction(pixels: np.ndarray) -> float:
    """The fraction of saturated pixels: the viewer's chrome is grey, the plotted series are not."""
    rgb = pixels.reshape(-1, 3).astype(int)
    return float(np.mean(rgb.max(axis=1) - rgb.min(axis=1) > 60))


def screenshot(page) -> np.ndarray:
    # A frame rendered on the CPU of a loaded machine can take tens of seconds.
    return np.asarray(Image.open(io.BytesIO(page.screenshot(timeout=180_000))).convert("RGB"))


def test_the_served_dashboard_draws_the_robot_and_its_plots_in_chromium(stack, tmp_path):
    stack.robot()
    stack.adapter()
    stack.wait_ready(stack.client("watcher"))
    web_port, grpc_port = free_port(), free_port()
    monitor, log = start_monitor(
        stack, "--serve", "--web-port", str(web_port), "--grpc-port", str(grpc_port),
        "--scenario", SCENARIO, "--summary", str(tmp_path / "monitor.json"),
        # Gentle on a viewer that renders on the CPU of a shared machine: a slow browser blocks
        # the gRPC server's broadcast, and pages stop painting while they ingest.
        "--scene-rate", "10", "--plot-sample-rate", "20",
    )
    try:
        assert stack.wait_until(lambda: "monitoring seiko/robot" in log.read_text(), timeout=180.0), log.read_text()
        web = next(line.split()[-1] for line in log.read_text().splitlines() if line.startswith("web viewer:"))
        assert web.startswith(f"http://127.0.0.1:{web_port}/")
        stack.operator(SCENARIO, "alice")
        with playwright_api.sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=CHROMIUM,
                # No GPU here: WebGL through SwiftShader, Chromium's CPU renderer.
                args=["--no-sandbox", "--use-angle=swiftshader", "--use-gl=angle", "--enable-unsafe-swiftshader",
                      "--ignore-gpu-blocklist"],
            )
            try:
                page = browser.new_page(viewport={"width": WIDTH, "height": HEIGHT})
                page.goto(web, timeout=120_000)
                # The wasm viewer loads, connects and receives the recording: on a loaded
                # machine that takes a while. Drawn: the 3D view has the robot and its grid, the
                # plots have coloured curves.
                loaded = time.monotonic()
                deadline = loaded + 240.0
                while True:
                    first = screenshot(page)
                    Image.fromarray(first).save(tmp_path / "dashboard.png")  # the evidence, if it fails
                    scene, plots = drawn_fraction(region(first, SCENE_REGION)), coloured_fraction(region(first, PLOTS_REGION))
                    print(f"\nat {time.monotonic() - loaded:.0f} s: 3D view {scene:.3f} drawn, plots {plots:.4f} coloured")
                    if (scene > 0.05 and plots > 0.002) or time.monotonic() > deadline:
                        break
                    page.wait_for_timeout(2000)
                assert scene > 0.05, f"3D view not drawn ({scene:.3f} of it); see {tmp_path / 'dashboard.png'}"
                assert plots > 0.002, f"plots not drawn ({plots:.4f} coloured); see {tmp_path / 'dashboard.png'}"
                # Live: a couple of seconds on, the plots have scrolled with the robot's clock.
                page.wait_for_timeout(2000)
                second = screenshot(page)
                Image.fromarray(second).save(tmp_path / "dashboard-later.png")
                changed = np.mean(np.abs(region(second, PLOTS_REGION).astype(int) - region(first, PLOTS_REGION)).sum(axis=2) > 30)
                assert changed > 0.001, f"the plots did not move ({changed:.4f} of their pixels changed)"
            finally:
                browser.close()
        monitor.send_signal(signal.SIGINT)
        assert monitor.wait(30) == 0, log.read_text()
    finally:
        if monitor.poll() is None:
            monitor.kill()
            monitor.wait()
