"""Driver in this process, emulated motors in a child process, frames over the Zenoh CAN interface."""

from __future__ import annotations

import signal
import threading
import time
from contextlib import contextmanager

import numpy as np
import pytest
from can_testlib import DEPLOY, assert_tracks, track
from harness import free_port, wait_until

from seiko.adapters.can.driver import CanJointDriver, DriverMode, JointMode
from seiko.adapters.can.emulator import EmulatorProcess
from seiko.adapters.can.joint_map import load_joint_map

pytestmark = pytest.mark.integration

MAP = DEPLOY / "quadruped_go2_mit.toml"


def test_quadruped_over_zenoh_across_processes(prefix):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    # 500 Hz leaves CPU headroom for two Python processes on a 2-core box; bench.run measures 1 kHz.
    jm = (
        load_joint_map(MAP)
        .with_buses("zenoh", prefix, connect=[endpoint])
        .with_driver(rate_hz=500.0, reply_timeout=0.1, command_timeout=0.3)
    )
    lo = np.array([j.position_limits[0] for j in jm.joints])
    with EmulatorProcess(MAP, interface="zenoh", channel_prefix=prefix, listen=[endpoint]) as child:
        with CanJointDriver(jm) as driver:
            assert driver.enable(timeout=10.0), driver.status().faults  # re-sends enable until routes exist
            center = np.maximum(driver.state().positions, lo + 0.3)
            errors = track(driver, center, amp=0.2, freq=1.0, seconds=2.5, settle=0.7)
            timing = driver.status().timing
            print(
                f"\n12 joints over zenoh, emulator in a child process: {timing.rate_hz:.0f} Hz (target 500), "
                f"p99 period {timing.period_p99 * 1e3:.2f} ms; tracking error median {np.median(errors):.4f}, "
                f"worst joint's 90th percentile {np.quantile(errors, 0.9, axis=0).max():.4f}, max {errors.max():.4f} rad"
            )
            assert_tracks(errors, driver.joint_names)
            assert driver.status().faults == {}

            # From here on a thread streams the hold command, as a robot service would: the test
            # thread waits on the child processes, which can take seconds on a loaded machine,
            # and the driver's command watchdog (0.3 s) must not be what this part tests.
            with streaming(driver, driver.state().positions):
                # the motors' process dies: every joint faults, the loop carries on
                child.process.send_signal(signal.SIGKILL)
                child.process.wait(timeout=5)
                faulted = wait_until(lambda: all(j.mode == JointMode.FAULT for j in driver.status().joints), 5.0)
                st = driver.status()
                assert faulted and all("no feedback" in j.fault for j in st.joints), st.faults
                assert st.mode == DriverMode.ENABLED  # commands keep coming: no watchdog, just faults

                # new motors on the same endpoint (power-cycled, disabled): Zenoh reconnects, the driver re-enables
                with EmulatorProcess(MAP, interface="zenoh", channel_prefix=prefix, listen=[endpoint]):
                    t_restart = time.monotonic()
                    recovered = wait_until(lambda: all(j.mode == JointMode.ACTIVE for j in driver.status().joints), 20.0)
                    print(f"recovered after the motors' process restart in {time.monotonic() - t_restart:.2f} s")
                    assert recovered, (driver.status().mode, driver.status().faults)
                    assert all(j.recoveries >= 1 for j in driver.status().joints)


@contextmanager
def streaming(driver: CanJointDriver, positions: np.ndarray, period: float = 0.002):
    """Command ``positions`` every ``period`` from a thread while the block runs."""
    stop = threading.Event()

    def run() -> None:
        while not stop.is_set():
            driver.command(positions)
            stop.wait(period)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def test_emulator_process_reports_a_bad_map(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[channels.can0]\ninterface = 'virtual'\n")
    with pytest.raises(RuntimeError, match="joints: must be a non-empty array"):
        with EmulatorProcess(bad, interface="virtual", ready_timeout=30.0):
            pass
