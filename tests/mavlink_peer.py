"""A scripted MAVLink autopilot on a real loopback socket, for the flight link's tests.

It speaks MAVLink 2 as system 1 / component 1 (like ArduCopter), records everything it receives,
answers what a test scripts (``on(type, handler)``), can heartbeat on its own and can run a
kinematic vehicle that chases the position targets it is sent, on a vehicle clock that may run
faster than the wall clock.
"""
from __future__ import annotations

import os
import socket
import threading
import time
from typing import Callable

import numpy as np

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

COPTER_GUIDED = 4
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_BASE_MODE = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED


class MavlinkPeer:
    """One end of a loopback link; ``url`` is what VehicleLink should dial."""

    def __init__(self, transport: str = "udp", *, system: int = 1, component: int = 1,
                 speedup: float = 1.0, port: int = 0) -> None:
        self.transport = transport
        self.speedup = speedup
        self._t0 = time.monotonic()
        self._lock = threading.Lock()
        self._received: list = []
        self._handlers: dict[str, Callable] = {}
        self._stop = threading.Event()
        self._heartbeat_on = threading.Event()
        self._peer_address = None
        self._client: socket.socket | None = None
        self.custom_mode = 0
        self.base_mode = _BASE_MODE
        self.position_ned = np.zeros(3)
        self.target_ned: np.ndarray | None = None
        self.max_speed_mps = 0.0          # > 0: the kinematic vehicle chases position targets
        self.heartbeat_period_s = 0.1     # ArduPilot sends 1 Hz; faster keeps the tests short
        self.mav = mavlink.MAVLink(self, srcSystem=system, srcComponent=component)
        if transport == "udp":
            self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._sock.bind(("127.0.0.1", port))
            self._sock.settimeout(0.05)
            self.url = f"udpout:127.0.0.1:{self._sock.getsockname()[1]}"
            self.port = int(self.url.rsplit(":", 1)[1])
        else:
            self._server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a restart reuses the port
            self._server.bind(("127.0.0.1", port))
            self._server.listen(1)
            self.url = f"tcp:127.0.0.1:{self._server.getsockname()[1]}"
        self.port = int(self.url.rsplit(":", 1)[1])
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self._threads = [threading.Thread(target=fn, daemon=True)
                         for fn in (self._receive_loop, self._heartbeat_loop, self._vehicle_loop)]
        for thread in self._threads:
            thread.start()

    # --- clock and sending ----------------------------------------------------------------------

    def time_boot_ms(self) -> int:
        return int((time.monotonic() - self._t0) * self.speedup * 1000) + 1

    def write(self, buf: bytes) -> None:
        """pymavlink's file interface: put one packed message on the socket."""
        self.send_raw(buf)

    def send_raw(self, buf: bytes) -> None:
        if self.transport == "udp":
            if self._peer_address is not None:
                self._sock.sendto(bytes(buf), self._peer_address)
        elif self._client is not None:
            self._client.sendall(bytes(buf))

    def send(self, msg) -> None:
        with self._lock:
            self.mav.send(msg)

    def start_heartbeat(self) -> None:
        self._heartbeat_on.set()

    def stop_heartbeat(self) -> None:
        self._heartbeat_on.clear()

    def send_heartbeat(self) -> None:
        self.send(self.mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                            self.base_mode, self.custom_mode, mavlink.MAV_STATE_STANDBY))

    def ack(self, command: int, result: int, target) -> None:
        self.send(self.mav.command_ack_encode(command, result, 0, 0, target.get_srcSystem(),
                                              target.get_srcComponent()))

    def statustext(self, severity: int, text: str) -> None:
        self.send(self.mav.statustext_encode(severity, text.encode()))

    # --- receiving ------------------------------------------------------------------------------

    def on(self, message_type: str, handler: Callable) -> None:
        """Call ``handler(msg)`` (on the receive thread) for each received ``message_type``."""
        self._handlers[message_type] = handler

    def received(self, message_type: str | None = None) -> list:
        with self._lock:
            return [m for m in self._received if message_type is None or m.get_type() == message_type]

    def wait_for(self, condition: Callable[[], bool], timeout_s: float) -> bool:
        """Poll ``condition`` until it holds or ``timeout_s`` passes."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if condition():
                return True
            time.sleep(0.01)
        return condition()

    def wait_connected(self, timeout_s: float = 5.0) -> bool:
        return self.wait_for(lambda: self._peer_address is not None or self._client is not None, timeout_s)

    def _receive_loop(self) -> None:
        if self.transport == "tcp":
            self._server.settimeout(0.05)
            while self._client is None and not self._stop.is_set():
                try:
                    client, _ = self._server.accept()
                except socket.timeout:
                    continue
                client.settimeout(0.05)
                client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self._client = client
        while not self._stop.is_set():
            try:
                if self.transport == "udp":
                    data, address = self._sock.recvfrom(65535)
                    self._peer_address = address
                else:
                    data = self._client.recv(65535)
            except (socket.timeout, OSError):
                continue
            for msg in self._parser.parse_buffer(data) or []:
                if msg.get_type() == "BAD_DATA":
                    continue
                msg.peer_time_boot_ms = self.time_boot_ms()
                with self._lock:
                    self._received.append(msg)
                if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED" and not msg.type_mask & 0b111:
                    self.target_ned = np.array([msg.x, msg.y, msg.z])
                handler = self._handlers.get(msg.get_type())
                if handler is not None:
                    handler(msg)

    def _heartbeat_loop(self) -> None:
        while not self._stop.wait(self.heartbeat_period_s):
            if self._heartbeat_on.is_set():
                self.send_heartbeat()

    def _vehicle_loop(self) -> None:
        """With ``max_speed_mps`` set: move toward the target and report LOCAL_POSITION_NED at 100 Hz."""
        last_s = time.monotonic()
        while not self._stop.wait(0.01):
            now_s = time.monotonic()
            dt_s, last_s = (now_s - last_s) * self.speedup, now_s
            if self.max_speed_mps <= 0:
                continue
            if self.target_ned is not None:
                step = self.target_ned - self.position_ned
                distance = np.linalg.norm(step)
                if distance > 1e-9:
                    self.position_ned = self.position_ned + step * min(1.0, self.max_speed_mps * dt_s / distance)
            x, y, z = self.position_ned
            self.send(self.mav.local_position_ned_encode(self.time_boot_ms(), x, y, z, 0, 0, 0))

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=1.0)
        if self._client is not None:
            self._client.close()
        if self.transport == "udp":
            self._sock.close()
        else:
            self._server.close()
