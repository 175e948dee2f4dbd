"""Property-based fuzzing of the mission and world loaders: whatever the file holds, loading
either succeeds or raises one InputError naming the file (one line, no traceback)."""
from __future__ import annotations

from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from common.errors import InputError
from common.yamlsource import load_yaml_text
from mission.loader import load_mission
from sim.world import load_world, parse_world

REPO = Path(__file__).resolve().parents[1]
MISSIONS = [REPO / "missions" / "accident_response.yaml", REPO / "missions" / "search_and_locate.yaml"]
WORLDS = [REPO / "missions" / "worlds" / "accident_response.yaml", REPO / "missions" / "worlds" / "search_and_locate.yaml"]
FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

# Values that break type checks, ranges and finiteness in every way a hand-edited file might.
ODD_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6),
    st.sampled_from([0.0, -1.0, 1e308, -1e308, float("nan"), float("inf"), -float("inf"), 0.5]),
    st.text(max_size=12), st.lists(st.integers(-5, 40), max_size=4),
    st.dictionaries(st.text(max_size=6), st.integers(), max_size=2),
)


def _paths(data, prefix=()):
    """Every (path, value) inside nested dicts and lists."""
    yield prefix, data
    if isinstance(data, dict):
        for key, value in data.items():
            yield from _paths(value, prefix + (key,))
    elif isinstance(data, list):
        for index, value in enumerate(data):
            yield from _paths(value, prefix + (index,))


def _replace(data, path, value):
    if not path:
        return value
    copy = dict(data) if isinstance(data, dict) else list(data)
    copy[path[0]] = _replace(data[path[0]], path[1:], value)
    return copy


def _plain(data):
    if isinstance(data, dict):
        return {k: _plain(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_plain(v) for v in data]
    return data


def _mutated(source: Path, data_choice, value, drop: bool) -> str:
    """The file with one value replaced (or one key or item removed), as YAML text."""
    original = _plain(load_yaml_text(source.read_text(encoding="utf-8"), str(source)))
    paths = [p for p, _ in _paths(original) if p]
    path = data_choice.draw(st.sampled_from(paths))
    if drop:
        parent = original
        for key in path[:-1]:
            parent = parent[key]
        holder = dict(parent) if isinstance(parent, dict) else list(parent)
        del holder[path[-1]]
        mutated = _replace(original, path[:-1], holder)
    else:
        mutated = _replace(original, path, value)
    return yaml.safe_dump(mutated, sort_keys=False)


def _assert_clean(error: InputError, file: Path) -> None:
    text = str(error)
    assert text.startswith(str(file)) and "\n" not in text and "Traceback" not in text


@FUZZ
@given(data=st.data(), value=ODD_VALUES, drop=st.booleans(), which=st.sampled_from(MISSIONS))
def test_mutated_missions_load_or_raise_input_error(tmp_path_factory, data, value, drop, which):
    folder = tmp_path_factory.mktemp("mission")
    text = _mutated(which, data, value, drop).replace("worlds/", f"{which.parent}/worlds/", 1)
    path = folder / "m.yaml"
    path.write_text(text, encoding="utf-8")
    try:
        load_mission(path)
    except InputError as error:
        _assert_clean(error, path)


@FUZZ
@given(data=st.data(), value=ODD_VALUES, drop=st.booleans(), which=st.sampled_from(WORLDS))
def test_mutated_worlds_load_or_raise_input_error(tmp_path_factory, data, value, drop, which):
    path = tmp_path_factory.mktemp("world") / "w.yaml"
    path.write_text(_mutated(which, data, value, drop), encoding="utf-8")
    try:
        load_world(path)
    except InputError as error:
        _assert_clean(error, path)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.recursive(ODD_VALUES, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                        st.dictionaries(st.sampled_from(
                                                            ["name", "arena", "home_ned", "sites", "people",
                                                             "obstacles", "occluders", "steps", "world", "x"]),
                                                            inner, max_size=5)),
                    max_leaves=20))
def test_random_structures_load_or_raise_input_error(tmp_path_factory, data):
    try:
        parse_world(data, file="w.yaml")
    except InputError as error:
        assert str(error).startswith("w.yaml") and "\n" not in str(error)
    path = tmp_path_factory.mktemp("random") / "m.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    try:
        load_mission(path)
    except InputError as error:
        _assert_clean(error, path)


@FUZZ
@given(junk=st.binary(max_size=300))
def test_random_bytes_as_a_mission_are_input_errors(tmp_path_factory, junk):
    path = tmp_path_factory.mktemp("junk") / "m.yaml"
    path.write_bytes(junk)
    try:
        load_mission(path)
    except InputError as error:
        _assert_clean(error, path)
    else:
        raise AssertionError("random bytes loaded as a mission")
