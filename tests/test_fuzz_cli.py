"""Property-based fuzzing of the command line, in-process: bad arguments never give a
traceback; they exit 2 with one line on stderr naming the problem."""
from __future__ import annotations

import os
from pathlib import Path

from hypothesis import HealthCheck, given, settings, strategies as st

from mission.cli import main

REPO = Path(__file__).resolve().parents[1]
FUZZ = settings(max_examples=30, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

# Commands whose first argument is a file or directory: a missing or broken one is bad input.
FILE_COMMANDS = ["validate", "show", "dry-run", "launch", "campaign", "inspect"]
OPTIONS = ["--speedup", "--seed", "--log-dir", "--connect", "--camera", "--camera-size", "--format", "--out",
           "--runs", "--jobs", "--faults", "--at", "--plot", "--html", "--first-seed", "--keep-logs",
           "--max-duration", "--quiet", "--bogus", "-v"]
WORK_WITHOUT_FILES = {"sitl", "train", "dataset", "evaluate", "plan", "-h", "--help"}
VALUES = st.one_of(st.sampled_from(["0", "-1", "nan", "inf", "1e999", "", "x" * 300, "12x", "640x", "0x0",
                                    "udp:", "tcp:999999", "none", "harsh", "--", "-", "\x00", "é"]),
                   st.text(max_size=10))


def _run(argv, capsys) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as stop:
        code = stop.code
    captured = capsys.readouterr()
    return code, captured.err


def _assert_bad_input(code: int, err: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, err
    assert "Traceback" not in err
    assert len(lines) == 1, err


@FUZZ
@given(command=st.sampled_from(FILE_COMMANDS), name=st.text(min_size=1, max_size=20).filter(lambda s: "\x00" not in s),
       options=st.lists(st.tuples(st.sampled_from(OPTIONS), VALUES), max_size=4))
def test_missing_files_and_odd_options_exit_2(tmp_path_factory, capsys, command, name, options):
    missing = tmp_path_factory.mktemp("cli") / f"missing-{abs(hash(name))}.yaml"
    argv = [command, str(missing)] + [item for pair in options for item in pair]
    _assert_bad_input(*_run(argv, capsys))


@FUZZ
@given(command=st.sampled_from(["validate", "show", "dry-run", "campaign"]), junk=st.binary(max_size=200))
def test_broken_mission_files_exit_2(tmp_path_factory, capsys, command, junk):
    path = tmp_path_factory.mktemp("cli") / "broken.yaml"
    path.write_bytes(b"name: broken\nsteps: [takeoff, {goto: nowhere}]\n" + junk)
    _assert_bad_input(*_run([command, str(path)], capsys))


@FUZZ
@given(argv=st.lists(st.one_of(st.sampled_from(OPTIONS + FILE_COMMANDS), VALUES), min_size=0, max_size=5))
def test_arbitrary_argument_lists_never_trace_back(capsys, argv):
    # Anything that could start real work is kept out: an existing file, or a command that needs none.
    if any(a in WORK_WITHOUT_FILES or ("\x00" not in a and os.path.exists(a)) for a in argv):
        return
    _assert_bad_input(*_run(argv, capsys))


def test_a_real_mission_with_a_bad_option_value_names_the_option(capsys):
    code, err = _run(["dry-run", str(REPO / "missions" / "search_and_locate.yaml"), "--speedup", "1000"], capsys)
    _assert_bad_input(code, err)
    assert "--speedup" in err
