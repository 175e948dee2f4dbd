"""``humandiffusion sitl-params``: a parameter file that makes an autopilot's preflight pass, and
the built-in SITL's ``--param-file`` reader."""
from __future__ import annotations

import pytest

from flight.errors import CommandTimeout
from mission.behaviours.preflight import PreflightCheck
from mission.cli import EXIT_BAD_INPUT, main
from mission.context import MissionContext
from mission.loader import load_mission
from sim.sitl.params import ParamStore, read_param_file

from conftest import vehicle_board

MISSION = "missions/accident_response.yaml"


class _ParamLink:
    """An autopilot that holds the built-in SITL's defaults overridden by a .parm file."""

    source_system = 1

    def __init__(self, values: dict[str, float]) -> None:
        self.store = ParamStore()
        self.values = values

    def get_param(self, name: str) -> float:
        if name in self.values:
            return self.values[name]
        if name not in self.store:      # an autopilot stays silent about what it lacks
            raise CommandTimeout(f"PARAM_REQUEST_READ {name}", 1, 0.2)
        return self.store[name]


def _parm(tmp_path, capsys, target: str) -> tuple[dict[str, float], list[str]]:
    """The file printed, as the built-in SITL reads it: its values, and the names it lacks."""
    assert main(["sitl-params", MISSION, "--for", target]) == 0
    path = tmp_path / f"{target}.parm"
    path.write_text(capsys.readouterr().out)
    return read_param_file(str(path))


@pytest.fixture
def board():
    return vehicle_board(POSITION_OK=True, BATTERY_PCT=100.0)


@pytest.mark.parametrize("target", ["builtin", "ardupilot"])
def test_the_parameter_file_makes_the_preflight_pass(tmp_path, capsys, board, target):
    values, unknown = _parm(tmp_path, capsys, target)
    mission = load_mission(MISSION)
    # ArduCopter's own defaults fail it: no failsafe watching us, 10 m/s returns
    defaults = _ParamLink({"FS_GCS_ENABLE": 0})
    check = PreflightCheck(MissionContext(mission, link=defaults), needs_gripper=True)
    assert check.problems()
    ready = PreflightCheck(MissionContext(mission, link=_ParamLink(values)), needs_gripper=True)
    assert ready.problems() == []
    if target == "builtin":
        assert unknown == []
    else:   # what only ArduPilot's SITL has: its simulated gripper, its battery, its stream rates
        assert {"SIM_GRPS_ENABLE", "SIM_GRPS_PIN", "SIM_BATT_CAP_AH", "MAV1_POSITION", "SR0_POSITION"} <= set(unknown)
        assert values["SERVO8_FUNCTION"] == 28


def test_a_malformed_parameter_line_names_the_file_and_line(tmp_path, capsys):
    path = tmp_path / "bad.parm"
    path.write_text("# header\nWPNAV_SPEED 60\nRTL_ALT three\n")
    assert main(["sitl", "--param-file", str(path), "--listen", "tcpin:127.0.0.1:0"]) == EXIT_BAD_INPUT
    assert f"{path}:3" in capsys.readouterr().err
