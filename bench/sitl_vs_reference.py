"""The built-in SITL against the recorded ArduCopter session, figure by figure, as a Markdown table.

``python bench/sitl_vs_reference.py --tlog PATH/guided-session.tlog`` measures the reference
tlog, then flies the same script against the built-in SITL (speedup 20, default 42 s EKF warm-up)
with a plain pymavlink GCS and measures the same figures from what that GCS received. Times are
the autopilot's ``time_boot`` seconds in both.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any, Callable

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from sim.sitl import SitlAutopilot, SitlConfig  # noqa: E402
from sitl_client import SitlClient, wait_sim  # noqa: E402

Event = tuple[float, bool, Any]   # (time_boot_s, sent_by_the_gcs, message)


def reference_events(path: Path) -> list[Event]:
    log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    events, boot_s = [], 0.0
    while (msg := log.recv_match()) is not None:
        if msg.get_type() == "BAD_DATA":
            continue
        if hasattr(msg, "time_boot_ms") and msg.get_srcSystem() != 255:
            boot_s = msg.time_boot_ms / 1000.0
        events.append((boot_s, msg.get_srcSystem() == 255, msg))
    return events


def sitl_events() -> list[Event]:
    speedup = 20.0
    sitl = SitlAutopilot("tcpin:127.0.0.1:0", speedup=speedup, config=SitlConfig()).start()
    client = SitlClient(sitl.connect_url, speedup)
    sent: list[Event] = []
    original_send = client.send

    def send(msg: Any) -> None:
        sent.append((sitl.sim_time_s, True, msg))
        original_send(msg)
    client.send = send   # type: ignore[method-assign]

    def pause(sim_s: float) -> None:
        until = sitl.sim_time_s + sim_s
        wait_sim(sitl, lambda s: s.sim_time_s >= until, sim_s + 1.0, "pause")
    try:
        client.wait_message("HEARTBEAT", timeout_s=5.0)
        pause(3.0)
        client.set_mode(mavlink.COPTER_MODE_GUIDED)
        client.arm()
        wait_sim(sitl, lambda s: s.position_ok, 60.0, "estimate")
        pause(2.0)
        client.set_param("FS_GCS_ENABLE", 1)
        client.arm()
        client.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.5)
        pause(5.4)
        client.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 0.3, -1)
        client.position_target(3.0, 2.0, -1.5)
        pause(3.0)
        for _ in range(10):
            client.velocity_target(0.3, 0.0, 0.0)
            pause(0.2)
        pause(5.2)
        client.command(mavlink.MAV_CMD_DO_GRIPPER, 1, 1)
        pause(2.0)
        client.command(mavlink.MAV_CMD_DO_GRIPPER, 1, 0)
        pause(2.0)
        client.heartbeat_on.clear()
        pause(12.0)
        client.heartbeat_on.set()
        pause(2.0)
        client.set_mode(mavlink.COPTER_MODE_LAND)
        wait_sim(sitl, lambda s: not s.armed, 60.0, "landed")
        pause(1.0)
    finally:
        client.close()
        sitl.stop()
    received = [(m.time_boot_ms / 1000.0 if hasattr(m, "time_boot_ms") else math.nan, False, m)
                for m in client.messages]
    # Messages without time_boot_ms take the time of the latest one that has it.
    last_s = 0.0
    for i, (t_s, _, msg) in enumerate(received):
        if math.isnan(t_s):
            received[i] = (last_s, False, msg)
        else:
            last_s = t_s
    return sorted(received + sent, key=lambda e: e[0])


def _first(events: list[Event], test: Callable[[Event], bool], after_s: float = -1.0) -> float:
    return next((e[0] for e in events if e[0] >= after_s and test(e)), math.nan)


def _text(text: str) -> Callable[[Event], bool]:
    return lambda e: not e[1] and e[2].get_type() == "STATUSTEXT" and e[2].text.startswith(text)


def _cmd(command: int) -> Callable[[Event], bool]:
    return lambda e: e[1] and e[2].get_type() == "COMMAND_LONG" and e[2].command == command


def _positions(events: list[Event], start_s: float, end_s: float) -> list[Any]:
    return [e[2] for e in events if not e[1] and e[2].get_type() == "LOCAL_POSITION_NED"
            and start_s <= e[0] < end_s]


def figures(events: list[Event]) -> dict[str, float]:
    out: dict[str, float] = {}
    out["boot to 'EKF3 IMU0 is using GPS' (s)"] = _first(events, _text("EKF3 IMU0 is using GPS"))
    takeoff_s = _first(events, _cmd(mavlink.MAV_CMD_NAV_TAKEOFF))
    climb = _positions(events, takeoff_s, takeoff_s + 8.0)
    out["NAV_TAKEOFF to lift-off (s)"] = next((p.time_boot_ms / 1000.0 for p in climb if p.vz < -0.1),
                                              math.nan) - takeoff_s
    out["takeoff peak climb (m/s)"] = max(-p.vz for p in climb)
    hop_s = _first(events, lambda e: e[1] and e[2].get_type() == "SET_POSITION_TARGET_LOCAL_NED"
                   and not e[2].type_mask & 0b111)
    vel_s = _first(events, lambda e: e[1] and e[2].get_type() == "SET_POSITION_TARGET_LOCAL_NED"
                   and e[2].type_mask & 0b111, hop_s)
    out["hop to (3, 2) after 0.3 m/s DO_CHANGE_SPEED: peak (m/s)"] = max(
        math.hypot(p.vx, p.vy) for p in _positions(events, hop_s, vel_s))
    last_vel_s = max(e[0] for e in events if e[1] and e[2].get_type() == "SET_POSITION_TARGET_LOCAL_NED")
    out["last velocity setpoint to stop (s)"] = next(
        (p.time_boot_ms / 1000.0 for p in _positions(events, last_vel_s + 0.5, last_vel_s + 10)
         if math.hypot(p.vx, p.vy) < 0.1), math.nan) - last_vel_s
    grab_s = _first(events, _cmd(mavlink.MAV_CMD_DO_GRIPPER))
    out["DO_GRIPPER grab to 'grabbed' (s)"] = _first(events, _text("Gripper load grabbed")) - grab_s
    failsafe_s = _first(events, _text("GCS Failsafe"))
    last_hb_s = max(e[0] for e in events if e[1] and e[2].get_type() == "HEARTBEAT" and e[0] < failsafe_s)
    out["last GCS heartbeat to 'GCS Failsafe' (s)"] = failsafe_s - last_hb_s
    rtl = _positions(events, failsafe_s, failsafe_s + 10.0)
    out["RTL: peak climb (m/s)"] = max(-p.vz for p in rtl)
    out["RTL: height reached (m)"] = max(-p.z for p in rtl)
    land_s = _first(events, lambda e: _cmd(mavlink.MAV_CMD_DO_SET_MODE)(e) and e[2].param2 == 9)
    landing = _positions(events, land_s + 1.5, land_s + 60.0)
    out["LAND above 10 m (m/s)"] = statistics.median(p.vz for p in landing if p.z < -10.3)
    out["LAND below 10 m (m/s)"] = statistics.median(p.vz for p in landing if -9 < p.z < -1)
    out["touch-down to 'Disarming motors' (s)"] = (_first(events, _text("Disarming motors"), land_s)
                                                   - _first(events, _text("SIM Hit ground"), land_s))
    hover = [e[2] for e in events if not e[1] and e[2].get_type() == "SYS_STATUS"
             and grab_s <= e[0] < grab_s + 4]
    out["hover current (A)"] = statistics.median(s.current_battery / 100.0 for s in hover)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tlog", type=Path, required=True, help="the reference guided-session.tlog")
    args = parser.parse_args()
    reference = figures(reference_events(args.tlog))
    started = time.monotonic()
    ours = figures(sitl_events())
    print("| figure | ArduCopter (reference) | built-in SITL |")
    print("|---|---|---|")
    for name, value in reference.items():
        print(f"| {name} | {value:.2f} | {ours[name]:.2f} |")
    print(f"\n(built-in SITL run: {time.monotonic() - started:.1f} s wall)")


if __name__ == "__main__":
    main()
