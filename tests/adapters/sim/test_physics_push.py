"""A person pushing the hand of the simulated Talos: admittance moves it, the robot stays up."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from harness import Process

from seiko.protocol import Kind, Sequencer, Wrench, WrenchFrame

pytestmark = pytest.mark.integration


def test_pushing_the_simulated_hand_moves_it_and_talos_keeps_its_balance(stack):
    adapter = Process.seiko(
        ["adapter", "sim", "--preset", "talos", "--backend", "mujoco", "--rate", "500",
         "--connect", stack.endpoint, "--summary", str(stack.tmp / "adapter.json")],
        stack.tmp / "adapter.log",
    )
    stack.processes.append(adapter)
    stack.robot()
    person = stack.client("person")
    start = stack.wait_ready(person).effector("right_hand").position
    time.sleep(2.5)  # the service's start-up fade-in
    sequencer = Sequencer("person")
    key = stack.keys.sim_push("right_hand")
    push = np.array([0.0, 0.0, 40.0, 0.0, 0.0, 0.0])  # N, upward, on the robot
    end = time.monotonic() + 3.0
    while time.monotonic() < end:
        person.session.put(key, Wrench(sequencer.header(Kind.WRENCH), WrenchFrame.WORLD, push).encode())
        time.sleep(0.01)
    # The simulated wrist felt the push, the robot service's admittance yielded to it:
    # 0.003 (m/s)/N x (40 - 10) N = 9 cm/s (bounded by the command filter's limits).
    risen = person.latest_status().effector("right_hand").position[2] - start[2]
    print(f"hand raised {risen * 100:.1f} cm by the push")
    assert risen > 0.1
    time.sleep(1.5)  # released: the hand stays where it was pushed
    settled = person.latest_status().effector("right_hand").position[2]
    time.sleep(1.0)
    assert abs(person.latest_status().effector("right_hand").position[2] - settled) < 5e-3
    adapter.stop()
    balance = json.loads((stack.tmp / "adapter.json").read_text())["sim"]["balance"]
    print("balance", balance)
    assert not balance["fell"] and balance["base_height_error_max"] < 0.05
    assert max(balance["slip_max"][foot] for foot in ("left_foot", "right_foot")) < 0.01
