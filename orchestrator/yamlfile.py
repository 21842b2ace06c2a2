"""YAML loading that remembers where every value was written (file:line), for error messages."""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from yaml.constructor import SafeConstructor
from yaml.nodes import MappingNode, ScalarNode, SequenceNode


@dataclass
class Located:
    """A loaded document and the line of every key path in it."""

    data: Any
    path: Path
    lines: dict[tuple[Any, ...], int]

    def where(self, *keys: Any) -> str:
        """'file:line' of the deepest known prefix of ``keys``."""
        for n in range(len(keys), -1, -1):
            line = self.lines.get(tuple(keys[:n]))
            if line is not None:
                return f"{self.path}:{line}"
        return str(self.path)


class TeleopLoader(yaml.SafeLoader):
    """YAML 1.1 as PyYAML reads it, but with YAML 1.2 floats: ``1e-3`` is a number, not a string."""


TeleopLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                  |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def load_scalar(text: str) -> Any:
    """A command-line value read as YAML would read it in a scenario file."""
    return yaml.load(text, Loader=TeleopLoader)


class YamlSyntaxError(ValueError):
    def __init__(self, path: Path, line: int | None, message: str) -> None:
        self.path, self.line = path, line
        where = f"{path}:{line}" if line else str(path)
        super().__init__(f"{where}: not valid YAML: {message}")


def load_located(path: Path) -> Located:
    text = path.read_text(encoding="utf-8")
    try:
        node = yaml.compose(text, Loader=TeleopLoader)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        raise YamlSyntaxError(path, mark.line + 1 if mark else None,
                              " ".join(filter(None, [e.context, e.problem]))) from None
    except yaml.YAMLError as e:
        raise YamlSyntaxError(path, None, str(e)) from None
    lines: dict[tuple[Any, ...], int] = {}
    constructor = SafeConstructor()
    if node is None:
        return Located({}, path, lines)
    return Located(_convert(node, (), lines, constructor, path), path, lines)


def _convert(node: Any, keypath: tuple[Any, ...], lines: dict, constructor: SafeConstructor, path: Path) -> Any:
    lines.setdefault(keypath, node.start_mark.line + 1)
    if isinstance(node, MappingNode):
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            key = constructor.construct_object(key_node, deep=True)
            if key in out:
                raise YamlSyntaxError(path, key_node.start_mark.line + 1, f"key {key!r} appears twice")
            lines[keypath + (key,)] = key_node.start_mark.line + 1
            out[key] = _convert(value_node, keypath + (key,), lines, constructor, path)
        return out
    if isinstance(node, SequenceNode):
        return [_convert(v, keypath + (i,), lines, constructor, path) for i, v in enumerate(node.value)]
    if isinstance(node, ScalarNode):
        return constructor.construct_object(node, deep=True)
    raise YamlSyntaxError(path, node.start_mark.line + 1, f"unsupported YAML node {type(node).__name__}")
