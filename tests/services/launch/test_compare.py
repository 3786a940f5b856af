"""``seiko compare``'s table: the balance figures of several physics runs side by side."""

from __future__ import annotations

from seiko.services.launch.compare import format_comparison


def summary(fell: bool, height: float, slips: dict[str, float]) -> dict:
    return {
        "sim_time": 26.0, "fell": fell, "fall_time": 6.4 if fell else None, "slipped": max(slips.values()) > 0.01,
        "base_height_error_max": height, "base_tilt_error_max_deg": 0.6, "slip_max": slips,
        "limits": {"base_height": 0.05, "slip": 0.01},
    }


def test_the_runs_are_columns_and_missing_contacts_are_dashes():
    table = format_comparison({
        "SEIKO": summary(False, 0.0005, {"left_foot": 0.0001, "left_hand": 0.005}),
        "plain IK": summary(True, 1.2, {"left_foot": 0.3}),
    })
    lines = table.splitlines()
    assert "fall: base height error > 50 mm" in lines[0] and "slip limit 10 mm" in lines[0]
    assert lines[1].split() == ["SEIKO", "plain", "IK"]
    rows = {line.split("   ")[0].strip(): line for line in lines[2:]}
    assert rows["fell"].split()[1:] == ["no", "YES,", "at", "6.4", "s"]
    assert rows["base height error max"].split()[-4:] == ["0.5", "mm", "1200.0", "mm"]
    assert rows["slip left_hand"].split()[-3:] == ["5.0", "mm", "-"]
    assert rows["slipped (> limit)"].split()[-2:] == ["no", "YES"]
