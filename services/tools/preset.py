"""``seiko preset check FILE|NAME``: a preset's robot summarized, and what in it looks wrong.

Prints the model (joints with the limits SEIKO enforces, locked joints, mass), the effectors and
the default standing's static equilibrium, then the warnings (``seiko.preset_check``). Exit
status 0 when the preset loads, whatever the warnings; 2, with one line on stderr, when it
cannot be loaded or its robot cannot be built.
"""

from __future__ import annotations

import argparse
import logging
import sys

from seiko.preset import PresetError, available_presets, load_preset
from seiko.preset_check import check_preset


def add_arguments(parser: argparse.ArgumentParser) -> None:
    actions = parser.add_subparsers(dest="action", required=True)
    check = actions.add_parser("check", help="load a preset, print its robot and warnings",
                               description=(__doc__ or "").strip().split("\n\n")[0])
    check.add_argument("preset", help=f"preset TOML file, or a shipped one by name ({', '.join(available_presets())})")


def main(args: argparse.Namespace) -> int:
    # The report lists the model's warnings (continuous joints locked...): not twice.
    logging.getLogger("seiko.robot").setLevel(logging.ERROR)
    try:
        report = check_preset(load_preset(args.preset))
    except (PresetError, KeyError, FileNotFoundError) as error:
        message = error.args[0] if isinstance(error, KeyError) and error.args else error
        print(f"seiko preset check: {message}", file=sys.stderr)
        return 2
    print("\n".join(report.lines()))
    return 0
