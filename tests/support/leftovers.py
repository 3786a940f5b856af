"""Processes a test left behind, found by a tag in their environment.

A launcher under test is started with ``SEIKO_TEST_TAG=<unique>`` in its environment; every
process it starts, and every process those start, inherits it, whatever its process group or
session and even once reparented to init (an orphan). ``tagged`` reads ``/proc`` for them, so
the check needs no pid the launcher reported and misses no grandchild.

On ``pythonpath`` (see pyproject.toml): ``from leftovers import ...`` from any test directory.
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

TAG = "SEIKO_TEST_TAG"


def new_tag() -> dict[str, str]:
    """An environment for a launcher under test: this one plus a fresh tag."""
    return {**os.environ, TAG: uuid.uuid4().hex, "PYTHONUNBUFFERED": "1"}


def tagged(env: dict[str, str]) -> dict[int, str]:
    """Live (not zombie) processes carrying ``env``'s tag: pid → command line."""
    marker = f"{TAG}={env[TAG]}".encode()
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if marker not in (entry / "environ").read_bytes().split(b"\0"):
                continue
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
        except (OSError, IndexError):  # gone meanwhile, or not ours to read
            continue
        if state != "Z":
            found[int(entry.name)] = command
    return found
