"""How closely PathStreamer holds the asked speed, flown on the built-in SITL; a Markdown table.

``python bench/flight_speed_tracking.py [--speedup K] [--speeds 0.3,0.5,1.0]`` flies an L-shaped
5 m leg (3 m north, 2 m east, 1.5 m up) through VehicleLink at each speed and reports, from the
SITL's ground truth, the peak and mean ground speed against the asked one, how long the leg took
against the ideal, and the setpoints sent per simulated second (from the link's own tlog).
It also times the reader thread on the recorded ArduCopter session (messages folded per second).
"""
from __future__ import annotations

import argparse
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pymavlink import mavutil  # noqa: E402

from flight.connection import mavlink  # noqa: E402
from flight.link import VehicleLink  # noqa: E402
from flight.setpoints import PathStreamer  # noqa: E402
from sim.sitl import SitlAutopilot, SitlConfig  # noqa: E402

PATH_NED = np.array([[0.0, 0.0, -1.5], [3.0, 0.0, -1.5], [3.0, 2.0, -1.5]])
# the shared reference beside the repository (../shared)
REFERENCE_TLOG = Path(__file__).resolve().parents[2] / "shared" / "reference" / "ardupilot" / "guided-session.tlog"


def fly_leg(speed_mps: float, speedup: float) -> dict[str, float]:
    sitl = SitlAutopilot("tcpin:127.0.0.1:0", speedup=speedup, config=SitlConfig(ekf_ready_s=2.0)).start()
    with tempfile.TemporaryDirectory() as tmp:
        tlog = Path(tmp) / "leg.tlog"
        link = VehicleLink(sitl.connect_url, tlog_path=tlog)
        try:
            link.connect(timeout_s=10.0)
            link.wait_position_estimate(timeout_s=30.0)
            link.set_mode("GUIDED")
            link.arm()
            link.takeoff(1.5)
            link.wait_telemetry(lambda t: abs(t.position_ned[2] + 1.5) < 0.03 and abs(t.velocity_ned[2]) < 0.05, 30.0)
            streamer = PathStreamer(link)
            speeds, started_s = [], sitl.sim_time_s
            streamer.fly_path(PATH_NED, speed_mps)
            while not streamer.progress[0]:
                speeds.append(sitl.state.ground_speed_mps)
                time.sleep(0.002)
            duration_s = sitl.sim_time_s - started_s
            streamer.stop()
        finally:
            link.close()
            sitl.stop()
        times_s = []
        log = mavutil.mavlink_connection(str(tlog))
        while (msg := log.recv_match(type=["SET_POSITION_TARGET_LOCAL_NED"])) is not None:
            times_s.append(msg._timestamp)
    length_m = 5.0
    return {"peak": max(speeds), "mean": length_m / duration_s, "duration": duration_s,
            "ideal": length_m / speed_mps, "rate": (len(times_s) - 1) / ((times_s[-1] - times_s[0]) * speedup)}


def replay_rate() -> float:
    """Reference-session messages per wall second through the reader thread (loopback TCP)."""
    log = mavutil.mavlink_connection(str(REFERENCE_TLOG))
    packets = []
    while (msg := log.recv_match()) is not None:
        if msg.get_srcSystem() == 1:
            packets.append(msg.get_msgbuf())
    # A last line from the vehicle: once the link shows it, it has read everything before it.
    vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    packets.append(vehicle.statustext_encode(mavlink.MAV_SEVERITY_DEBUG, b"end of replay").pack(vehicle))
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    link = VehicleLink(f"tcp:127.0.0.1:{server.getsockname()[1]}")
    connecting = threading.Thread(target=link.connect, kwargs={"timeout_s": 10.0, "request_streams": False})
    connecting.start()
    client, _ = server.accept()
    started = time.perf_counter()
    client.sendall(b"".join(packets))
    connecting.join()
    while not any(text == "end of replay" for _, _, text in link.statustexts):
        time.sleep(0.001)
    elapsed_s = time.perf_counter() - started
    link.close()
    client.close()
    server.close()
    return len(packets) / elapsed_s


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speedup", type=float, default=10.0)
    parser.add_argument("--speeds", default="0.3,0.5,1.0", help="comma-separated asked speeds, m/s")
    args = parser.parse_args()
    print(f"Built-in SITL at {args.speedup:g}x, L-shaped 5 m leg, PathStreamer defaults (10 Hz, lead 0.5 m)\n")
    print("| asked m/s | peak m/s (truth) | peak / asked | mean m/s | leg s (ideal) | setpoints per sim s |")
    print("|---|---|---|---|---|---|")
    for speed_mps in (float(v) for v in args.speeds.split(",")):
        r = fly_leg(speed_mps, args.speedup)
        print(f"| {speed_mps:.2f} | {r['peak']:.3f} | {r['peak'] / speed_mps:.3f} | {r['mean']:.3f} "
              f"| {r['duration']:.1f} ({r['ideal']:.1f}) | {r['rate']:.1f} |")
    if REFERENCE_TLOG.exists():
        print(f"\nReader thread on the recorded ArduCopter session: {replay_rate():,.0f} messages/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
