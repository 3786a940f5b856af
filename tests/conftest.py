"""Shared fixtures: real Pinocchio models from example-robot-data, loaded once per session."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Callable

import pytest
from hypothesis import HealthCheck, settings

from seiko.feasibility import FeasibilityChecker, FeasibilityReport
from seiko.preset import Preset, load_preset
from seiko.retargeter import Retargeter
from seiko.robot import Robot

DT = 0.002
_HOGS = pytest.StashKey[list]()

# Hypothesis' deadline and its "too slow" check are wall-clock bounds: a busy machine breaks them, not the code.
settings.register_profile("suite", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("suite")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--cpu-hog", type=int, default=0, metavar="N",
        help="keep N processes spinning beside the suite, to prove it holds on a busy machine (make test-loaded)",
    )


def pytest_configure(config: pytest.Config) -> None:
    """``--cpu-hog N``: N busy processes for the whole run, at the suite's own priority; started
    once, by the main process (not by each pytest-xdist worker).

    And SIGINT handled as usual in every process of the run: a suite started in the background
    by a non-interactive shell (``make test &``) inherits SIGINT *ignored*, and so would every
    process the tests start — a Ctrl-C sent to one before it installs its own handler would be
    lost. A handled signal is reset to the default across exec; an ignored one is not.

    And every ``seiko`` process the tests start at normal priority, without spinning
    (``SEIKO_REALTIME=0``, inherited by each child): two workers' stacks share two cores, and a
    robot service or adapter under SCHED_FIFO takes its core from every normally scheduled
    process — the other worker's drivers and emulators, the tests' own clients. A test of the
    real-time loop itself asks for it with ``--priority``; ``SEIKO_REALTIME=1 make test`` runs
    the whole suite with the product's defaults."""
    os.environ.setdefault("SEIKO_REALTIME", "0")
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if hasattr(config, "workerinput"):
        return
    config.stash[_HOGS] = [
        subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(config.getoption("--cpu-hog"))
    ]


def pytest_unconfigure(config: pytest.Config) -> None:
    for hog in config.stash.get(_HOGS, []):
        hog.kill()
        hog.wait()


@pytest.fixture(scope="session")
def talos_preset() -> Preset:
    return load_preset("talos")


@pytest.fixture(scope="session")
def talos_robot(talos_preset: Preset) -> Robot:
    return talos_preset.robot()


@pytest.fixture(scope="session")
def go2_preset() -> Preset:
    return load_preset("go2")


@pytest.fixture
def talos(talos_preset: Preset, talos_robot: Robot) -> Retargeter:
    """A Talos retargeter, reset in its default posture (feet in contact)."""
    retargeter = Retargeter(talos_preset, robot=talos_robot)
    assert retargeter.reset()
    return retargeter


StepChecked = Callable[[Retargeter, float], list[FeasibilityReport]]


@pytest.fixture
def step_checked() -> StepChecked:
    """``step_checked(retargeter, seconds)``: run the loop, checking every state independently.

    Fails the test on any QP failure or feasibility violation; returns the reports.
    """
    checkers: dict[int, FeasibilityChecker] = {}

    def run(retargeter: Retargeter, seconds: float, on_step=None) -> list[FeasibilityReport]:
        checker = checkers.setdefault(
            id(retargeter), FeasibilityChecker(retargeter.robot, com_margin=retargeter.preset.support.com_margin)
        )
        reports = []
        for _ in range(int(round(seconds / DT))):
            if on_step is not None:
                on_step(retargeter)
            result = retargeter.update(DT)
            assert result.ok, f"t={retargeter.time:.3f}: {result.fault}"
            report = checker.check(
                retargeter.seiko.q, retargeter.seiko.tau, retargeter.contact_samples(), retargeter.base_wrench
            )
            assert report.feasible, f"t={retargeter.time:.3f}: {report.summary()}"
            reports.append(report)
        return reports

    return run
