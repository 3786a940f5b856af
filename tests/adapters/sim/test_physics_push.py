"""A person pushing the hand of the simulated Talos: admittance moves it, the robot stays up.

In lock-step, and timed on the robot's clock (its ticks, from ``status``): what is measured is
the admittance law and the balance, not how much CPU the machine gave the robot service.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from harness import Process

from seiko.protocol import Kind, Sequencer, Wrench, WrenchFrame

pytestmark = pytest.mark.integration
RATE = 500.0  # Hz, the robot service's


def robot_time(client) -> float:
    status = client.latest_status()
    return status.ticks / RATE if status is not None else 0.0


def test_pushing_the_simulated_hand_moves_it_and_talos_keeps_its_balance(stack):
    adapter = Process.seiko(
        ["adapter", "sim", "--preset", "talos", "--backend", "mujoco", "--rate", "500", "--lockstep",
         "--connect", stack.endpoint, "--summary", str(stack.tmp / "adapter.json")],
        stack.tmp / "adapter.log",
    )
    stack.processes.append(adapter)
    stack.robot("--lockstep", "--init-timeout", "10")
    person = stack.client("person")
    start = stack.wait_ready(person).effector("right_hand").position
    assert stack.wait_until(lambda: robot_time(person) > 2.5, timeout=60)  # past the start-up fade-in
    sequencer = Sequencer("person")
    key = stack.keys.sim_push("right_hand")
    push = np.array([0.0, 0.0, 40.0, 0.0, 0.0, 0.0])  # N, upward, on the robot
    began = robot_time(person)

    def pushing() -> bool:
        person.session.put(key, Wrench(sequencer.header(Kind.WRENCH), WrenchFrame.WORLD, push).encode())
        return robot_time(person) - began >= 3.0

    assert stack.wait_until(pushing, timeout=60, period=0.01)
    # The simulated wrist felt the push, the robot service's admittance yielded to it:
    # 0.003 (m/s)/N x (40 - 10) N = 9 cm/s (bounded by the command filter's limits).
    risen = person.latest_status().effector("right_hand").position[2] - start[2]
    print(f"hand raised {risen * 100:.1f} cm by a 3 s push")
    assert risen > 0.15
    # Released: the hand stays where it was pushed.
    released = robot_time(person)
    assert stack.wait_until(lambda: robot_time(person) - released > 1.5, timeout=60)
    settled = person.latest_status().effector("right_hand").position[2]
    assert stack.wait_until(lambda: robot_time(person) - released > 2.5, timeout=60)
    assert abs(person.latest_status().effector("right_hand").position[2] - settled) < 5e-3
    adapter.stop()
    balance = json.loads((stack.tmp / "adapter.json").read_text())["sim"]["balance"]
    print("balance", balance)
    assert not balance["fell"] and balance["base_height_error_max"] < 0.05
    assert max(balance["slip_max"][foot] for foot in ("left_foot", "right_foot")) < 0.01
