"""Shared fixtures: real Pinocchio models from example-robot-data, loaded once per session."""

from __future__ import annotations

import pytest

from seiko.preset import Preset, load_preset
from seiko.robot import Robot


@pytest.fixture(scope="session")
def talos_preset() -> Preset:
    return load_preset("talos")


@pytest.fixture(scope="session")
def talos_robot(talos_preset: Preset) -> Robot:
    return talos_preset.robot()
