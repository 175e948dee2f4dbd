"""The world frame against a drifting estimate: the scan match, the drift filter, the link's
frame and the fence kept in both frames."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from flight.telemetry import TelemetryCache
from flight.world_frame import WorldFrame
from mission.context import MissionContext
from mission.relocalise import FREE_STEP_M, MAX_SHIFT_RATE_MPS, DriftFilter, Fix, FramePrior, Relocaliser
from mission.schema import Geofence
from perception.scan_match import ReferenceMap

RESOLUTION_M = 0.1
ORIGIN_NE = np.array([-5.0, -5.0])
SHAPE = (100, 100)


def _scene_ne() -> np.ndarray:
    """Standing points of a small yard: an L of walls and a crate (every 5 cm)."""
    wall_north = np.column_stack([np.full(80, 3.0), np.linspace(-3.0, 1.0, 80)])
    wall_east = np.column_stack([np.linspace(-2.0, 3.0, 100), np.full(100, 1.0)])
    crate = np.array([[x, y] for x in np.linspace(-1.5, -1.0, 10) for y in np.linspace(-2.5, -2.0, 10)])
    return np.vstack([wall_north, wall_east, crate])


def _surveyed(points_ne: np.ndarray) -> ReferenceMap:
    reference = ReferenceMap(ORIGIN_NE, RESOLUTION_M, SHAPE)
    cells = reference.cells_of(points_ne)
    reference.insert(cells)
    reference.insert(cells)     # seen in two frames: reference
    return reference


def test_the_match_finds_the_shift_a_drift_put_on_the_points():
    reference = _surveyed(_scene_ne())
    drift_ne = np.array([0.3, -0.2])
    fix = reference.match(reference.cells_of(_scene_ne() + drift_ne), window_m=0.8)
    assert fix is not None
    np.testing.assert_allclose(fix.shift_ne, drift_ne, atol=0.11)
    assert np.sqrt(np.max(np.linalg.eigvalsh(fix.covariance_ne))) < 0.15


def test_one_wall_pins_the_shift_across_it_and_leaves_it_loose_along_it():
    wall = np.column_stack([np.full(120, 3.0), np.linspace(-4.0, 4.0, 120)])   # runs east-west
    reference = _surveyed(wall)
    fix = reference.match(reference.cells_of(wall + [0.2, 0.0]), window_m=0.8)
    assert fix is not None
    assert fix.shift_ne[0] == pytest.approx(0.2, abs=0.11)
    assert fix.covariance_ne[1, 1] > 9 * fix.covariance_ne[0, 0]   # along the wall: unknown


def test_points_off_the_survey_give_no_fix():
    reference = _surveyed(_scene_ne())
    elsewhere = np.column_stack([np.full(100, -4.0), np.linspace(-4.0, 4.0, 100)])
    assert reference.match(reference.cells_of(elsewhere), window_m=0.8) is None
    assert ReferenceMap(ORIGIN_NE, RESOLUTION_M, SHAPE).match(reference.cells_of(_scene_ne()), 0.8) is None


def test_a_shift_beyond_the_window_is_not_taken_for_one_inside_it():
    reference = _surveyed(_scene_ne())
    fix = reference.match(reference.cells_of(_scene_ne() + [0.9, 0.0]), window_m=0.5)
    assert fix is None


def test_the_relocaliser_measures_the_offset_and_refuses_an_implausible_one():
    relocaliser = Relocaliser(ORIGIN_NE, RESOLUTION_M, SHAPE)
    scene = _scene_ne()
    known = FramePrior(np.zeros(2), np.zeros(2), np.eye(2) * 1e-4)
    for t_s in (0.0, 0.5):        # the first frames, frame known well: surveyed
        relocaliser.observe(scene, [], known, t_s)
    assert relocaliser.reference.cells > 0
    # later, the estimate has drifted 0.4 m north: the points come out 0.4 m north
    later = FramePrior(np.zeros(2), np.array([0.3, 0.0]), np.eye(2) * 0.04)
    fix = relocaliser.observe(scene + [0.4, 0.0], [], later, 20.0)
    assert fix is not None
    np.testing.assert_allclose(fix.offset_ne, [0.4, 0.0], atol=0.11)
    # the same shift against a prior sure (to 3 cm) that the drift went east is an outlier
    certain = FramePrior(np.zeros(2), np.array([0.0, 0.3]), np.eye(2) * 1e-3)
    assert relocaliser.observe(scene + [0.4, 0.0], [], certain, 20.5) is None
    assert relocaliser.rejected == 1


def test_points_near_a_person_are_not_matched_or_surveyed():
    relocaliser = Relocaliser(ORIGIN_NE, RESOLUTION_M, SHAPE)
    person = np.array([[0.0, -3.0]])
    body = person + np.array([[dx, dy] for dx in np.linspace(-0.2, 0.2, 5) for dy in np.linspace(-0.2, 0.2, 5)])
    known = FramePrior(np.zeros(2), np.zeros(2), np.eye(2) * 1e-4)
    relocaliser.observe(np.vstack([_scene_ne(), body]), person.tolist(), known, 0.0)
    relocaliser.observe(np.vstack([_scene_ne(), body]), person.tolist(), known, 0.5)
    field = relocaliser.reference.field()
    row, col = ((person[0] - ORIGIN_NE) / RESOLUTION_M).astype(int)
    assert field[row, col] < 0.1


def test_the_filter_learns_a_steady_drift_and_predicts_it_between_fixes():
    rate_ne = np.array([0.02, -0.01])
    drift = DriftFilter(0.02)
    for step in range(1, 121):          # a fix a second for two minutes
        t_s = float(step)
        drift.predict(t_s)
        drift.update(Fix(t_s, rate_ne * t_s, np.eye(2) * 0.01, 0.9))
    np.testing.assert_allclose(drift.x[2:], rate_ne, atol=0.004)
    drift.predict(150.0)                # thirty seconds without a fix
    np.testing.assert_allclose(drift.x[:2], rate_ne * 150.0, atol=0.15)


def test_the_applied_offset_moves_gently():
    drift = DriftFilter(0.02)
    drift.x[:2] = [1.0, 0.0]
    applied = drift.step_applied(1.0)
    assert np.linalg.norm(applied) == pytest.approx(MAX_SHIFT_RATE_MPS)
    for _ in range(20):
        applied = drift.step_applied(1.0)
    np.testing.assert_allclose(applied, [1.0, 0.0])


def test_no_drift_means_no_correction():
    assert not DriftFilter(0.0).enabled


def test_the_link_frame_reports_world_positions_and_sends_autopilot_ones():
    frame = WorldFrame()
    telemetry = TelemetryCache().snapshot()
    telemetry = type(telemetry)(**{**telemetry.__dict__, "position_ned": np.array([5.0, 2.0, -1.5]),
                                   "home_ned": np.array([0.0, 0.0, 0.0])})
    assert frame.to_world(telemetry) is telemetry      # home recorded with no offset
    frame.offset_ne = [1.0, -0.5]        # the estimate has walked 1 m north, 0.5 m west
    world = frame.to_world(telemetry)
    np.testing.assert_allclose(world.position_ned, [4.0, 2.5, -1.5])
    np.testing.assert_allclose(world.home_ned, [0.0, 0.0, 0.0])     # the point home names stays put
    moved = type(telemetry)(**{**telemetry.__dict__, "home_ned": np.array([2.0, 0.0, 0.0])})
    np.testing.assert_allclose(frame.to_world(moved).home_ned, [1.0, 0.5, 0.0])   # set now: today's offset
    np.testing.assert_allclose(frame.to_autopilot(world.position_ned), telemetry.position_ned)
    with pytest.raises(ValueError):
        frame.offset_ne = [np.nan, 0.0]


class _Link:
    def __init__(self) -> None:
        self.world = WorldFrame()


def test_the_fence_holds_in_both_frames():
    fence = Geofence(-2.0, 28.0, -10.0, 10.0, 6.0)
    ctx = MissionContext(SimpleNamespace(safety=SimpleNamespace(geofence=fence)))
    ctx.link = _Link()
    assert ctx.fence_in_world(fence) == fence
    ctx.link.world.offset_ne = [0.0, 1.5]    # the autopilot puts everything 1.5 m further east
    shrunk = ctx.fence_in_world(fence)
    assert (shrunk.east_min_m, shrunk.east_max_m) == (-10.0, 8.5)
    assert (shrunk.north_min_m, shrunk.north_max_m) == (-2.0, 28.0)
    assert ctx.fence_in_world(None) is None
    assert ctx.geofence == shrunk


@pytest.mark.e2e
@pytest.mark.slow
@pytest.mark.parametrize("autopilot_takes_fixes", [True, False])
def test_a_drifting_estimate_is_held_on_the_world_through_a_whole_mission(tmp_path, autopilot_takes_fixes):
    """3 m of drift over the accident response: corrected in the autopilot's EKF (external
    navigation) or on the executive's side, the belief stays within 1.5 m of the truth (out of
    the surveyed area the fixes stop and the drift runs on until the next), the mission
    succeeds, and no invariant (the reported-position geofence among them) breaks."""
    from common.yamlsource import load_yaml_text
    from mission.dryrun import dry_run
    from mission.invariants import check_flight
    from mission.loader import load_mission
    from perception.camera import CameraIntrinsics
    from sim.faults_config import parse_faults

    faults = parse_faults(load_yaml_text("position_drift: {rate_ned_mps: [0.012, -0.008, 0.0]}\n", "drift.yaml"),
                          file="drift.yaml", seed=0)
    mission = load_mission("missions/accident_response.yaml")
    log_dir = tmp_path / "log"
    # the dry run's own camera (320x240): at 160x120 the fixes come too seldom for the autopilot's path
    summary = dry_run(mission, log_dir, speedup=20.0, intrinsics=CameraIntrinsics.d455(320, 240), faults=faults,
                      sitl_params_override=None if autopilot_takes_fixes else {"EK3_SRC1_POSXY": 3})
    assert summary["outcome"] == "succeeded", summary["reason"]
    assert check_flight(log_dir, mission) == []
    frame = summary["world_frame"]
    assert frame["corrected_by_autopilot"] is autopilot_takes_fixes
    corrected_ne = frame["corrected_ne"] if autopilot_takes_fixes else frame["offset_ne"]
    true_drift_m = 0.0144 * summary["duration_s"]
    assert true_drift_m > 3.0
    assert np.linalg.norm(corrected_ne) > true_drift_m - 1.0
    assert summary["position_error_m"]["largest"] < 1.5
    assert frame["fixes"] > 50


def test_the_preflight_learns_whether_the_autopilot_takes_the_fixes(tmp_path, capsys):
    from conftest import vehicle_board
    from mission.behaviours.preflight import PreflightCheck
    from mission.cli import main
    from mission.loader import load_mission
    from sim.sitl.params import ParamStore, read_param_file

    from flight.errors import CommandTimeout

    class ParamLink:
        source_system = 1

        def __init__(self, values: dict[str, float], lacking: tuple[str, ...] = ()) -> None:
            self.store, self.values, self.lacking = ParamStore(), values, lacking

        def get_param(self, name: str) -> float:
            if name in self.lacking:
                raise CommandTimeout(f"PARAM_REQUEST_READ {name}", 1, 0.2)
            return self.values.get(name, self.store[name] if name in self.store else 0.0)

    mission = load_mission("missions/accident_response.yaml")
    assert mission.vehicle.estimate_drift_mps > 0
    vehicle_board(POSITION_OK=True, BATTERY_PCT=100.0)
    for target, takes in (("builtin", True), ("ardupilot", False)):
        assert main(["sitl-params", "missions/accident_response.yaml", "--for", target]) == 0
        path = tmp_path / f"{target}.parm"
        path.write_text(capsys.readouterr().out)
        values, _ = read_param_file(str(path))
        ctx = MissionContext(mission, link=ParamLink(values))
        assert PreflightCheck(ctx, needs_gripper=True).problems() == []
        assert ctx.external_nav is takes
    values, _ = read_param_file(str(tmp_path / "builtin.parm"))
    ctx = MissionContext(mission, link=ParamLink(values, lacking=("VISO_TYPE",)))   # not an ArduPilot
    assert PreflightCheck(ctx, needs_gripper=True).problems() == []
    assert ctx.external_nav is False


@pytest.mark.e2e
@pytest.mark.parametrize("takes_fixes", [True, False])
def test_the_sitl_ekf_takes_a_position_fix_only_as_external_navigation(takes_fixes):
    import time

    from flight.link import VehicleLink
    from sim.sitl import SitlAutopilot, SitlConfig
    from sim.sitl.vehicle import EXTERNAL_NAV_GAIN

    params = {"VISO_TYPE": 1, "EK3_SRC1_POSXY": 6 if takes_fixes else 3}
    sitl = SitlAutopilot("tcpin:127.0.0.1:0", speedup=20.0, config=SitlConfig(ekf_ready_s=0.5, params=params)).start()
    link = VehicleLink(sitl.connect_url, link_timeout_s=5.0)
    try:
        link.connect(timeout_s=10.0)
        reported = link.wait_position_estimate(timeout_s=20.0)
        before_ned = np.array(reported.position_ned, dtype=float)
        link.send_vision_position(before_ned + [1.0, -0.4, 0.0], np.eye(2) * 0.01, reported.vehicle_time_s)
        expected_ned = before_ned + (EXTERNAL_NAV_GAIN * np.array([1.0, -0.4, 0.0]) if takes_fixes else 0.0)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            estimate_ned = np.asarray(sitl.state.estimated_position_ned, dtype=float)
            if takes_fixes and np.allclose(estimate_ned, expected_ned, atol=0.02):
                break
            time.sleep(0.01)
        if not takes_fixes:       # given time to arrive, it was ignored
            assert link.wait_received(link.packets_received + 20, timeout_s=5.0)
        np.testing.assert_allclose(sitl.state.estimated_position_ned, expected_ned, atol=0.02)
        np.testing.assert_allclose(sitl.state.position_ned, before_ned, atol=0.02)   # the vehicle did not move
    finally:
        link.close()
        sitl.stop()


def _fly_fed(drift_ne: np.ndarray, bias_ne: np.ndarray, steps: int = 600) -> list[float]:
    """Fixes every 0.5 s sent to an EKF that takes half of each correction; the autopilot's
    offset over time, for a drift ``drift_ne`` (m/s) and a matcher that errs by ``bias_ne``."""
    drift = DriftFilter(0.02)
    offset_ne = np.zeros(2)
    offsets = []
    for step in range(1, steps + 1):
        t_s = 0.5 * step
        offset_ne = offset_ne + drift_ne * 0.5
        drift.predict(t_s)
        correction = drift.fed(Fix(t_s, offset_ne + bias_ne, np.eye(2) * 0.0025, 1.0))
        if correction is not None:
            offset_ne = offset_ne - 0.5 * correction
        offsets.append(float(np.linalg.norm(offset_ne)))
    return offsets


def test_fixes_sent_to_the_autopilot_never_run_the_estimate_away():
    # no drift, a matcher 5 cm off: the estimate settles 5 cm off, however long it flies
    assert max(_fly_fed(np.zeros(2), np.array([0.05, 0.0]))) < 0.1
    # a steady 2 cm/s drift: corrected as it comes
    assert max(_fly_fed(np.array([0.02, -0.01]), np.zeros(2))[20:]) < 0.1


def test_a_large_correction_goes_in_steps_and_what_is_left_is_kept():
    from mission.relocalise import CAREFUL_STEP_M, FREE_STEP_M

    drift = DriftFilter(0.02)
    drift.predict(60.0)
    sent = drift.fed(Fix(60.0, np.array([1.0, 0.0]), np.eye(2) * 1e-4, 1.0), FREE_STEP_M)
    np.testing.assert_allclose(sent, [FREE_STEP_M, 0.0], atol=1e-6)
    # the rest is still expected: the next frame's match window is centred on it
    assert drift.prior().mean_ne[0] == pytest.approx(1.0 - FREE_STEP_M, abs=0.01)
    beside_someone = drift.fed(Fix(60.5, np.array([1.0 - FREE_STEP_M, 0.0]), np.eye(2) * 1e-4, 1.0),
                               CAREFUL_STEP_M)
    assert np.linalg.norm(beside_someone) == pytest.approx(CAREFUL_STEP_M)


def test_late_fixes_do_not_ask_again_for_what_was_sent_since_their_frame():
    # frames matched 2 s after they were taken (a loaded host), an EKF that takes each
    # correction whole, 0.5 m off at the start and no drift: corrected once, not over and over
    drift = DriftFilter(0.02)
    offset_ne, history = np.array([0.5, 0.0]), []
    offsets = []
    for step in range(1, 200):
        t_s = 0.5 * step
        history.append((t_s, offset_ne.copy()))
        if step <= 4:
            continue
        frame_s, seen_ne = history[-5]            # the frame of four fixes ago
        drift.predict(t_s)
        correction = drift.fed(Fix(frame_s, seen_ne, np.eye(2) * 0.0025, 1.0), FREE_STEP_M, now_s=t_s)
        if correction is not None:
            offset_ne = offset_ne - correction
        offsets.append(float(np.linalg.norm(offset_ne)))
    assert max(offsets) < 0.6 and offsets[-1] < 0.05


@pytest.mark.e2e
@pytest.mark.slow
def test_with_no_drift_the_fixes_leave_the_estimate_on_the_truth(tmp_path):
    """The README's dry run: no faults at all, the EKF taking the fixes. Its estimate moves
    only by the fixes' own errors; the camera must see from the truth, not from the estimate
    (drawn at the estimate, the world moved with each correction and the next fix asked for it
    again: 3.4 m corrected and the return flown into the partition wall)."""
    from mission.dryrun import dry_run
    from mission.loader import load_mission
    from mission.schema import PerceptionConfig
    from perception.camera import CameraIntrinsics
    import dataclasses

    mission = load_mission("missions/accident_response.yaml")
    mission = dataclasses.replace(mission, perception=dataclasses.replace(mission.perception, detector="oracle"))
    assert isinstance(mission.perception, PerceptionConfig)
    summary = dry_run(mission, tmp_path / "log", speedup=100.0, intrinsics=CameraIntrinsics.d455(320, 240))
    assert summary["outcome"] == "succeeded", summary["reason"]
    assert summary["world_frame"]["corrected_by_autopilot"]
    assert np.linalg.norm(summary["world_frame"]["corrected_ne"]) < 0.5
    assert summary["position_error_m"]["largest"] < 0.3
