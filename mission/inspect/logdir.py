"""Opening a flight's log directory: the summary, the status log, and where the tlog and world are.

A directory without a status log (``tree.jsonl.gz``, or an older ``tree.jsonl``), or with it
or ``summary.json`` unreadable, is bad input (:class:`InputError`, one line naming the file).
A flight cut short (the process killed) leaves no ``summary.json``: its log still reads, with
the steps taken from the status log. The tlog and the world are optional: without them the
map has no track, or no obstacles.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import yaml

from common.errors import InputError
from mission.inspect.history import TreeHistory, read_history
from mission.inspect.telemetry import Track, read_track
from mission.statuslog import MISSION_FILE, SNAPSHOT_TREE_LOG, SUMMARY, TLOG, TREE_LOG, WORLD_FILE, tree_log_path


CUT_SHORT = "cut short (no summary.json)"


@dataclass
class FlightLog:
    path: Path
    summary: dict
    history: TreeHistory
    mission_text: str
    world_override: Path | None = None

    @property
    def name(self) -> str:
        return str(self.summary.get("mission", self.path.name))

    @property
    def tlog_path(self) -> Path | None:
        path = self.path / TLOG
        return path if path.is_file() else None

    @cached_property
    def track(self) -> Track:
        """The flown track (empty without a tlog)."""
        if self.tlog_path is None:
            return Track.empty()
        return read_track(self.tlog_path)

    @property
    def world_path(self) -> Path | None:
        """The world flown in: as given, the copy in the log, or the mission's ``world:`` beside the log."""
        if self.world_override is not None:
            return self.world_override
        if (self.path / WORLD_FILE).is_file():
            return self.path / WORLD_FILE
        try:
            world = (yaml.safe_load(self.mission_text) or {}).get("world")
        except (yaml.YAMLError, AttributeError):
            return None
        if isinstance(world, str) and (self.path / world).is_file():
            return self.path / world
        return None

    def world(self):
        """The world as ``sim.world.World``, or None when the log has none."""
        if self.world_path is None:
            return None
        from sim.world import load_world
        return load_world(self.world_path)


def open_log_dir(path: Path | str, *, world: Path | None = None) -> FlightLog:
    path = Path(path)
    if not path.is_dir():
        raise InputError("no such log directory", file=path)
    tree_log = tree_log_path(path)
    if tree_log is None:
        raise InputError(f"not a flight log: no {TREE_LOG} (nor an older {SNAPSHOT_TREE_LOG})", file=path)
    mission_path = path / MISSION_FILE
    mission_text = mission_path.read_text(encoding="utf-8", errors="replace") if mission_path.is_file() else ""
    summary = _read_summary(path / SUMMARY, mission_text)
    history = read_history(tree_log)
    if world is not None and not Path(world).is_file():
        raise InputError("no such world file", file=world, field="--world")
    return FlightLog(path, summary, history, mission_text, Path(world) if world is not None else None)


def _read_summary(path: Path, mission_text: str) -> dict:
    if not path.is_file():
        try:
            name = (yaml.safe_load(mission_text) or {}).get("name", path.parent.name)
        except (yaml.YAMLError, AttributeError):
            name = path.parent.name
        return {"mission": name, "outcome": CUT_SHORT, "steps": [], "plans": []}
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as error:
        raise InputError(f"not JSON ({error.msg})", file=path, line=error.lineno) from None
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"cannot read: {error}", file=path) from None
    if not isinstance(summary, dict) or "outcome" not in summary:
        raise InputError("missing", file=path, field="outcome")
    return summary
