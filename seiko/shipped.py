"""TOML files shipped inside the package — presets, scenarios, stacks — found by name.

A name that looks like a file (it exists, ends in ``.toml`` or names a folder) is a path; any
other name is looked up among the package's files of that kind.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def shipped_names(package: str, folder: str) -> list[str]:
    """Names (without ``.toml``) of the files shipped in ``package``'s ``folder``."""
    entries = (resources.files(package) / folder).iterdir()
    return sorted(p.name[: -len(".toml")] for p in entries if p.name.endswith(".toml"))


def path_or_shipped(name_or_path: str | Path, package: str, folder: str) -> Path | None:
    """``name_or_path`` as a path when it looks like a file, else the shipped file of that name;
    None when there is no such shipped file."""
    path = Path(name_or_path)
    if path.exists() or path.suffix == ".toml" or path.parent != Path("."):
        return path
    resource = resources.files(package) / folder / f"{name_or_path}.toml"
    return Path(str(resource)) if resource.is_file() else None
