"""Matching replies to requests: COMMAND_ACK to COMMAND_LONG, PARAM_VALUE to PARAM_SET/READ.

A request registers what it waits for *before* it sends (so a fast reply cannot slip past),
the reader thread delivers each reply to the oldest request waiting for that key, and the
request resends a bounded number of times when nothing comes back. A refusal carries the
autopilot's own explanation: ArduPilot sends it as STATUSTEXT lines (``Arm: Need Position
Estimate``) in the same instant as the ``COMMAND_ACK``, so we listen a moment longer for them.
"""
from __future__ import annotations

import threading
import time
from collections import defaultdict, deque
from typing import Any, Callable, Hashable, Protocol, Sequence

from flight.connection import mavlink
from flight.errors import CommandRejected, CommandTimeout

#: How long to keep listening for STATUSTEXT reasons after a refusal, and the quiet gap that
#: ends the listening early once some arrived.
REASON_WAIT_S = 0.3
REASON_QUIET_S = 0.05
#: How long a request waits after each ``MAV_RESULT_IN_PROGRESS`` for the next report: the
#: autopilot has said it is working, and resending would start the command again.
IN_PROGRESS_WAIT_S = 3.0


def command_name(command: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"MAV_CMD({command})"


def result_name(result: int) -> str:
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_RESULT({result})"


class Pending:
    """One outstanding request; ``wait`` returns its final reply or ``None``."""

    def __init__(self, is_final: Callable[[object], bool]) -> None:
        self._is_final = is_final
        self._cond = threading.Condition()
        self._reply = None
        self._progress_count = 0

    @property
    def done(self) -> bool:
        return self._reply is not None

    def offer(self, msg) -> None:
        with self._cond:
            if self._is_final(msg):
                self._reply = msg
            else:
                self._progress_count += 1
            self._cond.notify_all()

    def wait(self, timeout_s: float):
        """The final reply, or ``None`` after ``timeout_s`` without one; each progress reply
        (``MAV_RESULT_IN_PROGRESS``) allows :data:`IN_PROGRESS_WAIT_S` more."""
        with self._cond:
            deadline = time.monotonic() + timeout_s
            progress_seen = self._progress_count
            while self._reply is None:
                if self._progress_count != progress_seen:
                    progress_seen = self._progress_count
                    deadline = time.monotonic() + max(timeout_s, IN_PROGRESS_WAIT_S)
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self._cond.wait(remaining)
            return self._reply


class ReplyRouter:
    """Hands each reply to the oldest request waiting for its key; thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._waiting: dict[Hashable, deque[Pending]] = defaultdict(deque)

    def expect(self, key: Hashable, is_final: Callable[[object], bool] = lambda msg: True) -> Pending:
        pending = Pending(is_final)
        with self._lock:
            self._waiting[key].append(pending)
        return pending

    def cancel(self, key: Hashable, pending: Pending) -> None:
        with self._lock:
            queue = self._waiting.get(key)
            if queue is not None and pending in queue:
                queue.remove(pending)

    def deliver(self, key: Hashable, msg) -> bool:
        """Give ``msg`` to the oldest request waiting on ``key``; ``False`` if none waits."""
        with self._lock:
            queue = self._waiting.get(key)
            if not queue:
                return False
            pending = queue[0]
            pending.offer(msg)
            if pending.done:
                queue.popleft()
            return True


def request_reply(router: ReplyRouter, key: Hashable, send: Callable[[int], None], *, what: str,
                  timeout_s: float, retries: int,
                  is_final: Callable[[Any], bool] = lambda msg: True) -> Any:
    """Send (``send(attempt)``, attempt 0 first) until a reply for ``key`` arrives.

    Makes ``1 + retries`` attempts of ``timeout_s`` each, then raises :class:`CommandTimeout`.
    """
    attempts = 1 + max(0, retries)
    for attempt in range(attempts):
        pending = router.expect(key, is_final)
        send(attempt)
        reply = pending.wait(timeout_s)
        if reply is not None:
            return reply
        router.cancel(key, pending)
    raise CommandTimeout(what, attempts, timeout_s)


class StatusTextSource(Protocol):
    @property
    def statustext_seq(self) -> int: ...
    def statustexts(self, after_seq: int = 0) -> list[tuple[float, int, str]]: ...
    def wait_statustext(self, after_seq: int, timeout_s: float) -> bool: ...


def command_long(router: ReplyRouter, send_command: Callable[[int, Sequence[float], int], None],
                 statustexts: StatusTextSource, command: int, params: Sequence[float], *,
                 timeout_s: float, retries: int, reason_wait_s: float = REASON_WAIT_S):
    """Send a COMMAND_LONG and return its ACCEPTED ``COMMAND_ACK``.

    ``send_command(command, params, confirmation)`` puts one COMMAND_LONG on the wire; the
    confirmation field counts the retransmissions, as the MAVLink command protocol asks.
    Raises :class:`CommandRejected` (with the STATUSTEXT reason) or :class:`CommandTimeout`.
    """
    name = command_name(command)
    first_seq = statustexts.statustext_seq
    ack = request_reply(
        router, ("COMMAND_ACK", command),
        lambda attempt: send_command(command, params, attempt),
        what=name, timeout_s=timeout_s, retries=retries,
        is_final=lambda msg: msg.result != mavlink.MAV_RESULT_IN_PROGRESS)
    if ack.result != mavlink.MAV_RESULT_ACCEPTED:
        reason = _collect_reason(statustexts, first_seq, reason_wait_s)
        raise CommandRejected(name, ack.result, result_name(ack.result), reason)
    return ack


def _collect_reason(statustexts: StatusTextSource, first_seq: int, wait_s: float) -> str:
    """The STATUSTEXT lines sent since the command went out, waiting up to ``wait_s`` for them;
    warnings and worse when there are any (ArduPilot's ``Arm:`` lines are CRITICAL)."""
    deadline = time.monotonic() + wait_s
    seen = first_seq
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            break
        if seen != first_seq:
            remaining = min(remaining, REASON_QUIET_S)
        if not statustexts.wait_statustext(seen, remaining) and seen != first_seq:
            break  # some lines arrived, then a quiet gap: the explanation is complete
        seen = statustexts.statustext_seq
    lines = statustexts.statustexts(first_seq)
    serious = [text for _, severity, text in lines if severity <= mavlink.MAV_SEVERITY_WARNING]
    return "; ".join(serious or [text for _, _, text in lines])
