"""Shared fixtures for the CAN adapter tests (real python-can buses, real Zenoh sessions)."""

from __future__ import annotations

import uuid

import pytest
from can_testlib import DEPLOY

from seiko.adapters.can.joint_map import JointMap, load_joint_map


@pytest.fixture
def prefix() -> str:
    """A unique virtual-bus channel prefix: virtual channels are process-global."""
    return f"t{uuid.uuid4().hex[:8]}-"


@pytest.fixture
def quadruped(prefix: str) -> JointMap:
    """The 12-joint go2 MIT map on virtual buses, with timeouts that tolerate a loaded 2-core CI box."""
    jm = load_joint_map(DEPLOY / "quadruped_go2_mit.toml").with_buses("virtual", prefix)
    return jm.with_driver(reply_timeout=0.1, command_timeout=0.3)


@pytest.fixture
def odrive_leg(prefix: str) -> JointMap:
    jm = load_joint_map(DEPLOY / "odrive_leg.toml").with_buses("virtual", prefix)
    return jm.with_driver(reply_timeout=0.1, command_timeout=0.3)
