"""Which telemetry messages go out how often, on the simulated clock.

ArduPilot groups its messages into the MAVLink data streams of REQUEST_DATA_STREAM (the
``SR0_*`` rates); MAV_CMD_SET_MESSAGE_INTERVAL then overrides single messages. HEARTBEAT is
fixed at 1 Hz unless an interval is set for it.
"""
from __future__ import annotations

# MAV_DATA_STREAM id -> the messages ArduCopter sends in it (those this SITL produces).
STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    2: ("SYS_STATUS", "GPS_RAW_INT", "EXTENDED_SYS_STATE"),             # EXTENDED_STATUS
    3: ("SERVO_OUTPUT_RAW", "RC_CHANNELS"),                              # RC_CHANNELS
    6: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),                   # POSITION
    10: ("ATTITUDE",),                                                   # EXTRA1
    11: ("VFR_HUD",),                                                    # EXTRA2
    12: ("SYSTEM_TIME", "BATTERY_STATUS", "EKF_STATUS_REPORT"),          # EXTRA3
}
ALL_STREAMS = 0

# MAVLink message ids of everything the scheduler can send (for SET_MESSAGE_INTERVAL).
MESSAGE_IDS: dict[int, str] = {
    0: "HEARTBEAT", 1: "SYS_STATUS", 2: "SYSTEM_TIME", 24: "GPS_RAW_INT", 30: "ATTITUDE",
    32: "LOCAL_POSITION_NED", 33: "GLOBAL_POSITION_INT", 36: "SERVO_OUTPUT_RAW",
    65: "RC_CHANNELS", 74: "VFR_HUD", 147: "BATTERY_STATUS",
    193: "EKF_STATUS_REPORT", 242: "HOME_POSITION", 49: "GPS_GLOBAL_ORIGIN", 245: "EXTENDED_SYS_STATE",
}


class StreamScheduler:
    """Periods per message and when each is next due, in simulated seconds."""

    def __init__(self, default_rate_hz: float) -> None:
        self._group_rate_hz = {group: default_rate_hz for group in STREAM_GROUPS}
        self._override_s: dict[str, float | None] = {}
        self._next_due_s: dict[str, float] = {}

    def set_stream_rate(self, stream_id: int, rate_hz: float) -> None:
        """REQUEST_DATA_STREAM: 0 Hz (or start_stop 0) stops the stream."""
        groups = list(STREAM_GROUPS) if stream_id == ALL_STREAMS else [stream_id]
        for group in groups:
            if group in STREAM_GROUPS:
                self._group_rate_hz[group] = max(rate_hz, 0.0)

    def set_message_interval(self, name: str, interval_us: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 disables, 0 restores the default, >0 is the period."""
        if interval_us == 0:
            self._override_s.pop(name, None)
        else:
            self._override_s[name] = None if interval_us < 0 else interval_us / 1e6

    def period_s(self, name: str) -> float | None:
        if name in self._override_s:
            return self._override_s[name]
        if name == "HEARTBEAT":
            return 1.0
        for group, names in STREAM_GROUPS.items():
            if name in names:
                rate = self._group_rate_hz[group]
                return 1.0 / rate if rate > 0 else None
        return None

    def names(self) -> list[str]:
        known = ["HEARTBEAT"] + [name for names in STREAM_GROUPS.values() for name in names]
        return known + [name for name in self._override_s if name not in known]

    def restart(self) -> None:
        """Every message due at once, each period counted from there."""
        self._next_due_s.clear()

    def due(self, now_s: float) -> list[str]:
        """Messages due at ``now_s``; each is scheduled one period on (no burst after a stall)."""
        out = []
        for name in self.names():
            period = self.period_s(name)
            if period is None:
                continue
            next_s = self._next_due_s.get(name, 0.0)
            if now_s >= next_s:
                out.append(name)
                following_s = next_s + period
                self._next_due_s[name] = following_s if following_s > now_s else now_s + period
        return out
