"""Mistakes of the person running a command, reported as one line and exit code 2.

A misspelt preset, a missing file, a port already in use, a CAN interface or a game controller
that is not there: the person at the terminal can fix these, and a traceback only hides the one
sentence they need. Subcommands raise ``UsageError`` for them; ``seiko.services.cli`` catches it
once, prints ``seiko <command>: <message>`` on stderr and exits with 2. Everything else — a bug —
still ends in a traceback.

The loaders here turn the libraries' own errors (``seiko.preset``, ``seiko.scenario``) into a
``UsageError`` at the command line's edge, so that the libraries keep raising their precise types.
"""

from __future__ import annotations

from pathlib import Path

from seiko.preset import Preset, PresetError, available_presets
from seiko.preset import load_preset as _load_preset
from seiko.robot import Robot
from seiko.scenario import Scenario, ScenarioError
from seiko.scenario import load_scenario as _load_scenario


class UsageError(Exception):
    """A mistake in how a command was run (its arguments, its files, this machine's setup)."""


def preset_help(default: str | None) -> str:
    """``--preset``'s help: the shipped presets by name, or a file; and the default, if any."""
    text = f"robot preset: {', '.join(available_presets())}, or a preset .toml file"
    return f"{text} (default: {default})" if default else text


def load_preset(name_or_path: str | Path) -> Preset:
    """A shipped preset by name or a preset file; a ``UsageError`` that lists the shipped presets
    when the name is unknown, or names the file when it is missing or malformed."""
    try:
        return _load_preset(name_or_path)
    except KeyError:
        if str(name_or_path) in available_presets():
            raise  # a shipped preset: not the user's typo, a bug to see in full
        raise UsageError(
            f"unknown preset {str(name_or_path)!r}; presets: {', '.join(available_presets())} (or a preset .toml file)"
        ) from None
    except FileNotFoundError as error:
        raise UsageError(str(error)) from None
    except PresetError as error:
        raise UsageError(f"preset {error}") from None


def build_robot(preset: Preset) -> Robot:
    """The preset's model; a ``UsageError`` naming the preset when it cannot be built (a URDF
    path or frame name that does not exist)."""
    try:
        return preset.robot()
    except PresetError as error:
        raise UsageError(f"preset {error}") from None


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A scenario file or a shipped scenario by name; a ``UsageError`` naming a missing or
    malformed file (and the shipped scenarios, for an unknown name)."""
    try:
        return _load_scenario(name_or_path)
    except FileNotFoundError as error:
        raise UsageError(f"no such scenario file: {error.filename}" if error.filename else str(error)) from None
    except ScenarioError as error:
        raise UsageError(f"scenario {error}") from None


def port_in_use(address: str, hint: str = "another seiko process, or a second copy of this one?") -> str:
    """The one wording of a listening port (``host:port``) that another process holds."""
    return f"port {address} is already in use ({hint})"
