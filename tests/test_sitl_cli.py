"""``humandiffusion sitl``: serves MAVLink until Ctrl-C; bad arguments are one-line errors, exit 2."""
from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mission.cli import main
from sitl_client import SitlClient

REPO = Path(__file__).resolve().parents[1]


def test_sitl_command_serves_a_client_and_stops_cleanly_on_ctrl_c():
    proc = subprocess.Popen([sys.executable, "-m", "mission.cli", "sitl", "--listen", "tcpin:127.0.0.1:0",
                             "--speedup", "20", "--ekf-ready", "1"], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert "connect to tcp:127.0.0.1:" in line
        url = line.split("connect to ")[1].split()[0]
        client = SitlClient(url, 20.0)
        try:
            hb = client.wait_message("HEARTBEAT", timeout_s=5.0)
            assert hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        finally:
            client.close()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_bad_listen_url_is_one_line_and_exit_2(capsys):
    assert main(["sitl", "--listen", "serial:/dev/ttyUSB0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "listen" in err


def test_missing_world_file_is_exit_2(capsys, tmp_path):
    assert main(["sitl", "--world", str(tmp_path / "nope.yaml"), "--listen", "tcpin:127.0.0.1:0"]) == 2
    assert "nope.yaml" in capsys.readouterr().err
