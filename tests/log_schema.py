"""The status log's JSON Schema (docs/tree.schema.json), ready to validate lines with."""
from __future__ import annotations

import json
from pathlib import Path

import jsonschema

SCHEMA_PATH = Path(__file__).resolve().parents[1] / "docs" / "tree.schema.json"


def schema_validator() -> jsonschema.Draft202012Validator:
    schema = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def raw_log_lines(path: Path) -> list[dict]:
    """The JSON lines of a status log as written: the header, then the ticks (gzip read here
    with the standard library alone, as any other tool would)."""
    import gzip

    with gzip.open(path, "rt", encoding="utf-8") as file:
        return [json.loads(line) for line in file if line.strip()]


def snapshot_lines(path: Path) -> list[dict]:
    """Each tick of a ``tree.jsonl.gz`` as a whole snapshot (the older line format), decoded
    from the documented format by this independent reader: every node's status, message and
    whether it was visited, and the blackboard keys the line carries."""
    header, *ticks = raw_log_lines(path)
    assert header["format"] == "humandiffusion.tree/2"
    state = {node["id"]: ("INVALID", "") for node in header["nodes"]}
    visited: list[int] = []
    snapshots = []
    for tick in ticks:
        for node_id, status, message in tick["changes"]:
            state[node_id] = (status, message)
        visited = tick.get("ticked", visited)
        nodes = [{**node, "status": state[node["id"]][0], "message": state[node["id"]][1],
                  "ticked": node["id"] in visited} for node in header["nodes"]]
        snapshots.append({"time_s": tick["time_s"], "tick": tick["tick"], "duration_ms": tick["duration_ms"],
                          "nodes": nodes, "blackboard": tick["blackboard"]})
    return snapshots
