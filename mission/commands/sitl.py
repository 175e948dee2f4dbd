"""``humandiffusion sitl``: the built-in ArduCopter-like SITL on its own, until Ctrl-C.

Point MAVProxy (``mavproxy.py --master tcp:127.0.0.1:5760``), QGroundControl or a second shell's
``humandiffusion dry-run --connect`` at it.
"""
from __future__ import annotations

import argparse
import logging
import signal
import threading

from common.errors import InputError

NAME = "sitl"
HELP = "run the built-in SITL autopilot (ArduCopter-like MAVLink on loopback) until Ctrl-C"

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world", metavar="W", help="world YAML; the vehicle boots at its home_ned, and touching "
                                                     "anything in it with its body is a crash")
    parser.add_argument("--body-radius", type=float, default=0.25, metavar="M",
                        help="the vehicle's body, a sphere round its centre (default 0.25 m)")
    parser.add_argument("--listen", default="tcpin:127.0.0.1:5760", metavar="URL",
                        help="tcpin:HOST:PORT (default tcpin:127.0.0.1:5760, port 0 = any free port), "
                             "udpin:HOST:PORT or udpout:HOST:PORT")
    parser.add_argument("--speedup", type=float, default=1.0, metavar="K",
                        help="run the simulated clock K times faster than real time (default 1)")
    parser.add_argument("--ekf-ready", type=float, default=None, metavar="S",
                        help="seconds of EKF warm-up before arming is allowed (default 42, as ArduCopter)")
    parser.add_argument("--param-file", metavar="FILE",
                        help="a .parm file (NAME VALUE a line; `humandiffusion sitl-params MISSION --for builtin` "
                             "writes one): names the SITL does not hold are skipped with a warning")
    parser.add_argument("--signing-key", metavar="FILE",
                        help="MAVLink 2 signing key file (64 hex digits or a passphrase): sign everything "
                             "and ignore unsigned commands, as ArduPilot does once signing is set up")


def run(args: argparse.Namespace) -> int:
    from sim.sitl import SitlAutopilot, SitlConfig

    config = SitlConfig()
    if args.ekf_ready is not None:
        if args.ekf_ready < 0:
            raise InputError("must be >= 0", field="--ekf-ready")
        config.ekf_ready_s = args.ekf_ready
    if args.param_file:
        from sim.sitl.params import read_param_file
        values, unknown = read_param_file(args.param_file)
        config.params.update(values)
        for name in unknown:
            log.warning("%s: %s is not a parameter of the built-in SITL: skipped", args.param_file, name)
    home = None
    if not 0 < args.body_radius <= 5:
        raise InputError(f"must be from 0 to 5 m, not {args.body_radius:g}", field="--body-radius")
    if args.world:
        from sim.world import load_world
        config.world = load_world(args.world)
        config.body_radius_m = args.body_radius
        home = config.world.home_ned
    signing_key = None
    if args.signing_key:
        from common.signing import load_signing_key
        signing_key = load_signing_key(args.signing_key, field="--signing-key")
    sitl = SitlAutopilot(listen=args.listen, speedup=args.speedup, config=config, world_home=home,
                         signing_key=signing_key)
    # Ctrl-C (SIGINT) or SIGTERM stops it. The handlers are set here rather than left to
    # Python's default: a process started in the background by a non-interactive shell inherits
    # SIGINT ignored, and Python then never turns it into KeyboardInterrupt.
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda signum, frame: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    sitl.start()
    print(f"built-in SITL: connect to {sitl.connect_url} (Ctrl-C to stop)", flush=True)
    try:
        while not stop.wait(0.2):     # woken now and then, so the handler runs promptly
            pass
    finally:
        sitl.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0
