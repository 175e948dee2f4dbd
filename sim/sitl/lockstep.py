"""Lockstep between the built-in SITL and the executive flying it, in one process.

ArduPilot's SITL can run in lockstep with its physics backend: the autopilot's clock advances
only when the backend has answered for the step before. Here the roles are the built-in
SITL (the vehicle and its clock) and the mission executive (its tree ticks, camera frames and
plans): the simulated clock advances only as far as the executive has *granted*, and the
executive grants the next tick only once the work due by then is done. A loaded host then
makes a dry run take longer in wall time, never changes what happens in simulated time.

Both sides live in one process (the dry run starts the SITL on a thread), so the grant is a
condition variable, not a protocol: a second MAVLink channel would have to be invented, and
real autopilots never see it. What travels between them is still real MAVLink on loopback;
the lockstep only makes sure that each side has *read* what the other sent before time moves:

- a grant carries how many packets the client had sent; the SITL reads until it has them all
  before it steps (so a setpoint sent in a tick acts from that tick on);
- each time the SITL stops it publishes its clock and how many packets it has sent; the
  executive waits until its link has parsed them all before it ticks on that telemetry.

The clock starts held at 0 and waits for the client: once it has connected the SITL runs at
its speed-up up to ``hold_at_s`` (boot and EKF warm-up, while the link connects and waits for
the position estimate) and stops there, so the executive's first tick is at the same simulated
time whatever the host did meanwhile (loading the planner, say). After :meth:`Lockstep.release`
the SITL runs freely again (the autopilot's own RTL after the executive has finished).
"""
from __future__ import annotations

import logging
import socket
import threading
import time

log = logging.getLogger(__name__)

# Floating-point slack between a granted time and the physics clock that reaches it.
TIME_EPSILON_S = 1e-6
# Wall seconds either side waits for the other before it carries on without it: a lockstep
# that deadlocked (a thread died) degrades to a free-running SITL rather than hanging the run.
STALL_TIMEOUT_S = 30.0
# Fallen this far behind the speed-up (wall seconds), the pacing starts afresh.
MAX_BEHIND_WALL_S = 0.2


class Lockstep:
    """The simulated clock's permission to advance, shared by the SITL thread and the executive."""

    def __init__(self, hold_at_s: float, speedup: float = 1.0) -> None:
        self.hold_at_s = hold_at_s
        self.speedup = speedup
        self._pace: tuple[float, float] | None = None   # (wall, simulated) time the pacing counts from
        self._cond = threading.Condition()
        self._limit_s: float | None = hold_at_s   # None: free-running
        self._client_packets = 0             # packets the client had sent at the last grant
        self._time_s = 0.0                   # the SITL's clock, as of its last publish
        self._packets_sent = 0               # packets the SITL had sent at its last publish
        self._client_received = None         # how many packets the client has read (see follow)
        # Wakes the SITL's socket wait at once on a grant (a select() cannot wait on a condition).
        self._wake_rx, self._wake_tx = socket.socketpair()
        self._wake_rx.setblocking(False)
        self._wake_tx.setblocking(False)

    # --- the SITL's side --------------------------------------------------------------------------

    @property
    def limit_s(self) -> float | None:
        """How far the simulated clock may advance now (``None``: as far as the speed-up allows)."""
        with self._cond:
            return self._limit_s

    @property
    def client_packets(self) -> int:
        """How many packets the client had sent when it granted the current step."""
        with self._cond:
            return self._client_packets

    def client_behind(self, packets_sent: int) -> bool:
        """Whether the client has yet to read some of the ``packets_sent`` packets: the SITL
        waits for it, so that even its free-running boot never runs ahead of the link."""
        received = self._client_received
        return received is not None and received() < packets_sent

    def publish(self, time_s: float, packets_sent: int) -> None:
        """The SITL's clock and the packets it has sent so far (called after every batch)."""
        with self._cond:
            self._time_s, self._packets_sent = time_s, packets_sent
            self._cond.notify_all()

    def fileno(self) -> int:
        """Readable after a grant: put it in the SITL's ``select``."""
        return self._wake_rx.fileno()

    def drain(self) -> None:
        try:
            while self._wake_rx.recv(4096):
                pass
        except (BlockingIOError, OSError):
            pass

    # --- the executive's side ---------------------------------------------------------------------

    def follow(self, client_received) -> None:
        """``client_received()``: how many packets the client has read so far."""
        self._client_received = client_received

    def time_s(self) -> float:
        """The simulated clock as the SITL last published it."""
        with self._cond:
            return self._time_s

    def grant(self, until_s: float, client_packets: int) -> None:
        """Let the clock run to ``until_s`` once the SITL has read ``client_packets`` packets.

        Not sooner than the speed-up allows: the SITL steps a grant all at once, so this is where
        a dry run keeps to K times real time (a host too slow for that just falls behind)."""
        self._keep_pace(until_s)
        with self._cond:
            if self._limit_s is None:
                return
            self._limit_s = max(self._limit_s, until_s)
            self._client_packets = client_packets
            self._cond.notify_all()
        self._wake()

    def wait_reached(self, t_s: float) -> tuple[float, int]:
        """Block until the SITL's clock has reached ``t_s``; returns (its time, packets it sent)."""
        if not self._wait(lambda: self._time_s >= t_s - TIME_EPSILON_S):
            log.warning("lockstep: the SITL did not reach %.3f s within %.0f s", t_s, STALL_TIMEOUT_S)
        with self._cond:
            return self._time_s, self._packets_sent

    def release(self) -> None:
        """Let the clock run freely again (the executive is done, or going down)."""
        with self._cond:
            self._limit_s = None
            self._cond.notify_all()
        self._wake()

    @property
    def engaged(self) -> bool:
        return self.limit_s is not None

    def close(self) -> None:
        self.release()
        self._wake_rx.close()
        self._wake_tx.close()

    def _keep_pace(self, until_s: float) -> None:
        now_wall_s = time.monotonic()
        if self._pace is None:
            self._pace = (now_wall_s, self.time_s())
        wall0_s, sim0_s = self._pace
        due_wall_s = wall0_s + (until_s - sim0_s) / self.speedup
        if due_wall_s > now_wall_s:
            time.sleep(due_wall_s - now_wall_s)
        elif now_wall_s - due_wall_s > MAX_BEHIND_WALL_S:   # fell behind: no burst to catch up
            self._pace = (now_wall_s, until_s)

    def _wake(self) -> None:
        try:
            self._wake_tx.send(b"\0")
        except (BlockingIOError, OSError):
            pass   # a full wake-up pipe has a wake-up in it already

    def _wait(self, condition) -> bool:
        deadline = time.monotonic() + STALL_TIMEOUT_S
        with self._cond:
            while not condition():
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._cond.wait(min(remaining, 0.5))
            return True
