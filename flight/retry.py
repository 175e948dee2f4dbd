"""Commands the autopilot turns down for now: tried again, with backoff, within a time budget.

MAVLink's ``MAV_RESULT_TEMPORARILY_REJECTED`` means "not now, try again shortly" (a gripper
still moving, a mode change mid-way); an unanswered command (its ack lost, or the link quiet for
a moment) may well go through on the next try. Both are retried after ``FIRST_BACKOFF_S``,
doubling to ``MAX_BACKOFF_S``, until ``budget_s`` of vehicle time is spent; a refusal of any
other kind (``DENIED``, ``UNSUPPORTED``, ``FAILED``) is final at once.
"""
from __future__ import annotations

import logging
from typing import Callable, TypeVar

from flight.connection import mavlink
from flight.errors import CommandRejected, CommandTimeout, LinkLost

log = logging.getLogger(__name__)

FIRST_BACKOFF_S = 0.5
MAX_BACKOFF_S = 4.0

T = TypeVar("T")


def transient(error: BaseException) -> bool:
    """Whether a failed command may succeed if sent again shortly."""
    if isinstance(error, CommandRejected):
        return error.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    return isinstance(error, (CommandTimeout, LinkLost))


def with_retries(call: Callable[[], T], *, what: str, budget_s: float, clock_s: Callable[[], float],
                 wait_s: Callable[[float], None],
                 on_retry: Callable[[int, BaseException, float], None] | None = None) -> T:
    """``call()``, again after each transient failure while ``budget_s`` (on ``clock_s``) lasts.

    ``wait_s(seconds)`` waits on the same clock; ``on_retry(attempt, error, backoff_s)`` hears of
    each retry before its wait (the mission logs them). The last failure is raised.
    """
    deadline_s = clock_s() + budget_s
    backoff_s = FIRST_BACKOFF_S
    attempt = 1
    while True:
        try:
            return call()
        except (CommandRejected, CommandTimeout, LinkLost) as error:
            if not transient(error) or clock_s() + backoff_s > deadline_s:
                raise
            log.warning("%s: %s; trying again in %.1f s (attempt %d)", what, error, backoff_s, attempt + 1)
            if on_retry is not None:
                on_retry(attempt, error, backoff_s)
            wait_s(backoff_s)
            backoff_s = min(MAX_BACKOFF_S, 2.0 * backoff_s)
            attempt += 1
