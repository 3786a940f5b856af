"""Make the README's dashboard screenshot from a recording, headless.

::

    apt-get install -y mesa-vulkan-drivers libvulkan1          # lavapipe: Vulkan on the CPU
    .venv/bin/seiko demo --rerun demo.rrd
    .venv/bin/python docs/make_screenshot.py demo.rrd docs/dashboard.png 2.5

The last argument is how many seconds before the end of the run to show. The viewer runs
headless, bound to 127.0.0.1, and is driven over its gRPC API: opening the file and waiting for
it is what ``rerun file.rrd --screenshot-to`` does not do (it captures while still loading).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pyarrow as pa
import rerun as rr
import rerun_cli
from rerun.experimental import ViewerClient


def last_time(recording: Path) -> float:
    """Time (s) of the last sample of the robot's torque plot: the end of the run."""
    stamps = [
        max(chunk.to_record_batch().column("time").cast(pa.int64()).to_pylist())
        for chunk in rr.chunk.RrdReader(str(recording)).stream()
        if chunk.entity_path == "/plots/torque/max" and not chunk.is_static
    ]
    return max(stamps) * 1e-9


def main(recording: Path, output: Path, before_end: float) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    viewer = subprocess.Popen(
        [str(Path(rerun_cli.__file__).parent / "rerun"), "--headless", "--bind", "127.0.0.1", "--port", str(port),
         "--window-size", "1600x1000", "--hide-welcome-screen"],
        env={**os.environ, "WGPU_BACKEND": "vulkan"}, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        for _ in range(100):
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                    break
            except OSError:
                time.sleep(0.1)
        client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
        client.open(str(recording.resolve()))
        time.sleep(3)
        client.set_time("time", timestamp=last_time(recording) - before_end, play_state="paused")
        time.sleep(8)  # meshes upload, notifications fade
        client.save_screenshot(str(output.resolve()))
    finally:
        viewer.terminate()
        viewer.wait(10)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]), float(sys.argv[3]))
