"""Mission files: a good one loads and validates; each kind of bad one is exit 2 with one line
naming the file, the line and the field."""
from __future__ import annotations

import re
import textwrap

import pytest

from mission.cli import main
from mission.loader import load_mission
from mission.schema import ApproachStep, FindStep, GotoStep, GripStep, TakeoffStep

GOOD = """\
name: handover
vehicle:
  altitude_m: 1.5
  speed_mps: 0.3
safety:
  standoff_m: 1.0
  geofence: {north_min_m: -2, north_max_m: 20, east_min_m: -10, east_max_m: 10, ceiling_m: 4}
sites:
  hospital: [6.0, -6.0]
  accident: [15.0, 4.0]
steps:
  - takeoff
  - goto: hospital
  - find: {role: doctor, near: hospital, timeout_s: 30}
  - approach: {target: doctor}
  - grip: grab
  - goto: {site: accident, via: [[10, 0]]}
  - rtl
"""


def write(tmp_path, text: str):
    path = tmp_path / "mission.yaml"
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def test_good_mission_loads_with_defaults_and_lines(tmp_path):
    mission = load_mission(write(tmp_path, GOOD))
    kinds = [type(s) for s in mission.steps]
    assert kinds[:5] == [TakeoffStep, GotoStep, FindStep, ApproachStep, GripStep]
    approach = mission.steps[3]
    assert approach.near == "hospital" and approach.standoff_m == 1.0 and approach.line == 15
    assert mission.steps[5].via_ne == ((10.0, 0.0),)
    assert mission.planner.kind == "diffusion" and mission.perception.detector == "yolo"
    assert mission.safety.geofence.ceiling_m == 4


def test_validate_prints_the_tree_with_guards_and_safe_state(tmp_path, capsys):
    assert main(["validate", str(write(tmp_path, GOOD))]) == 0
    out = capsys.readouterr().out
    for name in ("Safety guards", "Link alive", "Battery above 20%", "Inside geofence", "Preflight check",
                 "Coast to last known doctor goal", "Yaw scan", "Expanding square around hospital",
                 "Fly to 1 m from doctor", "Safe state"):
        assert name in out


BAD = {
    "yaml syntax": (GOOD.replace("  speed_mps: 0.3", "  speed_mps: [0.3"), 5, None),  # where the parser noticed
    "not a mapping": ("- takeoff\n- land\n", 1, None),
    "missing name": (GOOD.replace("name: handover\n", ""), 1, "name"),
    "unknown top-level field": (GOOD + "extra: 1\n", 19, "extra"),
    "wrong type": (GOOD.replace("altitude_m: 1.5", "altitude_m: high"), 3, "vehicle.altitude_m"),
    "speed above the safety limit": (GOOD.replace("speed_mps: 0.3", "speed_mps: 3.0"), 4, "vehicle.speed_mps"),
    "unknown step": (GOOD.replace("  - grip: grab", "  - dance: 3"), 16, "steps[4]"),
    "unknown site": (GOOD.replace("  - goto: hospital", "  - goto: pharmacy"), 13, "steps[1].goto.site"),
    "find without role": (GOOD.replace("{role: doctor, near: hospital, timeout_s: 30}", "{near: hospital}"), 14,
                          "steps[2].find.role"),
    "approach of nobody found": (GOOD.replace("approach: {target: doctor}", "approach: {target: nurse}"), 15,
                                 "steps[3].approach.target"),
    "bad grip action": (GOOD.replace("grip: grab", "grip: squeeze"), 16, "steps[4].grip.action"),
    "flying before take-off": (GOOD.replace("  - takeoff\n", ""), 12, "steps[0]"),
    "negative timeout": (GOOD.replace("timeout_s: 30", "timeout_s: -5"), 14, "steps[2].find.timeout_s"),
    "geofence inverted": (GOOD.replace("north_max_m: 20", "north_max_m: -5"), 7, "safety.geofence.north_max_m"),
    "NUL in a file path": (GOOD.replace("name: handover\n", 'name: handover\nworld: "hall\\0.yaml"\n'), 2, "world"),
    "a choice written as null": (GOOD.replace("steps:\n", "planner: {kind: null}\nsteps:\n"), 11, "planner.kind"),
    "duplicate key": (GOOD.replace("  speed_mps: 0.3\n", "  speed_mps: 0.3\n  speed_mps: 0.4\n"), 5, None),
    "stand-off inside the safety stand-off": (GOOD.replace("approach: {target: doctor}",
                                                           "approach: {target: doctor, standoff_m: 0.5}"), 15,
                                              "steps[3].approach.standoff_m"),
}


@pytest.mark.parametrize("kind", sorted(BAD))
def test_malformed_mission_is_exit_2_with_one_line_naming_the_line(tmp_path, capsys, kind):
    text, line, field = BAD[kind]
    path = write(tmp_path, text)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert re.search(rf"{re.escape(str(path))}:{line}: ", err), err
    if field is not None:
        assert f": {field}: " in err, err


def test_missing_file_is_exit_2(tmp_path, capsys):
    assert main(["validate", str(tmp_path / "nope.yaml")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_shipped_missions_validate(capsys):
    for path in ("missions/accident_response.yaml", "missions/search_and_locate.yaml"):
        assert main(["validate", path]) == 0
    assert "Fly to accident" in capsys.readouterr().out
