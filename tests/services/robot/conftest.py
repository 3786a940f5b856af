"""Fixtures of the robot service's tests."""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest
import zenoh

from seiko.preset import Preset
from seiko.services.launch.local_stack import free_port
from seiko.services.robot.service import RobotConfig, RobotService
from seiko.services.session import zenoh_config


@pytest.fixture
def service(talos_preset: Preset) -> Iterator[RobotService]:
    """The robot service in-process, initialized without a joint state, not running its loop:
    the test calls what the loop calls."""
    config = zenoh_config(listen=(f"tcp/127.0.0.1:{free_port()}",))
    session = zenoh.open(zenoh.Config.from_json5(json.dumps(config)))
    service = RobotService(RobotConfig(init_timeout=0.0), session, talos_preset)
    service.initialize()
    try:
        yield service
    finally:
        service.close()
        session.close()
