"""Helpers shared by the CAN adapter tests (a uniquely named module, importable from the test files)."""

from __future__ import annotations

import socket
from pathlib import Path

DEPLOY = Path(__file__).resolve().parents[3] / "deploy" / "can"
REPO = Path(__file__).resolve().parents[3]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
