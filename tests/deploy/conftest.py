"""Fixtures of the deployment tests: development credentials, and two "hosts" in namespaces."""

from __future__ import annotations

import re
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from deploy_stack import Credentials
from netns_lab import RELAY_OPERATOR_SIDE, Lab, unavailable


@pytest.fixture(scope="session")
def credentials(tmp_path_factory: pytest.TempPathFactory) -> Credentials:
    """One CA and identity set for the session; the router certificate also names the address
    the operator dials in the lab (the relay), as a robot's would name its host."""
    return Credentials.make(tmp_path_factory.mktemp("tls"), f"IP:{RELAY_OPERATOR_SIDE}")


def _sweep_stale_namespaces() -> None:
    """Delete lab namespaces left by a test run that was killed (its pid is gone)."""
    listing = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    for name in re.findall(r"^(seiko(\d+)x\d+-(?:op|wan|rb))\b", listing, flags=re.M):
        if not Path(f"/proc/{name[1]}").exists():
            subprocess.run(["ip", "netns", "del", name[0]], capture_output=True)


@pytest.fixture(scope="session")
def netns_reason() -> str | None:
    reason = unavailable()
    if reason is None:
        _sweep_stale_namespaces()
    return reason


@pytest.fixture
def lab(netns_reason: str | None) -> Iterator[Lab]:
    """Operator host, wan, robot host; skipped with the reason where namespaces are impossible."""
    if netns_reason is not None:
        pytest.skip(f"network namespaces unavailable: {netns_reason}")
    lab = Lab()
    try:
        lab.create()
        yield lab
    finally:
        lab.delete()
        listing = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
        assert lab.prefix not in listing, f"namespaces left behind: {listing}"
