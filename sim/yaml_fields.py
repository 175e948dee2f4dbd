"""Typed, line-aware access to YAML data for validators.

:class:`FieldReader` reads values out of the mappings and lists that
:func:`common.yamlsource.load_yaml` returns (or out of plain Python data, which has no lines)
and raises :class:`common.errors.InputError` naming the file, the line and the dotted field
path (``people[1].position_ned``) when a value has the wrong type or range.
"""
from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from common.errors import InputError

NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")


class FieldReader:
    """Typed access to line-aware YAML data, raising InputError with file, line and field."""

    def __init__(self, file: str) -> None:
        self.file = file

    def fail(self, message: str, container: Any, key: Any, field: str) -> None:
        line_of = getattr(container, "line_of", None)
        line = line_of(key) if line_of is not None else None
        raise InputError(message, file=self.file, line=line, field=field)

    def mapping(self, container: Any, key: Any, field: str, allowed: set[str] | None,
                required: set[str] = frozenset()) -> dict:
        """The mapping at ``container[key]``; ``allowed=None`` accepts any keys."""
        value = container[key]
        if not isinstance(value, dict):
            self.fail(f"must be a mapping, got {_kind(value)}", container, key, field)
        for name in value if allowed is not None else ():
            if name not in allowed:
                choices = ", ".join(sorted(allowed))
                self.fail(f"unknown key {name!r} (expected one of: {choices})", value, name,
                          f"{field}.{name}" if field else str(name))
        for name in sorted(required):
            if name not in value:
                self.fail(f"missing required key {name!r}", container, key, field or "<top>")
        return value

    def number(self, container: Any, key: Any, field: str, *, minimum: float | None = None,
               positive: bool = False) -> float:
        value = container[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(f"must be a number, got {_kind(value)}", container, key, field)
        value = float(value)
        if not math.isfinite(value):
            self.fail("must be a finite number", container, key, field)
        if positive and value <= 0.0:
            self.fail(f"must be positive, got {value:g}", container, key, field)
        if minimum is not None and value < minimum:
            self.fail(f"must be at least {minimum:g}, got {value:g}", container, key, field)
        return value

    def text(self, container: Any, key: Any, field: str, *, choices: tuple[str, ...] = (),
             name_like: bool = False) -> str:
        value = container[key]
        if not isinstance(value, str) or not value:
            self.fail(f"must be a non-empty string, got {_kind(value)}", container, key, field)
        if choices and value not in choices:
            self.fail(f"must be one of {', '.join(choices)}, got {value!r}", container, key, field)
        if name_like and not NAME.match(value):
            self.fail(f"{value!r} is not a plain name (letters, digits, _ and -)", container, key,
                      field)
        return value

    def boolean(self, container: Any, key: Any, field: str) -> bool:
        value = container[key]
        if not isinstance(value, bool):
            self.fail(f"must be true or false, got {_kind(value)}", container, key, field)
        return value

    def vector(self, container: Any, key: Any, field: str, lengths: tuple[int, ...],
               *, positive: bool = False) -> np.ndarray:
        value = container[key]
        if not isinstance(value, list) or len(value) not in lengths:
            sizes = " or ".join(str(n) for n in lengths)
            self.fail(f"must be a list of {sizes} numbers", container, key, field)
        return np.array([self.number(value, i, f"{field}[{i}]", positive=positive)
                         for i in range(len(value))])

    def colour(self, container: Any, key: Any, field: str) -> tuple[int, int, int]:
        value = container[key]
        if (not isinstance(value, list) or len(value) != 3
                or any(isinstance(c, bool) or not isinstance(c, int) or not 0 <= c <= 255
                       for c in value)):
            self.fail("must be [r, g, b] with integers 0..255", container, key, field)
        return int(value[0]), int(value[1]), int(value[2])

    def sequence(self, container: Any, key: Any, field: str) -> list:
        value = container[key]
        if not isinstance(value, list):
            self.fail(f"must be a list, got {_kind(value)}", container, key, field)
        return value


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return "a boolean"
    return {dict: "a mapping", list: "a list", str: "a string", int: "a number",
            float: "a number"}.get(type(value), type(value).__name__)
