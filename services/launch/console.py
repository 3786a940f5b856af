"""A launcher's terminal: its processes' logs, line by line behind their names, and one status line.

Each process writes its own log file (it never blocks on, or dies with, a pipe to the launcher);
``Console.pump`` prints the lines added since the last call as ``robot    | ...``, the names in
colour when the output is a terminal (and ``NO_COLOR`` is unset). On a terminal the status line
stays under the logs and is redrawn in place; in a log file (systemd, CI) it is printed as an
ordinary line every ``status_period`` seconds.
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from pathlib import Path
from typing import TextIO

COLOURS = ("36", "32", "33", "35", "34", "31")  # ANSI: cyan, green, yellow, magenta, blue, red


class LogFollower:
    """The complete lines appended to a file since the last ``read`` (like ``tail -f``)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.offset = 0
        self.partial = ""

    def read(self, final: bool = False) -> list[str]:
        """The new complete lines; with ``final``, an unterminated last line too."""
        try:
            with open(self.path, errors="replace") as handle:
                handle.seek(self.offset)
                text = handle.read()
                self.offset = handle.tell()
        except FileNotFoundError:
            return []
        *lines, self.partial = (self.partial + text).split("\n")
        if final and self.partial:
            lines.append(self.partial)
            self.partial = ""
        return lines


class Console:
    """Prefixed logs of several processes, the launcher's own lines, and one live status line."""

    def __init__(self, stream: TextIO = sys.stdout, status_period: float = 5.0) -> None:
        self.stream = stream
        self.terminal = stream.isatty()
        self.colour = self.terminal and "NO_COLOR" not in os.environ
        self.status_period = status_period
        self.followers: dict[str, tuple[LogFollower, str]] = {}
        self.width = 8
        self.status = ""
        self._status_shown = False
        self._status_printed_at = -float("inf")

    def follow(self, name: str, path: Path) -> None:
        """Print ``path``'s new lines behind ``name`` from now on."""
        colour = COLOURS[len(self.followers) % len(COLOURS)]
        self.followers[name] = (LogFollower(path), colour)
        self.width = max(self.width, len(name))

    def pump(self, final: bool = False) -> None:
        """Print every process's new log lines (``final``: to their very end), then the status line again."""
        for name, (follower, colour) in self.followers.items():
            for line in follower.read(final):
                prefix = f"{name:<{self.width}} |"
                self._line(f"\x1b[{colour}m{prefix}\x1b[0m {line}" if self.colour else f"{prefix} {line}")
        self._draw_status()

    def print(self, text: str) -> None:
        """A line of the launcher's own, above the status line."""
        self._line(text)
        self._draw_status()

    def set_status(self, text: str) -> None:
        """The status line from now on; "" erases it."""
        self.status = text
        if not text and self._status_shown:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self._status_shown = False
        self._draw_status()

    def finish(self) -> None:
        """The last log lines; the status line goes (the summary follows)."""
        self.set_status("")
        self.pump(final=True)

    def _line(self, text: str) -> None:
        if self._status_shown:
            self.stream.write("\r\x1b[K")
            self._status_shown = False
        self.stream.write(text + "\n")
        self.stream.flush()

    def _draw_status(self) -> None:
        if not self.status:
            return
        if self.terminal:
            # One screen line, or the carriage return would redraw only its last row.
            width = shutil.get_terminal_size().columns - 1
            self.stream.write("\r\x1b[K" + self.status[:width])
            self.stream.flush()
            self._status_shown = True
        elif time.monotonic() - self._status_printed_at >= self.status_period:
            self._status_printed_at = time.monotonic()
            self._line(self.status)
