"""A plain pymavlink ground station for the built-in SITL's tests, over a real loopback socket.

A reader thread keeps every message; a heartbeat thread (system 255, like a GCS) beats at
``heartbeat_hz`` of the *vehicle's* clock, so the GCS failsafe sees a live GCS at any speedup.
Waiting is always polling with a deadline.
"""
from __future__ import annotations

import threading
import time
from typing import Any, Callable

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

GCS_SYSTEM, GCS_COMPONENT = 255, 190


class SitlClient:
    def __init__(self, url: str, speedup: float, *, heartbeat: bool = True,
                 source_system: int = GCS_SYSTEM) -> None:
        self.speedup = speedup
        self.conn = mavutil.mavlink_connection(url, source_system=source_system,
                                               source_component=GCS_COMPONENT, dialect="ardupilotmega")
        self.messages: list[Any] = []
        self.latest: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self.heartbeat_on = threading.Event()
        if heartbeat:
            self.heartbeat_on.set()
        self._threads = [threading.Thread(target=self._read, daemon=True),
                         threading.Thread(target=self._beat, daemon=True)]
        for thread in self._threads:
            thread.start()

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2.0)
        self.conn.close()

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.05)
            except OSError:
                return
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            with self._lock:
                self.messages.append(msg)
                self.latest[msg.get_type()] = msg

    def _beat(self) -> None:
        while not self._stop.is_set():
            if self.heartbeat_on.is_set():
                self.send(self.conn.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                                         0, 0, 0))
            self._stop.wait(1.0 / self.speedup)

    def send(self, msg: Any) -> None:
        with self._send_lock:
            self.conn.mav.send(msg)

    # -- waiting -----------------------------------------------------------------------------------
    def wait_for(self, predicate: Callable[[], Any], timeout_s: float, what: str = "condition") -> Any:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            result = predicate()
            if result:
                return result
            time.sleep(0.01)
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")

    def count(self) -> int:
        with self._lock:
            return len(self.messages)

    def received(self, type_name: str, since: int = 0) -> list[Any]:
        with self._lock:
            return [m for m in self.messages[since:] if m.get_type() == type_name]

    def wait_message(self, type_name: str, timeout_s: float = 2.0, since: int = 0,
                     where: Callable[[Any], bool] = lambda m: True) -> Any:
        def find():
            matches = [m for m in self.received(type_name, since) if where(m)]
            return matches[0] if matches else None
        return self.wait_for(find, timeout_s, type_name)

    def statustexts(self, since: int = 0) -> list[tuple[int, str]]:
        return [(m.severity, m.text) for m in self.received("STATUSTEXT", since)]

    # -- commands ----------------------------------------------------------------------------------
    def command(self, command: int, *params: float, timeout_s: float = 2.0) -> int:
        """COMMAND_LONG; returns the COMMAND_ACK result."""
        padded = list(params) + [0.0] * (7 - len(params))
        since = self.count()
        self.send(self.conn.mav.command_long_encode(1, 1, command, 0, *padded))
        ack = self.wait_message("COMMAND_ACK", timeout_s, since, lambda m: m.command == command)
        return ack.result

    def set_mode(self, custom_mode: int) -> int:
        return self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode)

    def arm(self, force: bool = False) -> int:
        return self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196 if force else 0)

    def set_param(self, name: str, value: float) -> float:
        since = self.count()
        self.send(self.conn.mav.param_set_encode(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32))
        return self.wait_message("PARAM_VALUE", 2.0, since, lambda m: m.param_id == name).param_value

    def position_target(self, north_m: float, east_m: float, down_m: float) -> None:
        mask = 0b110111111000   # position only, yaw and yaw rate ignored
        self.send(self.conn.mav.set_position_target_local_ned_encode(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, north_m, east_m, down_m, 0, 0, 0, 0, 0, 0, 0, 0))

    def velocity_target(self, vn: float, ve: float, vd: float) -> None:
        mask = 0b110111000111   # velocity only
        self.send(self.conn.mav.set_position_target_local_ned_encode(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, 0, 0, 0, vn, ve, vd, 0, 0, 0, 0, 0))


def start_sitl(speedup: float = 20.0, ekf_ready_s: float = 2.0, **config: Any):
    """A SITL on a free loopback port and a GCS client connected to it."""
    from sim.sitl import SitlAutopilot, SitlConfig

    sitl = SitlAutopilot("tcpin:127.0.0.1:0", speedup=speedup,
                         config=SitlConfig(ekf_ready_s=ekf_ready_s, **config)).start()
    client = SitlClient(sitl.connect_url, speedup)
    return sitl, client


def wait_sim(sitl, predicate: Callable[[Any], bool], timeout_sim_s: float, what: str) -> Any:
    """Poll the SITL's ground truth until ``predicate(state)``; the deadline is in simulated time."""
    deadline_s = sitl.sim_time_s + timeout_sim_s
    wall_deadline = time.monotonic() + timeout_sim_s / sitl.speedup + 5.0
    while sitl.sim_time_s < deadline_s and time.monotonic() < wall_deadline:
        state = sitl.state
        if predicate(state):
            return state
        time.sleep(0.005)
    raise AssertionError(f"{what}: not reached within {timeout_sim_s} simulated s")


def hover(sitl, client: SitlClient, altitude_m: float = 1.5) -> None:
    """Wait for the estimate, GUIDED, arm, take off and settle at ``altitude_m``."""
    wait_sim(sitl, lambda s: s.position_ok, 60.0, "position estimate")
    assert client.set_mode(mavlink.COPTER_MODE_GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    assert client.arm() == mavlink.MAV_RESULT_ACCEPTED
    assert client.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, altitude_m) == mavlink.MAV_RESULT_ACCEPTED
    wait_sim(sitl, lambda s: abs(s.altitude_m - altitude_m) < 0.05 and abs(s.velocity_ned[2]) < 0.05,
             30.0, "takeoff altitude")
