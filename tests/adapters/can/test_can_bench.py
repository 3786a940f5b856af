"""The benchmark entry runs both cases and reports numbers (values printed, not asserted)."""

from __future__ import annotations

import math

import pytest

from seiko.adapters.can import bench
from seiko.adapters.can.joint_map import loads_joint_map

pytestmark = pytest.mark.integration


def test_synthetic_map_is_valid():
    jm = loads_joint_map(bench.synthetic_map_toml(7, 800))
    assert len(jm.joints) == 7 and set(jm.channels) == {"can0", "can1", "can2"}
    assert jm.driver.rate_hz == 800.0


def test_run_reports_both_cases(capsys):
    results = bench.run(n_joints=3, rate_hz=500, seconds=0.8)
    out = capsys.readouterr().out
    assert "CAN bench [virtual]" in out and "CAN bench [zenoh  ]" in out
    for case in ("virtual", "zenoh"):
        r = results[case]
        assert r["ticks"] > 0 and r["rate_hz"] > 0 and r["period_p99_ms"] >= r["period_median_ms"]
        assert math.isfinite(r["max_tracking_error_rad"]) and r["faults"] == {}
