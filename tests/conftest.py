"""What the whole suite shares: the markers and the shared reference's whereabouts.

Markers (``pytest -m "not slow"`` is the quick loop; the README's command runs everything):

- ``e2e``: flies a mission end to end through the built-in SITL over MAVLink on loopback;
- ``slow``: takes more than a few seconds of wall time.

The recorded ArduPilot session lives beside the repository, in ``../shared/reference/ardupilot``.
Where it is missing a test that needs it is skipped, except under CI (``CI`` set in the
environment, as ``.ci/run`` sets it), where it fails: CI must not pass on tests it did not run.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

SHARED_REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference" / "ardupilot"


def shared_reference(name: str) -> Path:
    """The shared reference file ``name``; skip (fail under CI) when it is not there."""
    path = SHARED_REFERENCE / name
    if not path.is_file():
        message = f"the shared reference {path} is missing (it lives in ../shared beside the repository)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return path


def vehicle_board(**values):
    """A fresh blackboard with the vehicle keys writable and ``values`` (blackboard keys of
    ``mission.blackboard``, by their constant's name: ``POSITION_OK=True``) set: what a
    behaviour's unit test reads as the vehicle's state."""
    import py_trees
    from py_trees.common import Access

    from mission import blackboard as bb

    py_trees.blackboard.Blackboard.clear()
    client = py_trees.blackboard.Client(name="test")
    for key in bb.VEHICLE_KEYS:
        client.register_key(key=key, access=Access.WRITE)
    for name, value in values.items():
        client.set(getattr(bb, name), value)
    return client
