"""Every module of the distribution imports, there is no import circle between them, and the
layers hold: ``seiko`` (the algorithm) imports neither the processes, the adapters nor any
transport or viewer, and the adapters do not import the processes (DESIGN.md, "Layers")."""

from __future__ import annotations

import ast
import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest
from source_tree import find_cycle, import_graph, imported_modules, source_modules

MODULES = source_modules()
PROCESSES, ADAPTERS = "seiko.services", "seiko.adapters"
# What the algorithm must never load: the transport, the viewer, CAN, the physics, game controllers.
NOT_IN_THE_ALGORITHM = ("zenoh", "rerun", "can", "mujoco", "pygame", PROCESSES, ADAPTERS)


def within(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def banned(module: str) -> bool:
    return any(within(module, name) for name in NOT_IN_THE_ALGORITHM)


def algorithm_modules() -> list[str]:
    return [m for m in MODULES if not within(m, PROCESSES) and not within(m, ADAPTERS)]


def test_the_tree_holds_the_three_parts():
    assert {"seiko.retargeter", "seiko.services.cli", "seiko.services.robot.service",
            "seiko.adapters.can.driver"} <= set(MODULES)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_every_module_imports_from_its_source_file(module: str):
    """Imported as installed (the editable install's finder maps ``seiko.services`` to
    ``services/``): the module Python loads is the file the graph was read from."""
    loaded = importlib.import_module(module)
    assert Path(loaded.__file__).resolve() == MODULES[module].resolve()


def test_there_is_no_import_circle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_a_circle_is_found_even_through_a_lazy_import(tmp_path: Path):
    """The check can fail: the old operator circle (the inputs import the client's module, which
    imports them back inside ``main``) is found, as is a circle over three modules."""
    operator = tmp_path / "operator.py"
    operator.write_text("class OperatorClient: ...\n\ndef main():\n    from pkg.keyboard import run_keyboard\n")
    keyboard = tmp_path / "keyboard.py"
    keyboard.write_text("from pkg.operator import OperatorClient\n\ndef run_keyboard(): ...\n")
    modules = {"pkg.operator": operator, "pkg.keyboard": keyboard}
    assert imported_modules("pkg.operator", operator, set(modules)) == {"pkg.keyboard"}
    assert find_cycle(import_graph(modules)) == ["pkg.keyboard", "pkg.operator", "pkg.keyboard"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_relative_and_dynamic_imports_are_edges(tmp_path: Path):
    package = tmp_path / "__init__.py"
    package.write_text("")
    cli = tmp_path / "cli.py"
    cli.write_text("import importlib\nfrom . import robot\nTABLE = ['pkg.monitor']\nimportlib.import_module(TABLE[0])\n")
    known = {"pkg", "pkg.cli", "pkg.robot", "pkg.monitor"}
    assert imported_modules("pkg.cli", cli, known) == {"pkg.robot", "pkg.monitor"}


def test_the_algorithm_imports_no_process_adapter_transport_or_viewer():
    """Read from the source, every import anywhere in the file (lazy ones too)."""
    offending = {}
    for module in algorithm_modules():
        bad = sorted(name for name in named_imports(MODULES[module]) if banned(name))
        if bad:
            offending[module] = bad
    assert not offending, f"seiko/ must stay pure: {offending}"


def test_the_adapters_do_not_import_the_processes():
    graph = import_graph()
    offending = {m: sorted(d for d in deps if within(d, PROCESSES)) for m, deps in graph.items() if within(m, ADAPTERS)}
    assert not any(offending.values()), offending


def test_importing_the_whole_algorithm_loads_no_process_adapter_transport_or_viewer():
    """At run time too, in a fresh interpreter: what the algorithm's modules pull in."""
    code = (
        "import importlib, json, sys\n"
        f"for name in {algorithm_modules()!r}:\n"
        "    importlib.import_module(name)\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert [m for m in json.loads(done.stdout) if banned(m)] == []


def named_imports(path: Path) -> set[str]:
    """Every module name an ``import`` or ``from ... import`` statement of ``path`` names, anywhere in it."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names.add(node.module)
            names |= {f"{node.module}.{alias.name}" for alias in node.names}
    return names
