"""A 3S LiPo that drains with the current the motors draw.

The reference ArduCopter SITL runs with ``SIM_BATT_CAP_AH 0`` (an endless pack: 12.6 V all
session while ``current_consumed`` climbs to 439 mAh); this model keeps the same current figures
(about 28 A in hover, reference session) but lets the voltage fall with the charge used, so
low-battery behaviour can be exercised.
"""
from __future__ import annotations

# Open-circuit voltage of a 3S pack against state of charge (fraction), linearly interpolated.
_OCV_CURVE = ((0.0, 9.9), (0.1, 10.8), (0.2, 11.1), (0.5, 11.5), (0.8, 12.0), (1.0, 12.6))


def open_circuit_voltage(soc: float, full_v: float) -> float:
    soc = min(max(soc, 0.0), 1.0)
    scale = full_v / _OCV_CURVE[-1][1]
    for (s0, v0), (s1, v1) in zip(_OCV_CURVE, _OCV_CURVE[1:]):
        if soc <= s1:
            return scale * (v0 + (v1 - v0) * (soc - s0) / (s1 - s0))
    return full_v


class Battery:
    def __init__(self, capacity_mah: float, full_v: float, internal_resistance_ohm: float) -> None:
        self.capacity_mah = capacity_mah
        self.full_v = full_v
        self.resistance_ohm = internal_resistance_ohm
        self.consumed_mah = 0.0
        self.consumed_wh = 0.0
        self.current_a = 0.0
        self.voltage_v = full_v

    @property
    def remaining_pct(self) -> float:
        if self.capacity_mah <= 0:
            return 100.0
        return max(0.0, 100.0 * (1.0 - self.consumed_mah / self.capacity_mah))

    def step(self, current_a: float, dt: float, sag_v: float = 0.0) -> None:
        self.current_a = current_a
        self.consumed_mah += current_a * dt / 3.6
        ocv = open_circuit_voltage(self.remaining_pct / 100.0, self.full_v)
        self.voltage_v = max(0.0, ocv - current_a * self.resistance_ohm - sag_v)
        self.consumed_wh += self.voltage_v * current_a * dt / 3600.0


def motor_current_a(hover_current_a: float, thrust_ratio: float, armed: bool, flying: bool) -> float:
    """Current the pack delivers: nothing disarmed, idle spin on the ground, ~thrust in the air."""
    if not armed:
        return 0.0
    if not flying:
        return 0.5
    return hover_current_a * max(0.2, thrust_ratio) ** 1.5
