"""FilterPoseCommand against recorded outputs: long random operator sessions, every code path.

The golden outputs in ``tests/seiko/data/filter_pose_command_golden.npz`` were recorded with
the numpy/pinocchio implementation of the filters (commit 5d16ea7). Any reimplementation must
reproduce them to rounding: positions and rotation matrices to 1e-12, velocities to 1e-11
(near the goal the bang-bang velocity is ~sqrt(a·d), which amplifies rounding in the remaining
distance d). Perturbing every input by 1e-15 moves the recorded values by at most 3e-14
(velocities 3e-13): the filters are well conditioned, so these tolerances leave a margin of
~30x over rounding while a change of any parameter by 1e-9 (relative) fails them.

The sessions are generated with ``random.Random`` (whose ``random()`` stream is stable across
Python versions), so only the outputs are stored. Each session drives one filter through
clutch presses and releases, piecewise-constant velocity commands, tracker jumps far outside
the clamp spheres, dt variations (0, short, long enough to clamp the lowpass to a copy), mode
and frame switches, limit changes and resets, with the "robot" (the center pose) lagging
behind the output and saturating at the edge of its workspace.

Run this file as a script to re-record the outputs, only after a deliberate behaviour change.
"""

from __future__ import annotations

import random
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from seiko.filters import FilterPoseCommand, PoseFilterParams

DATA = Path(__file__).parent.parent / "data" / "filter_pose_command_golden.npz"
STEPS = 1600
# Every 7th output and every 35th state are stored (the file stays small); a deviation persists
# in the filter states for many steps, so none goes unseen.
RECORD_EVERY = 7
STATE_EVERY = 35
P0 = np.array([0.4, -0.2, 0.9])
R0 = pin.exp3(np.array([0.1, -0.3, 0.7]))

SESSIONS = {
    "absolute": PoseFilterParams(use_raw_vr_pose=False),
    "relative": PoseFilterParams(),
    "relative_local": PoseFilterParams(is_local_frame=True, scaling_lin=1.5),
    # Large spheres: lowpass and bang-bang see rotations of up to ~2.5 rad.
    "wide_spheres": PoseFilterParams(
        use_raw_vr_pose=False, clamp_radius_lin=1.0, clamp_radius_ang=2.5, cutoff_freq=5.0, max_vel_ang=4.0
    ),
    # Mode, frame and limits switched at random times.
    "switches": PoseFilterParams(scaling_lin=0.7),
}


def _vector(rng: random.Random, scale: float) -> np.ndarray:
    return np.array([rng.uniform(-scale, scale) for _ in range(3)])


def _dt(rng: random.Random) -> float:
    draw = rng.random()
    if draw < 0.05:
        return 0.0
    if draw < 0.15:
        return rng.uniform(0.0, 0.02)
    if draw < 0.17:
        return rng.uniform(0.2, 0.5)  # ω·dt/2 > 1: the lowpass copies its input
    return 0.002


