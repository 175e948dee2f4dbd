"""What can go wrong between the executive and the vehicle.

All of them derive from :class:`VehicleError`; the CLI maps :class:`LinkError` to exit code 3.
"""
from __future__ import annotations


class VehicleError(Exception):
    """Base class for vehicle link and command errors."""


class LinkError(VehicleError):
    """The link could not be opened, or the vehicle stopped talking."""


class LinkLost(LinkError):
    """No vehicle heartbeat for longer than the link timeout."""


class CommandTimeout(VehicleError):
    """A command got no ``COMMAND_ACK`` within its timeout after every retry."""

    def __init__(self, command: str, attempts: int, timeout_s: float) -> None:
        self.command = command
        self.attempts = attempts
        self.timeout_s = timeout_s
        super().__init__(f"{command}: no COMMAND_ACK after {attempts} attempt(s) of {timeout_s:.1f} s")


class CommandRejected(VehicleError):
    """The autopilot answered a command with a result other than ACCEPTED.

    ``result`` is the ``MAV_RESULT`` value, ``result_name`` its name, and ``reason`` the latest
    ``STATUSTEXT`` lines the autopilot sent around the refusal (ArduPilot explains refusals there,
    e.g. ``Arm: Need Position Estimate``).
    """

    def __init__(self, command: str, result: int, result_name: str, reason: str = "") -> None:
        self.command = command
        self.result = result
        self.result_name = result_name
        self.reason = reason
        text = f"{command} rejected: {result_name}"
        if reason:
            text += f" ({reason})"
        super().__init__(text)
