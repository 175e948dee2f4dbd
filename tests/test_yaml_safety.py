"""YAML loading is safe: no object construction through tags, bounded size, bounded alias
expansion and nesting, and every refusal is an InputError naming the file."""
from __future__ import annotations

import time

import pytest
from hypothesis import given, settings, strategies as st

from common.errors import InputError
from common.yamlsource import MAX_YAML_BYTES, load_yaml, load_yaml_text


@pytest.mark.parametrize("text", [
    '!!python/object/apply:os.system ["touch /tmp/pwned-by-yaml"]',
    "!!python/object:builtins.object {}",
    "a: !!python/name:os.system",
    "!!set {a, b}",
    "a: !!binary aGVsbG8=",
    "a: !custom 1",
    "%TAG ! tag:yaml.org,2002:python/\n---\n!object:os.system x",
])
def test_tags_that_would_build_objects_are_refused(text, tmp_path):
    with pytest.raises(InputError, match="unsupported YAML tag"):
        load_yaml_text(text, file="evil.yaml")
    assert not (tmp_path / "pwned-by-yaml").exists()


def test_billion_laughs_is_refused_quickly():
    text = 'a: &a ["x","x","x","x","x","x","x","x","x","x"]\n'
    for level in range(1, 9):
        name, previous = chr(ord("a") + level), chr(ord("a") + level - 1)
        text += f"{name}: &{name} [" + ",".join([f"*{previous}"] * 10) + "]\n"
    began = time.monotonic()
    with pytest.raises(InputError, match="aliases are expanded"):
        load_yaml_text(text, file="bomb.yaml")
    assert time.monotonic() - began < 5.0


def test_recursive_alias_is_refused():
    with pytest.raises(InputError):
        load_yaml_text("a: &a [*a]")


@pytest.mark.parametrize("text", ["[" * 5000 + "]" * 5000, "{a: " * 3000 + "1" + "}" * 3000])
def test_deep_nesting_is_refused(text):
    with pytest.raises(InputError, match="nested too deeply"):
        load_yaml_text(text)


def test_oversized_file_is_refused_before_parsing(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text("a: " + "x" * (MAX_YAML_BYTES + 1), encoding="utf-8")
    with pytest.raises(InputError, match="larger than") as error:
        load_yaml(path)
    assert error.value.file == str(path)


def test_not_utf8_and_missing_files_are_input_errors(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(InputError, match="UTF-8"):
        load_yaml(path)
    with pytest.raises(InputError, match="no such file"):
        load_yaml(tmp_path / "missing.yaml")


def test_plain_data_still_loads_with_lines():
    data = load_yaml_text("name: x\nsteps:\n  - takeoff\n  - {goto: home}\n")
    assert data == {"name": "x", "steps": ["takeoff", {"goto": "home"}]}
    assert data.line_of("steps") == 2 and data["steps"].line_of(1) == 4


@settings(max_examples=150, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("ab:-[]{},&*!|>'\"#%@` \n\t0.1e")), max_size=120))
def test_any_text_loads_or_is_an_input_error(text):
    try:
        load_yaml_text(text, file="fuzz.yaml")
    except InputError as error:
        assert "\n" not in str(error) and str(error).startswith("fuzz.yaml")
