"""The supervisor key: what authorises the supervisor role on a network without authentication.

The robot service reads it from a file at start (``seiko robot --supervisor-key FILE``); when
the file does not exist it creates it, with a fresh random key, readable by its own user only
(mode 0600). The rule is then the file system's: whoever can read the file may supervise — on
the robot's computer the robot's user (and root); elsewhere whoever the file was copied to. A
supervisor sends the key in its ``ControlRequest``: in clear over a network without TLS, where
anyone who captures one request learns it. So supervise from the robot's computer (loopback
never leaves it) or through the deployment's TLS (docs/deploy.md), and replace the file (then
restart the robot) if the key may have leaked.
"""

from __future__ import annotations

import logging
import os
import secrets
import stat
from pathlib import Path

from seiko.protocol import MAX_NAME

log = logging.getLogger("seiko.robot")


class SupervisorKeyError(ValueError):
    """A key file the robot cannot use: unreadable, empty, or longer than the wire allows."""


def load_or_create(path: str | Path) -> str:
    """The key in ``path`` (its first line, stripped), creating the file if it does not exist."""
    path = Path(path)
    try:
        # O_EXCL: never overwrite a key someone else made (or a file planted in its place).
        descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        return read(path)
    except OSError as error:
        raise SupervisorKeyError(f"cannot create the supervisor key file {path}: {error.strerror}") from None
    key = secrets.token_hex(32)
    with os.fdopen(descriptor, "w") as file:
        file.write(key + "\n")
    log.info("supervisor key created in %s (mode 0600)", path)
    return key


def read(path: str | Path) -> str:
    """The key in ``path``: its first line, stripped (what a supervisor sends)."""
    path = Path(path)
    try:
        text = path.read_text()
        mode = path.stat().st_mode
    except (OSError, UnicodeDecodeError) as error:
        raise SupervisorKeyError(f"cannot read the supervisor key file {path}: {error}") from None
    lines = text.splitlines()
    key = lines[0].strip() if lines else ""
    if not key:
        raise SupervisorKeyError(f"the supervisor key file {path} is empty")
    if len(key.encode()) > MAX_NAME:
        raise SupervisorKeyError(f"the supervisor key in {path} is longer than {MAX_NAME} bytes")
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        log.warning("supervisor key file %s is accessible to other users (mode %o): anyone who reads it may "
                    "take every effector; chmod 600 it", path, stat.S_IMODE(mode))
    return key
