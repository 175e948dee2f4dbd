"""An autopilot started as a process of its own for each campaign run: ArduPilot's SITL built by
the user, or the built-in one run as a separate program.

``--sitl-cmd`` is a command template; its fields are filled in per run:

- ``{instance}``: the run's instance number, 0 up (two runs in flight never share one);
- ``{port}``: 5760 + 10 x instance, the TCP port ArduPilot's SITL serves instance ``-I`` on;
- ``{speedup}``: the campaign's speed-up;
- ``{params}``: a ``.parm`` file with what the mission needs (``humandiffusion sitl-params``,
  ArduPilot's form) and the faults the autopilot can take through its own parameters;
- ``{home}``: ``lat,lon,alt,heading`` of the simulated home;
- ``{world}``: the world file the run flies in;
- ``{python}``: this interpreter (to start the built-in SITL as a process).

The executive connects to ``tcp:127.0.0.1:{port}`` once the port accepts, and the flight is
scored like any ``--connect`` dry run: at the position the autopilot reports. The process is
stopped (SIGINT, then SIGKILL) when the run ends.
"""
from __future__ import annotations

import fcntl
import os
import shlex
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

BASE_PORT = 5760
PORT_STRIDE = 10
START_TIMEOUT_S = 120.0      # ArduPilot's SITL loads its defaults and opens the port in a few seconds
STOP_TIMEOUT_S = 10.0
FIELDS = ("instance", "port", "speedup", "params", "home", "world", "python")


def check_template(template: str) -> None:
    """Raise ValueError for a template that names a field not in ``FIELDS`` or does not parse."""
    try:
        shlex.split(template.format(**{name: "0" for name in FIELDS}))
    except KeyError as error:
        raise ValueError(f"unknown field {{{error.args[0]}}}: the fields are "
                         + ", ".join(f"{{{name}}}" for name in FIELDS)) from None
    except (ValueError, IndexError) as error:
        raise ValueError(f"cannot read it: {error}") from None


@contextmanager
def instance_lock(lock_dir: Path, limit: int = 64) -> Iterator[int]:
    """The lowest instance number no other run holds (a lock file per instance under ``lock_dir``)."""
    lock_dir.mkdir(parents=True, exist_ok=True)
    for instance in range(limit):
        handle = open(lock_dir / f"instance-{instance}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        try:
            yield instance
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
        return
    raise RuntimeError(f"all {limit} autopilot instances are in use")


@contextmanager
def external_sitl(template: str, *, instance: int, speedup: float, params_path: Path, home: str,
                  world_path: Path, log_path: Path) -> Iterator[str]:
    """Start the autopilot of ``template`` for one run; yields the URL to connect to."""
    port = BASE_PORT + PORT_STRIDE * instance
    command = shlex.split(template.format(instance=instance, port=port, speedup=f"{speedup:g}",
                                          params=params_path, home=home, world=world_path,
                                          python=sys.executable))
    with open(log_path, "w", encoding="utf-8") as output:
        process = subprocess.Popen(command, stdout=output, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            _wait_for_port(port, process)
            yield f"tcp:127.0.0.1:{port}"
        finally:
            _stop(process)


def _wait_for_port(port: int, process: subprocess.Popen) -> None:
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"the autopilot command exited with {process.returncode} before opening port {port}")
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            probe.settimeout(0.2)
            if probe.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)       # the process is starting; nothing to wait on but the port
    raise RuntimeError(f"the autopilot opened no port {port} within {START_TIMEOUT_S:.0f} s")


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is not None:
        return
    try:
        os.killpg(process.pid, signal.SIGINT)
        process.wait(timeout=STOP_TIMEOUT_S)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        process.wait()
