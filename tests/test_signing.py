"""MAVLink 2 signing: with a key the vehicle link signs what it sends, and the built-in SITL
(set up like a signed ArduPilot) carries out signed commands and ignores unsigned or wrongly
signed ones; key files and the mission's ``vehicle.signing_key_file`` are checked as input."""
from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from common.errors import InputError
from common.signing import load_signing_key
from flight.errors import CommandTimeout, LinkError
from flight.link import VehicleLink
from mission.loader import load_mission
from sim.sitl import SitlAutopilot, SitlConfig

KEY = bytes(range(32))
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def signed_sitl():
    sitl = SitlAutopilot("tcpin:127.0.0.1:0", speedup=10.0, config=SitlConfig(ekf_ready_s=0.5),
                         signing_key=KEY).start()
    yield sitl
    sitl.stop()


def _link(sitl, key):
    link = VehicleLink(sitl.connect_url, signing_key=key, ack_timeout_s=0.3, ack_retries=1)
    link.connect(timeout_s=5.0, request_streams=False)
    return link


def test_signed_commands_are_carried_out(signed_sitl):
    link = _link(signed_sitl, KEY)
    try:
        link.set_mode("LOITER")
        assert signed_sitl.state.mode == "LOITER"
        assert link.telemetry.mode == "LOITER"          # the vehicle's signed telemetry is read
        assert link._conn.mav.signing.goodsig_count > 0
        link.set_mode("GUIDED")
    finally:
        link.close()


@pytest.mark.parametrize("key", [None, hashlib.sha256(b"not the key").digest()])
def test_unsigned_or_wrongly_signed_commands_are_ignored(signed_sitl, key):
    before = signed_sitl.state.mode
    target = "LAND" if before != "LAND" else "LOITER"
    if key is None:
        link = _link(signed_sitl, None)                 # heartbeats still arrive: it connects
    else:
        link = VehicleLink(signed_sitl.connect_url, signing_key=key, ack_timeout_s=0.3, ack_retries=1)
        with pytest.raises(LinkError):                  # the vehicle's messages fail our signature check
            link.connect(timeout_s=1.0, request_streams=False)
        link = _link(signed_sitl, None)
        link._conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=lambda *_: True)
    try:
        with pytest.raises(CommandTimeout):
            link.set_mode(target)
        assert signed_sitl.state.mode == before
    finally:
        link.close()


def test_key_files_hex_or_passphrase(tmp_path):
    hex_file = tmp_path / "hex.key"
    hex_file.write_text(KEY.hex() + "\n", encoding="utf-8")
    assert load_signing_key(hex_file) == KEY
    phrase = tmp_path / "phrase.key"
    phrase.write_text("correct horse battery staple\n", encoding="utf-8")
    assert load_signing_key(phrase) == hashlib.sha256(b"correct horse battery staple").digest()
    for name, content in (("empty.key", b"  \n"), ("binary.key", b"\xff\xfe\x00"), ("huge.key", b"x" * 5000)):
        (tmp_path / name).write_bytes(content)
        with pytest.raises(InputError) as error:
            load_signing_key(tmp_path / name, field="--signing-key")
        assert error.value.field == "--signing-key" and error.value.file == str(tmp_path / name)
    with pytest.raises(InputError, match="no such key file"):
        load_signing_key(tmp_path / "missing.key")


def test_mission_signing_key_file_is_resolved_and_checked(tmp_path):
    text = (REPO / "missions" / "search_and_locate.yaml").read_text(encoding="utf-8")
    text = text.replace("world: worlds/", f"world: {REPO}/missions/worlds/")
    (tmp_path / "vehicle.key").write_text(KEY.hex(), encoding="utf-8")
    good = tmp_path / "good.yaml"
    good.write_text(text.replace("vehicle:\n", "vehicle:\n  signing_key_file: vehicle.key\n"), encoding="utf-8")
    assert load_mission(good).vehicle.signing_key_file == tmp_path / "vehicle.key"
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("vehicle:\n", "vehicle:\n  signing_key_file: nowhere.key\n"), encoding="utf-8")
    with pytest.raises(InputError) as error:
        load_mission(bad)
    assert error.value.field == "vehicle.signing_key_file" and "no such key file" in error.value.message
