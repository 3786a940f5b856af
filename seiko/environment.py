"""The environment around the robot: props that contacts can be made on.

A prop is a box (a wall, a table, a handrail) given in the world frame. Presets and scenarios
declare them; the physics simulation collides with them and the dashboard draws them. SEIKO
itself does not need them: a contact is wherever the effector is when it is enabled.

TOML::

    [[props]]
    name = "wall"
    size = [0.1, 2.0, 2.0]          # m, full extents along the box's x, y, z
    position = [0.50, 0.0, 1.0]     # m, world, the box centre
    orientation_wxyz = [1, 0, 0, 0] # optional
    friction = 0.8                  # optional
"""

from __future__ import annotations

import math
from dataclasses import dataclass


class PropError(ValueError):
    pass


@dataclass(frozen=True)
class Prop:
    name: str
    size: tuple[float, float, float]
    position: tuple[float, float, float]
    orientation_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    friction: float = 0.8


def parse_props(entries, where: str) -> tuple[Prop, ...]:
    """Validate a ``[[props]]`` array; errors name the prop and the field."""
    if entries is None:
        return ()
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise PropError(f"{where}: 'props' must be an array of tables ([[props]])")
    props, names = [], set()
    for index, entry in enumerate(entries):
        at = f"{where}: props[{index}]"
        unknown = sorted(set(entry) - {"name", "size", "position", "orientation_wxyz", "friction"})
        if unknown:
            raise PropError(f"{at}: unknown field {unknown[0]!r}")
        name = entry.get("name")
        if not isinstance(name, str) or not name or name in names:
            raise PropError(f"{at}: field 'name' must be a unique non-empty string")
        names.add(name)
        size = _numbers(entry.get("size"), 3, f"{at}: field 'size'")
        if min(size) <= 0:
            raise PropError(f"{at}: field 'size' must be positive")
        position = _numbers(entry.get("position"), 3, f"{at}: field 'position'")
        orientation = _numbers(entry.get("orientation_wxyz", [1.0, 0.0, 0.0, 0.0]), 4, f"{at}: field 'orientation_wxyz'")
        norm = math.sqrt(sum(c * c for c in orientation))
        if not 0.5 < norm < 1.5:
            raise PropError(f"{at}: field 'orientation_wxyz' must be a unit quaternion")
        friction = entry.get("friction", 0.8)
        if not isinstance(friction, (int, float)) or isinstance(friction, bool) or friction <= 0:
            raise PropError(f"{at}: field 'friction' must be positive")
        props.append(Prop(name, size, position, tuple(c / norm for c in orientation), float(friction)))
    return tuple(props)


def finite_numbers(value, size: int) -> tuple[float, ...] | None:
    """A TOML value as ``size`` floats if it is an array of that many finite numbers, else None."""
    if (
        not isinstance(value, list)
        or len(value) != size
        or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value)
    ):
        return None
    return tuple(float(x) for x in value)


def _numbers(value, size: int, where: str) -> tuple[float, ...]:
    numbers = finite_numbers(value, size)
    if numbers is None:
        raise PropError(f"{where} must be {size} finite numbers, got {value!r}")
    return numbers
