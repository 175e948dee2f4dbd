"""Safe YAML loading that remembers where every value came from.

``load_yaml(path)`` returns plain Python data (dict, list, str, int, float, bool, None) built by
PyYAML's *safe* composer: no object construction, no custom tags, bounded size. Mappings come
back as :class:`LineDict` and sequences as :class:`LineList`, which carry the 1-based line of
each key or item, so a validator can say ``missions/x.yaml:12: steps[3].approach.standoff: ...``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from common.errors import InputError

MAX_YAML_BYTES = 1_000_000
MAX_YAML_NODES = 200_000


class LineDict(dict):
    """A dict that knows the line of each key (``line_of(key)``) and its own line."""

    line: int | None = None

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.key_lines: dict[Any, int] = {}

    def line_of(self, key: Any) -> int | None:
        return self.key_lines.get(key, self.line)


class LineList(list):
    """A list that knows the line of each item (``line_of(index)``) and its own line."""

    line: int | None = None

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.item_lines: list[int] = []

    def line_of(self, index: int) -> int | None:
        if 0 <= index < len(self.item_lines):
            return self.item_lines[index]
        return self.line


def _convert(node: yaml.Node, file: str) -> Any:
    line = node.start_mark.line + 1
    if isinstance(node, (yaml.MappingNode, yaml.SequenceNode)) and node.tag not in _COLLECTION_TAGS:
        raise InputError(f"unsupported YAML tag {node.tag!r}", file=file, line=line)
    if isinstance(node, yaml.MappingNode):
        out = LineDict()
        out.line = line
        for key_node, value_node in node.value:
            key = _convert(key_node, file)
            if isinstance(key, (dict, list)):
                raise InputError("mapping keys must be plain values", file=file,
                                 line=key_node.start_mark.line + 1)
            if key in out:
                raise InputError(f"duplicate key {key!r}", file=file,
                                 line=key_node.start_mark.line + 1)
            out[key] = _convert(value_node, file)
            out.key_lines[key] = key_node.start_mark.line + 1
        return out
    if isinstance(node, yaml.SequenceNode):
        out_list = LineList(_convert(item, file) for item in node.value)
        out_list.line = line
        out_list.item_lines = [item.start_mark.line + 1 for item in node.value]
        return out_list
    if node.tag == "tag:yaml.org,2002:timestamp":
        return str(node.value)  # dates stay text: nothing here needs datetime objects
    if node.tag in _PLAIN_SCALAR_TAGS:
        return yaml.SafeLoader.construct_object(_SCALAR_LOADER, node, deep=True)
    raise InputError(f"unsupported YAML tag {node.tag!r}", file=file, line=line)


_COLLECTION_TAGS = {"tag:yaml.org,2002:map", "tag:yaml.org,2002:seq"}
_PLAIN_SCALAR_TAGS = {f"tag:yaml.org,2002:{name}" for name in ("str", "int", "float", "bool", "null")}


class _ScalarLoader(yaml.SafeLoader):
    def __init__(self) -> None:  # a loader with no stream: only used to construct scalars
        yaml.SafeLoader.__init__(self, "")


_SCALAR_LOADER = _ScalarLoader()


def load_yaml_text(text: str, file: str = "<string>") -> Any:
    """Parse YAML text into line-aware plain data; raise :class:`InputError` on anything bad."""
    if len(text.encode("utf-8", "replace")) > MAX_YAML_BYTES:
        raise InputError(f"file is larger than {MAX_YAML_BYTES} bytes", file=file)
    try:
        loader = yaml.SafeLoader(text)
        try:
            node = loader.get_single_node()
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        line = mark.line + 1 if mark is not None else None
        raise InputError(f"invalid YAML: {error.problem or error.context}", file=file,
                         line=line) from None
    except yaml.YAMLError as error:
        raise InputError(f"invalid YAML: {error}", file=file) from None
    except RecursionError:
        raise InputError("YAML nested too deeply", file=file) from None
    if node is None:
        raise InputError("file is empty", file=file, line=1)
    _check_expanded_size(node, file)
    try:
        return _convert(node, file)
    except yaml.YAMLError as error:
        raise InputError(f"invalid YAML value: {error}", file=file,
                         line=node.start_mark.line + 1) from None
    except RecursionError:
        raise InputError("YAML nested too deeply", file=file) from None


def _check_expanded_size(root: yaml.Node, file: str) -> None:
    """Refuse documents whose aliases expand past MAX_YAML_NODES (a "billion laughs" bomb):
    the composer shares an aliased node, but converting it copies it at every use."""
    count, stack = 0, [root]
    while stack:
        node = stack.pop()
        count += 1
        if count > MAX_YAML_NODES:
            raise InputError(f"more than {MAX_YAML_NODES} values once aliases are expanded", file=file,
                             line=root.start_mark.line + 1)
        if isinstance(node, yaml.MappingNode):
            for key_node, value_node in node.value:
                stack += (key_node, value_node)
        elif isinstance(node, yaml.SequenceNode):
            stack += node.value


def load_yaml(path: str | Path) -> Any:
    """Read and parse a YAML file (see :func:`load_yaml_text`)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_YAML_BYTES:
            raise InputError(f"file is larger than {MAX_YAML_BYTES} bytes", file=path)
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("no such file", file=path) from None
    except IsADirectoryError:
        raise InputError("is a directory, not a YAML file", file=path) from None
    except UnicodeDecodeError:
        raise InputError("not UTF-8 text", file=path) from None
    except OSError as error:
        raise InputError(f"cannot read: {error.strerror}", file=path) from None
    return load_yaml_text(text, file=str(path))
