"""Run summaries are JSON that any parser accepts: no NaN, no Infinity, whatever they hold."""

from __future__ import annotations

import json
import math

import numpy as np

from seiko.rate_loop import percentiles
from seiko.services import summary


def strict_json(text: str):
    """Parse as a strict parser would: Python's ``json`` accepts NaN and Infinity, JSON does not."""
    def refuse(token: str):
        raise ValueError(f"not JSON: {token}")

    return json.loads(text, parse_constant=refuse)


NON_FINITE = {
    "latency_ms": percentiles([]),  # the percentiles of nothing: [nan, nan]
    "worst": {"com_margin": math.inf, "torque_ratio": -math.inf},
    "numpy": [np.float64("nan"), np.float32(1.5), np.int64(3)],
    "nested": ({"deep": [float("nan"), 2.0]},),
    "fine": 0.25,
}
AS_WRITTEN = {
    "latency_ms": [None, None],
    "worst": {"com_margin": None, "torque_ratio": None},
    "numpy": [None, 1.5, 3],
    "nested": [{"deep": [None, 2.0]}],
    "fine": 0.25,
}


def test_a_written_summary_is_strict_json_with_null_for_what_does_not_exist(tmp_path):
    path = tmp_path / "summary.json"
    summary.write(path, NON_FINITE)
    assert strict_json(path.read_text()) == AS_WRITTEN


def test_the_log_line_is_strict_json_too():
    line = summary.dumps(NON_FINITE)
    assert "\n" not in line
    assert strict_json(line) == AS_WRITTEN

