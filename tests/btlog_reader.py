"""A reader of BehaviorTree.CPP's FileLogger2 ``.btlog`` files, written from the format as
``bt_file_logger_v2.cpp`` writes it (independently of ``mission.inspect.btlog``), so that the
export is checked against the format rather than against itself.

    "BTCPP4-FileLogger2", uint8 protocol, int32 LE XML size N, N bytes of XML,
    int64 LE first timestamp (us since the epoch), then 9-byte records:
    6 bytes LE timestamp (us after the first), uint16 LE node uid, uint8 status.
"""
from __future__ import annotations

from dataclasses import dataclass

HEADER = b"BTCPP4-FileLogger2"
RECORD_BYTES = 9


@dataclass
class BtLog:
    protocol: int
    xml: str
    start_us: int
    transitions: list[tuple[int, int, int]]   # (us after start, uid, status)


def read_btlog(data: bytes) -> BtLog:
    if not data.startswith(HEADER):
        raise ValueError("no FileLogger2 header")
    at = len(HEADER)
    protocol = data[at]
    at += 1
    xml_size = int.from_bytes(data[at:at + 4], "little", signed=True)
    at += 4
    xml = data[at:at + xml_size].decode("utf-8")
    at += xml_size
    start_us = int.from_bytes(data[at:at + 8], "little", signed=True)
    at += 8
    body = data[at:]
    if len(body) % RECORD_BYTES:
        raise ValueError(f"{len(body)} bytes of records is not a whole number of {RECORD_BYTES}-byte records")
    transitions = []
    for offset in range(0, len(body), RECORD_BYTES):
        record = body[offset:offset + RECORD_BYTES]
        transitions.append((int.from_bytes(record[0:6], "little"), int.from_bytes(record[6:8], "little"),
                            record[8]))
    return BtLog(protocol, xml, start_us, transitions)
