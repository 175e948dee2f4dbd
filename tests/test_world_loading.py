"""World YAML loading: the shipped worlds, the data model, and every kind of bad input."""
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from common.errors import InputError
from sim.world import BoxObstacle, CylinderObstacle, load_world, parse_world, save_world

WORLDS = Path(__file__).resolve().parents[1] / "missions" / "worlds"

BASE = """\
name: test
arena:
  north_min: 0
  north_max: 20
  east_min: -5
  east_max: 5
  ceiling_m: 4
home_ned: [1, 0, 0]
sites:
  hospital: [5, 2]
obstacles:
  - type: box
    centre_ne: [10, 0]
    size_m: [1, 2, 1.5]
    yaw_deg: 30
people:
  - name: doc
    role: doctor
    position_ned: [6, 2]
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "world.yaml"
    path.write_text(textwrap.dedent(text))
    return path


@pytest.mark.parametrize("name", ["accident_response", "search_and_locate"])
def test_shipped_worlds_load(name):
    world = load_world(WORLDS / f"{name}.yaml")
    assert world.name == name
    assert world.people and world.obstacles
    roles = {p.role for p in world.people}
    assert "victim" in roles


def test_accident_response_has_both_sites_and_roles():
    world = load_world(WORLDS / "accident_response.yaml")
    assert {"hospital", "accident"} <= set(world.sites)
    assert {"doctor", "victim"} <= {p.role for p in world.people}
    arena = world.arena
    assert (arena.north_max - arena.north_min, arena.east_max - arena.east_min) == (30, 20)
    assert 4 <= arena.ceiling_m <= 6


def test_search_world_victim_walks_and_has_occluders():
    world = load_world(WORLDS / "search_and_locate.yaml")
    victim = world.person("victim")
    assert victim.moves
    assert not np.allclose(world.person_position_ned(victim, 0.0),
                           world.person_position_ned(victim, 80.0))
    assert any(o.kind == "vegetation" for o in world.occluders)


def test_base_world_fields(tmp_path):
    world = load_world(write(tmp_path, BASE))
    assert world.environment == "indoor" and world.floor == "tiles"
    assert np.allclose(world.home_ned, [1, 0, 0])
    assert np.allclose(world.sites["hospital"].position_ned, [5, 2, 0])
    box = world.obstacles[0]
    assert isinstance(box, BoxObstacle) and math.isclose(box.yaw_rad, math.radians(30))
    assert world.people[0].role == "doctor" and not world.people[0].moves


def test_round_trip_through_save(tmp_path):
    world = load_world(WORLDS / "search_and_locate.yaml")
    out = tmp_path / "copy.yaml"
    save_world(world, out)
    again = load_world(out)
    assert len(again.obstacles) == len(world.obstacles)
    assert isinstance(again.obstacles[0], CylinderObstacle)
    for t in (0.0, 50.0, 70.0, 200.0):
        assert np.allclose(again.person_position_ned("victim", t),
                           world.person_position_ned("victim", t), atol=1e-3)


# (replace this text in BASE, with this, expected line, expected field, words in the message)
BAD_CASES = [
    ("  ceiling_m: 4\n", "  ceiling_m: 4\n  floor_m: 0\n", 8, "arena.floor_m", "unknown key"),
    ("name: test\n", "name: test\ncolour: red\n", 2, "colour", "unknown key"),
    ("  ceiling_m: 4\n", "  ceiling_m: high\n", 7, "arena.ceiling_m", "must be a number"),
    ("size_m: [1, 2, 1.5]", "size_m: [1, -2, 1.5]", 14, "obstacles[0].size_m[1]",
     "must be positive"),
    ("size_m: [1, 2, 1.5]", "size_m: [1, 2, 9]", 14, "obstacles[0].size_m", "above the ceiling"),
    ("position_ned: [6, 2]", "position_ned: [10, 0.2]", 19, "people[0].position_ned",
     "inside obstacles[0]"),
    ("hospital: [5, 2]", "hospital: [25, 2]", 10, "sites.hospital", "outside the arena"),
    ("home_ned: [1, 0, 0]", "home_ned: [1, 0, 0.5]", 8, "home_ned", "between the floor"),
    ("    role: doctor\n", "    role: doctor\n    speed_mps: 1\n", 19, "people[0].speed_mps",
     "needs a path_ned"),
    ("    position_ned: [6, 2]\n",
     "    position_ned: [6, 2]\n    path_ned: [[14, 0]]\n    speed_mps: 0.5\n", 20,
     "people[0].path_ned[0]", "inside obstacles[0]"),
    ("    position_ned: [6, 2]\n", "    position_ned: [6, 2]\n    shirt_rgb: [300, 0, 0]\n", 20,
     "people[0].shirt_rgb", "0..255"),
    ("    position_ned: [6, 2]\n", "    position_ned: [6, 2]\n    height_m: 3\n", 20,
     "people[0].height_m", "between"),
    ("  - type: box\n", "  - type: pyramid\n", 12, "obstacles[0].type", "must be one of"),
    ("    yaw_deg: 30\n", "    yaw_deg: 30\n    radius_m: 1\n", 16, "obstacles[0].radius_m",
     "unknown key"),
    ("    role: doctor\n", "    role: doctor\n    loop: yes please\n", 19, "people[0].loop",
     "true or false"),
    ("  north_max: 20\n", "  north_max: -20\n", 4, "arena.north_max", "at least 1 m more"),
    ("home_ned: [1, 0, 0]\n", "", 1, "<top>", "missing required key 'home_ned'"),
    ("    position_ned: [6, 2]\n", "    position_ned: [6, 2]\n    build: 3\n", 20,
     "people[0].build", "between"),
    ("    position_ned: [6, 2]\n", "    position_ned: [6, 2]\n    hair: purple\n", 20,
     "people[0].hair", "must be one of"),
    ("    position_ned: [6, 2]\n",
     "    position_ned: [10, 1.6]\n    posture: lying\n    heading_deg: -90\n", 19,
     "people[0].position_ned", "inside obstacles[0]"),     # standing there is clear
    ("    position_ned: [6, 2]\n",
     "    position_ned: [6, 2]\n    posture: lying\n    path_ned: [[3, 2]]\n"
     "    speed_mps: 1\n", 21, "people[0].path_ned", "cannot walk"),
]


@pytest.mark.parametrize("old,new,line,field,words", BAD_CASES)
def test_bad_world_names_file_line_and_field(tmp_path, old, new, line, field, words):
    assert old in BASE
    path = write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(InputError) as caught:
        load_world(path)
    error = caught.value
    assert (error.file, error.line, error.field) == (str(path), line, field), str(error)
    assert words in error.message
    assert str(error).startswith(f"{path}:{line}: {field}: ")


def test_duplicate_person_names_rejected(tmp_path):
    text = BASE + "  - name: doc\n    role: victim\n    position_ned: [3, -2]\n"
    with pytest.raises(InputError) as caught:
        load_world(write(tmp_path, text))
    assert caught.value.field == "people[1].name" and caught.value.line == 20


def test_person_inside_hill_rejected(tmp_path):
    text = BASE + "occluders:\n  - type: hill\n    centre_ne: [6, 2]\n    size_m: [3, 3, 0.5]\n"
    with pytest.raises(InputError) as caught:
        load_world(write(tmp_path, text))
    assert caught.value.field == "people[0].position_ned" and "hill" in caught.value.message


def test_person_may_stand_in_vegetation(tmp_path):
    text = BASE + ("occluders:\n  - type: vegetation\n    centre_ne: [6, 2]\n"
                   "    size_m: [2, 2, 1.2]\n")
    world = load_world(write(tmp_path, text))
    assert world.occluders[0].kind == "vegetation"


def test_not_a_mapping_and_missing_file(tmp_path):
    with pytest.raises(InputError, match="must be a mapping"):
        load_world(write(tmp_path, "- 1\n- 2\n"))
    with pytest.raises(InputError, match="no such file"):
        load_world(tmp_path / "missing.yaml")


def test_parse_plain_data_without_lines():
    with pytest.raises(InputError) as caught:
        parse_world({"arena": {}, "home_ned": [0, 0], "sites": {}}, file="gen")
    assert caught.value.field == "arena" and caught.value.line is None


def test_looping_path_checks_the_way_back(tmp_path):
    text = BASE.replace("    position_ned: [6, 2]\n",
                        "    position_ned: [7, -3]\n    path_ned: [[7, 3], [13, 3]]\n"
                        "    speed_mps: 0.5\n    loop: true\n")
    with pytest.raises(InputError) as caught:
        load_world(write(tmp_path, text))   # 13,3 -> 7,-3 passes through the box at 10,0
    assert caught.value.field == "people[0].loop" and caught.value.line == 22
    assert load_world(write(tmp_path, text.replace("loop: true", "loop: false"))).people[0].moves
