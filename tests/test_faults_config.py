"""Fault plans from YAML: checking with file/line/field, seeded reproducibility, profiles, and
the pieces a dry run wires in (SITL hooks on the simulated clock, camera faults, world edits)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from common.errors import InputError
from common.yamlsource import load_yaml_text
from sim.camera_faults import CameraFaults
from sim.faults_config import PROFILES, load_fault_profile, parse_faults

REPO = Path(__file__).resolve().parents[1]
WORLD = REPO / "missions" / "worlds" / "search_and_locate.yaml"

FULL = """\
faults:
  seed: 4
  perception:
    dropouts_s: [[10, 12], [30, 31.5]]
    miss_probability: 0.2
    false_positives_per_frame: 0.5
  link:
    packet_loss_pct: 5
    blackouts_s: {count: 3, duration_s: [0.5, 1.0], within_s: [20, 100]}
  rejected_commands:
    - {command: MAV_CMD_DO_GRIPPER, result: MAV_RESULT_TEMPORARILY_REJECTED, windows_s: [[50, 60]]}
    - {command: 400}
  position_drift: {rate_ned_mps: [0.01, 0.0, 0.0], windows_s: [[5, 15]]}
  battery: {sag_v: 0.4, capacity_mah: 900}
  wind: {speed_mps: 1.5, windows_s: [[40, 45]]}
