"""Run summaries as valid JSON: what a process measured, written when it stops.

JSON has no NaN or infinity (Python's ``json`` writes them anyway, as tokens no other parser
accepts): a figure that does not exist — a percentile of nothing, a margin that never applied —
is written as ``null``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (recursively; numpy scalars too)."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, "item") and callable(value.item) and getattr(value, "ndim", 1) == 0:
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(summary: dict) -> str:
    """One line of valid JSON, for logs."""
    return json.dumps(json_safe(summary), allow_nan=False, default=str)


def write(path: str | Path, summary: dict) -> None:
    """The summary as indented, valid JSON."""
    Path(path).write_text(json.dumps(json_safe(summary), indent=2, allow_nan=False, default=str) + "\n")
