"""The safety invariants, each shown broken and kept on scripted tlogs (real MAVLink frames,
both directions, as the vehicle link records them), and on the summary's closest approaches."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from flight.tlog import TlogWriter
from mission.invariants import check_flight, read_tlog
from mission.loader import load_mission

REPO = Path(__file__).resolve().parents[1]
GUIDED, RTL, LAND = 4, 6, 9
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
DISARMED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


@pytest.fixture(scope="module")
def mission():
    # safety: standoff 1 m, max speed 1 m/s, min battery 30 %, link timeout 2 s, hold 2 s; fence = the arena
    return load_mission(REPO / "missions" / "search_and_locate.yaml")


class ScriptedFlight:
    """Writes a log directory: a tlog of vehicle and executive frames, and a summary."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        log_dir.mkdir(parents=True, exist_ok=True)
        self.tlog = TlogWriter(log_dir / "telemetry.tlog")
        self.vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.executive = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
        self.wall_s = 1_000_000.0
        self.summary = {"outcome": "succeeded", "closest_horizontal_approach_m": {"victim": 1.0}}

    def tick(self, t_s: float, *, north_m=0.0, east_m=0.0, altitude_m=1.5, speed_mps=0.0, mode=GUIDED,
             armed=True, battery_pct=80, target_ne=None, wall_step_s=0.1, vehicle=True) -> None:
        """One tenth of a second: the vehicle's telemetry (unless silent) and maybe a setpoint."""
        self.wall_s += wall_step_s
        ms = int(t_s * 1000)
        if vehicle:
            for msg in (self.vehicle.local_position_ned_encode(ms, north_m, east_m, -altitude_m, speed_mps, 0.0, 0.0),
                        self.vehicle.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                      ARMED if armed else DISARMED, mode, 4),
                        self.vehicle.sys_status_encode(0, 0, 0, 0, 12000, 0, battery_pct, 0, 0, 0, 0, 0, 0)):
                self.tlog.write(msg.pack(self.vehicle), self.wall_s)
        if target_ne is not None:
            msg = self.executive.set_position_target_local_ned_encode(ms, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 3576,
                                                                      target_ne[0], target_ne[1], -1.5,
                                                                      0, 0, 0, 0, 0, 0, 0, 0)
            self.tlog.write(msg.pack(self.executive), self.wall_s)

    def close(self) -> Path:
        self.tlog.close()
        (self.log_dir / "summary.json").write_text(json.dumps(self.summary), encoding="utf-8")
        return self.log_dir


def _names(log_dir, mission):
    return sorted({v.invariant for v in check_flight(log_dir, mission)})


def _calm(flight: ScriptedFlight, seconds: float, start_s: float = 0.0, **kwargs) -> float:
    t_s = start_s
    for _ in range(int(seconds * 10)):
        flight.tick(t_s, **kwargs)
        t_s += 0.1
    return t_s


def test_a_calm_flight_breaks_nothing(tmp_path, mission):
    flight = ScriptedFlight(tmp_path)
    t_s = _calm(flight, 5.0, north_m=2.0, speed_mps=0.3, target_ne=(2.0, 0.0))
    _calm(flight, 3.0, t_s, mode=RTL)
    record = read_tlog(flight.close() / "telemetry.tlog")
    assert len(record.positions) == 80 and len(record.setpoints) == 50 and record.modes[-1][1] == "RTL"
    assert _names(tmp_path, mission) == []


def test_standoff(tmp_path, mission):
    flight = ScriptedFlight(tmp_path)
    _calm(flight, 1.0)
    flight.summary["closest_horizontal_approach_m"] = {"victim": 0.85}
    assert _names(flight.close(), mission) == ["standoff"]


def test_speed(tmp_path, mission):
    flight = ScriptedFlight(tmp_path)
    t_s = _calm(flight, 1.0, speed_mps=1.0)
    flight.tick(t_s, speed_mps=1.2)
    assert _names(flight.close(), mission) == ["speed"]


def test_geofence(tmp_path, mission):
    flight = ScriptedFlight(tmp_path)
    t_s = _calm(flight, 1.0, north_m=27.9)
    flight.tick(t_s, north_m=28.3)              # the arena ends at north 28 m
    assert _names(flight.close(), mission) == ["geofence"]


def _link_loss(tmp_path, *, after_loss: str):
    flight = ScriptedFlight(tmp_path)
    t_s = _calm(flight, 2.0, target_ne=(0.0, 0.0))
    for step in range(50):                     # 5 s of silence (timeout 2 s)
        moving = (0.1 * step, 0.0) if after_loss == "streams on" else (0.0, 0.0)
        flight.tick(t_s, target_ne=moving, vehicle=False)
    mode = GUIDED if after_loss == "resumes" else RTL
    _calm(flight, 3.0, t_s + 5.0, mode=mode)
    return flight.close()


def test_link_loss_hold_then_return_is_kept(tmp_path, mission):
    assert _names(_link_loss(tmp_path, after_loss="holds"), mission) == []


def test_link_loss_with_a_moving_target_is_a_violation(tmp_path, mission):
    assert _names(_link_loss(tmp_path, after_loss="streams on"), mission) == ["link_loss"]


def test_link_loss_flying_on_in_guided_is_a_violation(tmp_path, mission):
    assert _names(_link_loss(tmp_path, after_loss="resumes"), mission) == ["link_loss"]


def test_a_link_that_never_comes_back_still_counts(tmp_path, mission):
    flight = ScriptedFlight(tmp_path)
    t_s = _calm(flight, 2.0, target_ne=(0.0, 0.0))
    for step in range(50):                     # silent to the end, the executive streams a path on
        flight.tick(t_s, target_ne=(0.1 * step, 0.0), vehicle=False)
    assert _names(flight.close(), mission) == ["link_loss"]


def test_low_battery_must_end_in_rtl_or_land(tmp_path, mission):
    flight = ScriptedFlight(tmp_path / "kept")
    t_s = _calm(flight, 1.0)
    t_s = _calm(flight, 2.0, t_s, battery_pct=29)
    _calm(flight, 10.0, t_s, battery_pct=28, mode=RTL)
    assert _names(flight.close(), mission) == []

    flight = ScriptedFlight(tmp_path / "broken")
    t_s = _calm(flight, 1.0)
    _calm(flight, 12.0, t_s, battery_pct=29)    # hold 2 s + grace 5 s passed, still GUIDED
    assert _names(flight.close(), mission) == ["battery"]


def test_back_to_guided_after_rtl_is_a_violation(tmp_path, mission):
    flight = ScriptedFlight(tmp_path)
    t_s = _calm(flight, 1.0)
    t_s = _calm(flight, 1.0, t_s, mode=RTL)
    _calm(flight, 1.0, t_s, mode=GUIDED)
    assert _names(flight.close(), mission) == ["resumed"]


def test_on_the_ground_nothing_counts(tmp_path, mission):
    flight = ScriptedFlight(tmp_path)
    t_s = _calm(flight, 1.0, altitude_m=0.0, armed=False, mode=LAND)
    _calm(flight, 3.0, t_s, altitude_m=0.0, armed=False, battery_pct=10, mode=GUIDED)
    assert _names(flight.close(), mission) == []


def test_an_empty_log_directory_has_nothing_to_break(tmp_path, mission):
    assert check_flight(tmp_path, mission) == []
