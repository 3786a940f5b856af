"""Loop-rate benchmark: the driver with emulated MIT actuators, in process and across processes.

Two cases, each tracking a 1 Hz, 0.2 rad sine on every joint for ``seconds``
(commands at ~500 Hz, the SEIKO reference rate; the driver loop at ``rate_hz``):

- ``virtual``: driver and emulator in this process on python-can ``virtual`` buses;
- ``zenoh``: the emulator in a child process, frames over :class:`~seiko.adapters.can.zenoh_bus.ZenohCanBus`
  on loopback (the way a networked CAN gateway would carry them).

The synthetic robot has ``n_joints`` Damiao DM4310 actuators, three per channel
(one bus per leg, as on a real quadruped). Reported: achieved loop rate,
median and 99th-percentile period (over the last 5000 ticks), overruns, and
the worst tracking error.
"""

from __future__ import annotations

import math
import socket
import tempfile
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from seiko.adapters.can.driver import CanJointDriver
from seiko.adapters.can.emulator import EmulatorProcess, MotorEmulator
from seiko.adapters.can.joint_map import JointMap, loads_joint_map


def synthetic_map_toml(n_joints: int, rate_hz: float) -> str:
    """TOML of ``n_joints`` DM4310 joints, three per channel, driven at ``rate_hz``."""
    lines = [
        "[driver]",
        f"rate_hz = {float(rate_hz)}",
        "reply_timeout = 0.1",  # generous: a shared 2-core machine stalls threads for tens of ms
        "command_timeout = 0.3",
        "enable_timeout = 2.0",
    ]
    channels = sorted({f"can{i // 3}" for i in range(n_joints)})
    for ch in channels:
        lines += [f"[channels.{ch}]", 'interface = "virtual"']
    for i in range(n_joints):
        lines += [
            "[[joints]]",
            f'name = "joint{i}"',
            f'channel = "can{i // 3}"',
            'protocol = "mit"',
            f"can_id = {i % 3 + 1}",
            f"master_id = {0x10 + i % 3 + 1}",
            'actuator = "dm4310"',
            "kp = 20.0",
            "kd = 0.5",
            "position_limits = [-1.0, 1.0]",
            "velocity_limit = 10.0",
            "torque_limit = 8.0",
        ]
    return "\n".join(lines) + "\n"


def _measure(jm: JointMap, seconds: float) -> dict[str, Any]:
    with CanJointDriver(jm) as driver:
        if not driver.enable(timeout=5.0):
            raise RuntimeError(f"enable failed: {driver.status().faults}")
        n = len(jm.joints)
        worst = 0.0
        t0 = time.monotonic()
        while (t := time.monotonic() - t0) < seconds:
            w = 2 * math.pi
            driver.command(np.full(n, 0.2 * math.sin(w * t)), np.full(n, 0.2 * w * math.cos(w * t)))
            time.sleep(0.002)
            if t > 0.5:
                now = time.monotonic() - t0
                worst = max(worst, float(np.abs(driver.state().positions - 0.2 * math.sin(w * now)).max()))
        status = driver.status()
    timing = status.timing
    return {
        "rate_hz": timing.rate_hz,
        "period_median_ms": None if timing.period_median is None else timing.period_median * 1e3,
        "period_p99_ms": None if timing.period_p99 is None else timing.period_p99 * 1e3,
        "overruns": timing.overruns,
        "ticks": timing.ticks,
        "max_tracking_error_rad": worst,
        "faults": status.faults,
    }


def run(n_joints: int = 12, rate_hz: float = 1000, seconds: float = 3) -> dict[str, dict[str, Any]]:
    """Benchmark both cases; prints one line per case and returns the numbers."""
    text = synthetic_map_toml(n_joints, rate_hz)
    prefix = f"bench{uuid.uuid4().hex[:6]}-"
    results: dict[str, dict[str, Any]] = {}

    jm = loads_joint_map(text).with_buses("virtual", prefix)
    with MotorEmulator(jm):
        results["virtual"] = _measure(jm, seconds)

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench_map.toml"
        path.write_text(text)
        endpoint = f"tcp/127.0.0.1:{_free_port()}"  # the child listens, this process connects
        with EmulatorProcess(path, interface="zenoh", channel_prefix=prefix, listen=[endpoint]):
            results["zenoh"] = _measure(loads_joint_map(text).with_buses("zenoh", prefix, connect=[endpoint]), seconds)

    for case, r in results.items():
        print(
            f"CAN bench [{case:7s}] {n_joints} joints @ {rate_hz:g} Hz target: {r['rate_hz']:.0f} Hz achieved, "
            f"period median {r['period_median_ms']:.3f} ms, p99 {r['period_p99_ms']:.3f} ms, "
            f"overruns {r['overruns']}/{r['ticks']}, max tracking error {r['max_tracking_error_rad']:.4f} rad"
        )
    return results


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


if __name__ == "__main__":
    run()
