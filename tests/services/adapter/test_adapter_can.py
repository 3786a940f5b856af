"""``seiko adapter can``: the robot service driving emulated CAN motors in another process."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from harness import free_port, keep_lease

from seiko.contact import ContactPhase
from seiko.protocol import EffectorCommand, JointState, PoseMode, Reference

pytestmark = pytest.mark.integration
MAP = Path(__file__).resolve().parents[3] / "deploy" / "can" / "quadruped_go2_mit.toml"


def test_references_drive_emulated_motors_over_a_zenoh_can_gateway(stack, tmp_path):
    gateway = f"tcp/127.0.0.1:{free_port()}"
    log = open(tmp_path / "emulator.log", "w")
    emulator = subprocess.Popen(
        [sys.executable, "-m", "seiko.adapters.can.emulator", "--map", str(MAP), "--interface", "zenoh",
         "--listen", gateway, "--posture", "go2"],
        stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
    )
    try:
        _run(stack, tmp_path, gateway)
    finally:
        emulator.terminate()
        emulator.wait(10)
        log.close()
        # Shown by pytest when the test fails: what each emulated motor was sent and ended as.
        print((tmp_path / "emulator.log").read_text())


def _run(stack, tmp_path, gateway) -> None:
    adapter = stack.Process.seiko(
        ["adapter", "can", "--preset", "go2", "--map", str(MAP), "--interface", "zenoh", "--bus-connect", gateway,
         # A loaded 2-core test machine delays cross-process frames: be lenient on reply time.
         "--driver-rate", "500", "--reply-timeout", "0.2", "--connect", stack.endpoint, "--summary", str(tmp_path / "can.json")],
        tmp_path / "can.log",
    )
    stack.processes.append(adapter)
    # The robot service waits (up to 10 s) for the drives to enable and report their positions.
    robot = stack.Process.seiko(
        ["robot", "--preset", "go2", "--listen", stack.endpoint, "--init-timeout", "10"], tmp_path / "robot.log"
    )
    stack.processes.insert(0, robot)
    client = stack.client("alice")
    stack.wait_ready(client)
    assert "initialized from measured joint state" in robot.log(), robot.log()
    # Raw payloads, decoded when looked at: this process takes in 1000 messages a second and is
    # starved on a loaded machine already.
    states: list[bytes] = []
    references: list[bytes] = []
    session = client.session
    # Keep the subscribers: dropping one undeclares it.
    subscribers = [
        session.declare_subscriber(stack.keys.joints_state, lambda s: states.append(s.payload.to_bytes())),
        session.declare_subscriber(stack.keys.reference, lambda s: references.append(s.payload.to_bytes())),
    ]
    assert client.acquire(timeout=5.0)
    client.send_contact("lf_foot", "disable")
    foot = None

    def lift() -> bool:
        """Stream the lift once the foot is released; done when the reference has it 4.5 cm up."""
        nonlocal foot
        status = client.latest_status()
        keep_lease(client, status)
        if foot is None and status and status.effector("lf_foot").phase is ContactPhase.DISABLED:
            foot = status.effector("lf_foot")
        commands = []
        if foot is not None:
            commands = [EffectorCommand("lf_foot", PoseMode.ABSOLUTE, False, foot.position + [0, 0, 0.05], foot.orientation)]
        client.send_effectors(commands)
        return foot is not None and status.effector("lf_foot").position[2] - foot.position[2] > 0.045

    assert stack.wait_until(lift, timeout=60.0, period=0.01), "the front-left foot was never released and lifted"

    def tracking_errors() -> np.ndarray:
        """How far each motor is from where PD + feed-forward settles for the last reference.

        The emulated actuators are gravity-free loads, so PD + feed-forward settles at
        q_ref + τ_ff / kp (kp = 30 Nm/rad in the map): positions, torques and gains all went
        through the codec and the transmissions."""
        last = Reference.decode(references[-1])
        return np.abs(JointState.decode(states[-1]).positions - (last.joint_positions_ahead + last.tau / 30.0))

    def tracking_error() -> float:
        return float(np.max(tracking_errors()))

    def settled() -> bool:
        """The foot is up and the motors have caught up: the last 50 states move < 1 mrad and sit
        where the last reference puts them. (On a loaded machine a late reply can put a joint in
        damping for a moment, where it also stands still: it must then catch up again.)"""
        keep_lease(client, client.latest_status())
        client.send_effectors([EffectorCommand("lf_foot", PoseMode.ABSOLUTE, False, foot.position + [0, 0, 0.05], foot.orientation)])
        recent = [JointState.decode(state).positions for state in states[-50:]]
        return len(recent) == 50 and np.ptp(np.array(recent), axis=0).max() < 1e-3 and tracking_error() < 0.03

    def why_not() -> str:
        recent = np.array([JointState.decode(state).positions for state in states[-50:]])
        warnings = [line for line in adapter.log().splitlines() if "WARNING" in line or "ERROR" in line]
        return (f"tracking error (rad) {np.round(tracking_errors(), 3).tolist()}, motion over the last 50 states "
                f"{np.round(np.ptp(recent, axis=0), 4).tolist()}; the adapter's last warnings:\n" + "\n".join(warnings[-25:]))

    assert stack.wait_until(settled, timeout=60.0, period=0.05), why_not()
    first, last = Reference.decode(references[0]), Reference.decode(references[-1])
    assert np.max(np.abs(last.tau)) > 3.0  # the feed-forward is not negligible
    moved = np.abs(last.joint_positions_ahead - first.joint_positions_ahead)
    assert moved[:3].max() > 0.03  # the FL leg really moved (a 5 cm lift)
    del subscribers
    # Watchdog: without references the drives go to damping, then disable.
    stack.processes[0].stop()
    assert stack.wait_until(lambda: "damping" in adapter.log() and "disabled" in adapter.log(), timeout=20.0), adapter.log()[-2000:]