"""


def _plan(text: str, seed: int = 0):
    return parse_faults(load_yaml_text(text, "f.yaml")["faults"], file="f.yaml", seed=seed)


def test_every_fault_is_read():
    plan = _plan(FULL)
    assert plan.dropouts_s == ((10.0, 12.0), (30.0, 31.5))
    assert plan.miss_probability == 0.2 and plan.false_positives_per_frame == 0.5
    assert plan.packet_loss == pytest.approx(0.05)
    assert len(plan.blackouts_s) == 3
    assert all(20 <= a and 0.5 <= b - a <= 1.0 for a, b in plan.blackouts_s)
    assert plan.rejected[0].command_id == mavlink.MAV_CMD_DO_GRIPPER
    assert plan.rejected[0].result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert plan.rejected[1].command_id == 400 and plan.rejected[1].result == mavlink.MAV_RESULT_FAILED
    assert plan.drift_ned_mps == (0.01, 0.0, 0.0) and plan.drift_windows_s == ((5.0, 15.0),)
    assert plan.battery_sag_v == 0.4 and plan.sitl_params() == {"BATT_CAPACITY": 900.0}
    assert np.hypot(*plan.wind_ned_mps[:2]) == pytest.approx(1.5)


def test_same_seed_same_plan_other_seed_other_plan():
    assert _plan(FULL, seed=7) == _plan(FULL, seed=7)
    assert _plan(FULL, seed=7).blackouts_s != _plan(FULL, seed=8).blackouts_s
    assert _plan(FULL, seed=7).wind_ned_mps != _plan(FULL, seed=8).wind_ned_mps


def test_profiles_none_is_empty_and_default_is_milder_than_harsh():
    assert load_fault_profile("none").empty
    default, harsh = load_fault_profile("default", seed=1), load_fault_profile("harsh", seed=1)
    assert not default.empty
    assert 0 < default.packet_loss < harsh.packet_loss
    assert 0 < default.miss_probability < harsh.miss_probability
    assert len(default.dropouts_s) < len(harsh.dropouts_s)
    assert np.hypot(*default.wind_ned_mps[:2]) < np.hypot(*harsh.wind_ned_mps[:2])
    assert set(PROFILES) == {"none", "default", "harsh", "radio"}


def test_radio_profile_is_the_link_alone_and_every_blackout_shorter_than_the_gcs_failsafe():
    radio = load_fault_profile("radio", seed=3)
    assert radio.packet_loss == 0.05
    assert len(radio.blackouts_s) == 3
    assert all(0 < end - start <= 3.0 for start, end in radio.blackouts_s)
    assert not radio.dropouts_s and radio.miss_probability is None and not any(radio.wind_ned_mps)


def test_profile_file_and_mission_section(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(FULL, encoding="utf-8")
    assert load_fault_profile(str(path), seed=2) == parse_faults(
        load_yaml_text(FULL, str(path))["faults"], file=str(path), seed=2)
    section = load_yaml_text(FULL)["faults"]
    assert load_fault_profile("mission", 3, section, "m.yaml").miss_probability == 0.2
    assert load_fault_profile("mission", 3, None, "m.yaml").empty
    with pytest.raises(InputError, match="--faults: no fault profile 'gentle'"):
        load_fault_profile("gentle")


@pytest.mark.parametrize("line, text, field", [
    (3, "faults:\n  link:\n    packet_loss_pct: 150\n", "faults.link.packet_loss_pct"),
    (2, "faults:\n  wnd: {speed_mps: 1}\n", "faults.wnd"),
    (3, "faults:\n  perception:\n    dropouts_s: [[5, 2]]\n", "faults.perception.dropouts_s[0]"),
    (3, "faults:\n  rejected_commands:\n    - {command: MAV_CMD_FLY_TO_THE_MOON}\n", "faults.rejected_commands[0].command"),
    (2, "faults:\n  wind: {speed_mps: 1, velocity_ned_mps: [1, 0, 0]}\n", "faults.wind.speed_mps"),
    (2, "faults:\n  battery: {sag_v: .nan}\n", "faults.battery.sag_v"),
    (3, "faults:\n  walkers:\n    - {person: victim, path_ned: [[1, 2]]}\n", "faults.walkers[0].speed_mps"),
    (3, "faults:\n  link:\n    blackouts_s: {count: 2.5}\n", "faults.link.blackouts_s.count"),
])
def test_bad_faults_name_file_line_and_field(line, text, field):
    with pytest.raises(InputError) as error:
        _plan(text)
    assert (error.value.file, error.value.line, error.value.field) == ("f.yaml", line, field)


def test_sitl_hooks_follow_the_windows_on_the_simulated_clock():
    faults = _plan(FULL).sitl_faults()
    faults.update(10.0)
    assert faults.position_drift_ned_mps == (0.01, 0.0, 0.0) and faults.wind_ned_mps == (0.0, 0.0, 0.0)
    assert faults.reject_commands == {400: mavlink.MAV_RESULT_FAILED}
    faults.update(42.0)
    assert faults.position_drift_ned_mps == (0.0, 0.0, 0.0) and np.hypot(*faults.wind_ned_mps[:2]) > 1.4
    faults.update(55.0)
    assert faults.reject_commands[mavlink.MAV_CMD_DO_GRIPPER] == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert faults.battery_sag_v == 0.4 and faults.drop_outgoing == faults.drop_incoming == pytest.approx(0.05)
    blackout_s = faults.blackouts_s[0][0]
    assert faults.drops_outgoing(blackout_s + 0.01) and faults.drops_incoming(blackout_s + 0.01)


@dataclass(frozen=True)
class _Shot:
    rgb: np.ndarray
    depth_m: np.ndarray | None
    people: tuple | None


@dataclass(frozen=True)
class _Box:
    name: str
    box_xyxy_px: np.ndarray
    visible_fraction: float = 1.0
    role: str = "victim"


def _camera(**faults):
    person = _Box("victim", np.array([100.0, 50.0, 130.0, 150.0]), role="victim")
    calls = []

    def capture(pose, t_s):
        calls.append(pose)
        return _Shot(np.full((240, 320, 3), 99, np.uint8), np.ones((240, 320), np.float32), (person,))
    return CameraFaults(**faults), capture, calls


def test_camera_dropout_gives_a_blank_frame_with_nobody():
    faults, capture, _ = _camera(dropouts_s=[(1.0, 2.0)])
    faulty = faults.wrap(capture)
    shot = faulty(None, 1.5)
    assert shot.people == () and not shot.rgb.any() and not shot.depth_m.any()
    assert [p.name for p in faulty(None, 2.5).people] == ["victim"]
    assert faults.frames_dropped == 1


def test_detector_misses_and_false_positives_go_to_the_oracle_noise():
    from perception.detectors.oracle import OracleDetector, OracleNoise
    noise = _plan(FULL).oracle_noise()
    assert (noise.miss_probability, noise.false_positives_per_frame) == (0.2, 0.5)
    assert noise.box_jitter_px == OracleNoise().box_jitter_px           # the rest as the oracle has it
    assert _plan("faults:\n  wind: {speed_mps: 1}\n").oracle_noise() is None
    person = _Box("victim", np.array([100.0, 50.0, 130.0, 150.0]))
    rgb = np.zeros((240, 320, 3), np.uint8)

    def names(seed):
        detector = OracleDetector(noise=noise, seed=seed)
        return [tuple(d.label for d in detector.detect(rgb, [person])) for _ in range(60)]
    first = names(3)
    assert first == names(3) and first != names(4)
    assert 30 < sum(frame.count("victim") for frame in first) < 58          # about a fifth missed
    assert sum(frame.count(None) for frame in first) > 10                  # about one every other frame


def test_camera_renders_from_the_true_position_under_drift():
    @dataclass(frozen=True)
    class Pose:
        position_ned: np.ndarray
    faults, capture, calls = _camera()
    faulty = faults.wrap(capture, lambda: np.array([0.5, -0.25, 0.0]))
    faulty(Pose(np.array([1.0, 1.0, -1.5])), 0.0)
    assert np.allclose(calls[0].position_ned, [1.5, 0.75, -1.5])


def test_world_gets_extra_occluders_and_a_walking_person():
    from sim.world import load_world
    world = load_world(WORLD)
    plan = _plan("faults:\n  occluders:\n    - {type: vegetation, centre_ne: [12, -4], size_m: [1, 1, 1.5]}\n"
                 "  walkers:\n    - {person: victim, path_ned: [[20, 0], [22, 0]], speed_mps: 0.5, start_s: 10}\n")
    changed = plan.apply_to_world(world)
    assert len(changed.occluders) == len(world.occluders) + 1
    walker = changed.people[0]
    assert np.allclose(changed.person_position_ned(walker, 0.0)[:2], world.people[0].position_ned[:2])
    assert np.allclose(changed.person_position_ned(walker, 1000.0)[:2], [22.0, 0.0])


def test_world_edits_are_checked_like_a_world_file():
    from sim.world import load_world
    world = load_world(WORLD)
    with pytest.raises(InputError, match="no person named 'doctor'"):
        _plan("faults:\n  walkers:\n    - {person: doctor, path_ned: [[20, 0]], speed_mps: 0.5}\n").apply_to_world(world)
    with pytest.raises(InputError, match="occluders") as error:
        _plan("faults:\n  occluders:\n    - {type: cloud, centre_ne: [12, -4], size_m: [1, 1, 1]}\n").apply_to_world(world)
    assert error.value.file == "f.yaml"


def test_mission_faults_section_is_checked_by_the_loader(tmp_path):
    from mission.loader import load_mission
    mission_text = (REPO / "missions" / "search_and_locate.yaml").read_text(encoding="utf-8")
    mission_text = mission_text.replace("world: worlds/", f"world: {REPO}/missions/worlds/")
    good = tmp_path / "good.yaml"
    good.write_text(mission_text + "faults:\n  wind: {speed_mps: 0.5}\n", encoding="utf-8")
    assert load_mission(good).faults["wind"]["speed_mps"] == 0.5
    bad = tmp_path / "bad.yaml"
    bad.write_text(mission_text + "faults:\n  wind: {speed_mps: fast}\n", encoding="utf-8")
    with pytest.raises(InputError) as error:
        load_mission(bad)
    assert error.value.field == "faults.wind.speed_mps"
    assert error.value.line == len(mission_text.splitlines()) + 2