def run_session(name: str) -> tuple[dict[str, np.ndarray], Counter]:
    """Drive one filter through the session ``name``; return the recorded outputs and how
    often each situation occurred."""
    params = SESSIONS[name]
    rng = random.Random(name)
    filt = FilterPoseCommand(params, P0, R0)
    center_p, center_R = P0.copy(), R0.copy()
    raw_p, raw_R = P0 + _vector(rng, 0.02), pin.exp3(_vector(rng, 0.1)) @ R0
    v_lin, v_ang = np.zeros(3), np.zeros(3)
    clutch = False
    out = {key: [] for key in ("position", "rotation", "velocity", "target", "anchor")}
    seen = Counter()
    for k in range(STEPS):
        dt = _dt(rng)
        if rng.random() < 0.02:
            clutch = not clutch
            seen["press" if clutch else "release"] += params.use_raw_vr_pose
        # The tracker wanders around its start (so that jumps away are eventually undone).
        raw_p = raw_p + 0.02 * (P0 - raw_p) + _vector(rng, 0.002)
        raw_R = pin.exp3(0.02 * pin.log3(R0 @ raw_R.T) + _vector(rng, 0.01)) @ raw_R
        if rng.random() < 0.005:  # the tracker jumps, far outside the spheres
            raw_p = raw_p + _vector(rng, 1.0)
            raw_R = pin.exp3(_vector(rng, 2.0)) @ raw_R
        if rng.random() < 0.01:
            zero = rng.random() < 0.3
            v_lin = np.zeros(3) if zero else _vector(rng, 0.3)
            v_ang = np.zeros(3) if zero else _vector(rng, 1.5)
        if name == "switches" and rng.random() < 0.01:
            params = replace(
                params,
                use_raw_vr_pose=rng.random() < 0.6,
                is_local_frame=rng.random() < 0.5,
                max_vel_lin=rng.uniform(0.02, 0.4),
                max_vel_ang=rng.uniform(0.2, 2.0),
                cutoff_freq=rng.uniform(0.5, 10.0),
            )
            filt.params = params
            seen["switch"] += 1
        if rng.random() < 0.003:  # a contact was made and released: hold the effector pose
            filt.reset(center_p, center_R)
            seen["reset"] += 1
        p, R = filt.update(dt, clutch, raw_p, raw_R, v_lin, v_ang, center_p, center_R)
        anchor_p, anchor_R = filt.anchor
        seen["dt = 0"] += dt == 0.0
        seen["lowpass copies"] += dt > 0.2
        seen["velocity command"] += params.use_raw_vr_pose and bool(np.any(v_lin))
        seen["on the position sphere"] += abs(np.linalg.norm(anchor_p - center_p) - params.clamp_radius_lin) < 1e-9
        angle = np.linalg.norm(pin.log3(anchor_R @ center_R.T))
        seen["on the orientation sphere"] += abs(angle - params.clamp_radius_ang) < 1e-9
        seen["inside the spheres"] += (
            np.linalg.norm(anchor_p - center_p) < params.clamp_radius_lin - 1e-6 and angle < params.clamp_radius_ang - 1e-6
        )
        seen["output far from the target"] += np.linalg.norm(pin.log3(filt.target[1] @ R.T)) > 1.0
        seen["at rest"] += not (np.any(filt.velocity[0]) or np.any(filt.velocity[1]))
        # The robot lags behind the command and stops at the edge of a 0.5 m workspace.
        center_p = center_p + 0.3 * (p - center_p) + _vector(rng, 1e-4)
        center_p = P0 + (center_p - P0) * min(1.0, 0.5 / max(float(np.linalg.norm(center_p - P0)), 1e-12))
        center_R = pin.exp3(0.3 * pin.log3(R @ center_R.T) + _vector(rng, 1e-4)) @ center_R
        if k % RECORD_EVERY == 0:
            out["position"].append(p)
            out["rotation"].append(R)
        if k % STATE_EVERY == 0:
            out["velocity"].append(np.concatenate(filt.velocity))
            out["target"].append(np.concatenate([filt.target[0], filt.target[1].ravel()]))
            out["anchor"].append(np.concatenate([anchor_p, anchor_R.ravel()]))
    return {key: np.array(values) for key, values in out.items()}, seen


@pytest.fixture(scope="module")
def sessions():
    return {name: run_session(name) for name in SESSIONS}


@pytest.fixture(scope="module")
def golden():
    return np.load(DATA)


TOLERANCES = {"position": 1e-12, "rotation": 1e-12, "velocity": 1e-11, "target": 1e-12, "anchor": 1e-12}


@pytest.mark.parametrize("name", SESSIONS)
def test_outputs_match_the_recorded_ones(sessions, golden, name):
    outputs, _ = sessions[name]
    for key, tolerance in TOLERANCES.items():
        expected = golden[f"{name}/{key}"]
        assert outputs[key].shape == expected.shape, key
        error = np.abs(outputs[key] - expected).max()
        assert error <= tolerance, f"{key}: max error {error:.3g} > {tolerance:.0e}"


def test_sessions_cover_every_path(sessions):
    """A guard for the generator: each session meets the situations it is meant to."""
    common = ("dt = 0", "lowpass copies", "on the position sphere", "inside the spheres", "at rest", "reset")
    relative = ("press", "release", "velocity command", "on the orientation sphere")
    expected = {name: common + relative for name in SESSIONS}
    expected["absolute"] = common + ("on the orientation sphere",)
    expected["wide_spheres"] = common + ("output far from the target",)
    expected["switches"] += ("switch",)
    for name, situations in expected.items():
        seen = sessions[name][1]
        assert all(seen[situation] > 0 for situation in situations), (name, seen)


def record() -> None:
    arrays = {f"{name}/{key}": value for name in SESSIONS for key, value in run_session(name)[0].items()}
    np.savez_compressed(DATA, **arrays)
    print(f"wrote {DATA} ({DATA.stat().st_size} bytes)")


if __name__ == "__main__":
    record()
