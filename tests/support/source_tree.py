"""The distribution's source tree as setuptools sees it: its packages (``pyproject.toml``'s
``packages`` and ``package-dir``), their folders and modules, and the import graph between
those modules read from the source with ``ast``.

On ``pythonpath`` (see pyproject.toml): ``from source_tree import ...`` from any test directory.
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def setuptools_config() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]


def package_folder(package: str, package_dir: dict[str, str]) -> Path:
    """The folder of ``package`` as setuptools maps it: the longest ``package-dir`` prefix,
    then one folder per remaining name part."""
    parts = package.split(".")
    for cut in range(len(parts), 0, -1):
        prefix = ".".join(parts[:cut])
        if prefix in package_dir:
            return REPO / package_dir[prefix] / Path(*parts[cut:])
    return REPO / Path(*parts)


def packages() -> dict[str, Path]:
    """Every package the wheel installs, with its source folder."""
    config = setuptools_config()
    return {name: package_folder(name, config.get("package-dir", {})) for name in config["packages"]}


def source_modules() -> dict[str, Path]:
    """Every module the wheel installs (``a.b`` for ``a/b.py``, ``a`` for ``a/__init__.py``), with its file."""
    modules = {}
    for package, folder in packages().items():
        for path in sorted(folder.glob("*.py")):
            modules[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
    return modules


def imported_modules(module: str, path: Path, known: set[str]) -> set[str]:
    """The modules of ``known`` that ``module`` (source file ``path``) imports, anywhere in the
    file: at the top, inside functions (a lazy import closes a circle all the same) or under
    ``TYPE_CHECKING``. ``from p import name`` is an import of ``p.name`` when that is a module,
    else of ``p``; ``import a.b.c`` of the longest known prefix. A dynamic import
    (``importlib.import_module``) counts through every string literal of the file naming a known
    module (the ``seiko`` command's table of subcommands). The parent packages Python imports
    first are not edges: a package that re-exports its modules is not a circle with them.
    """
    tree = ast.parse(path.read_text(), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    dynamic = False
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                name = alias.name
                while name and name not in known:
                    name = name.rpartition(".")[0]
                if name:
                    found.add(name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            for alias in node.names:
                if f"{source}.{alias.name}" in known:
                    found.add(f"{source}.{alias.name}")
                elif source in known:
                    found.add(source)
        elif isinstance(node, ast.Attribute) and node.attr == "import_module":
            dynamic = True
    if dynamic:
        found |= {
            node.value for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in known
        }
    found.discard(module)
    return found


def import_graph(modules: dict[str, Path] | None = None) -> dict[str, set[str]]:
    """Module -> the modules it imports, within ``modules`` (default: all of the distribution's)."""
    modules = source_modules() if modules is None else modules
    known = set(modules)
    return {name: imported_modules(name, path, known) for name, path in modules.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """An import circle of ``graph`` as a path ``[a, b, ..., a]``, or None if it is acyclic
    (depth-first search; a module met again while still on the path closes a circle)."""
    done: set[str] = set()
    path: list[str] = []
    on_path: set[str] = set()

    def visit(node: str) -> list[str] | None:
        path.append(node)
        on_path.add(node)
        for successor in sorted(graph.get(node, ())):
            if successor in on_path:
                return path[path.index(successor):] + [successor]
            if successor not in done:
                cycle = visit(successor)
                if cycle:
                    return cycle
        path.pop()
        on_path.discard(node)
        done.add(node)
        return None

    for start in sorted(graph):
        if start not in done:
            cycle = visit(start)
            if cycle:
                return cycle
    return None
