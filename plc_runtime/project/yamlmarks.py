"""Load YAML into plain Python data and remember where each value stood in the file.

``load_marked(text)`` returns ``(data, marks, problems)``: ``marks.value[path]`` and
``marks.key[path]`` give the 1-based (line, column) of the value at ``path`` and of its key,
where a path is a tuple of mapping keys and sequence indices. Duplicate mapping keys, which
PyYAML silently collapses, are reported in ``problems``. A syntax error raises
``YamlSyntaxError`` with its position.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import yaml

Path = tuple[str | int, ...]
Mark = tuple[int, int]
# libyaml's parser when PyYAML has it (about 8x faster on the default project)
_LOADER: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class YamlSyntaxError(ValueError):
    def __init__(self, line: int, col: int, message: str) -> None:
        super().__init__(message)
        self.line = line
        self.col = col


@dataclass
class Marks:
    value: dict[Path, Mark] = field(default_factory=dict)
    key: dict[Path, Mark] = field(default_factory=dict)

    def at(self, path: Path, *, key: bool = False) -> Mark:
        """The position of ``path``, or of its nearest ancestor that has one."""
        table = self.key if key else self.value
        p = tuple(path)
        while p:
            if p in table:
                return table[p]
            if key and p in self.value:
                return self.value[p]
            p = p[:-1]
        return self.value.get((), (1, 1))


def _pos(node: yaml.Node) -> Mark:
    return (node.start_mark.line + 1, node.start_mark.column + 1)


def load_marked(text: str) -> tuple[Any, Marks, list[tuple[Mark, str]]]:
    try:
        root = yaml.compose(text, Loader=_LOADER)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        what = " ".join(p for p in (exc.context, exc.problem) if p)
        raise YamlSyntaxError(line, col, f"YAML syntax error: {what}") from None
    except yaml.YAMLError as exc:  # pragma: no cover - non-marked YAML errors are rare
        raise YamlSyntaxError(1, 1, f"YAML error: {exc}") from None
    marks = Marks()
    problems: list[tuple[Mark, str]] = []
    if root is None:
        return None, marks, problems
    constructor = yaml.SafeLoader("")  # used only to construct scalars with YAML 1.1 rules

    def scalar(node: yaml.Node) -> Any:
        try:
            return constructor.construct_object(node, deep=True)
        except yaml.constructor.ConstructorError as exc:  # e.g. an unknown tag "!Foo"
            raise YamlSyntaxError(*_pos(node), f"YAML error: {exc.problem}") from None

    def build(node: yaml.Node, path: Path) -> Any:
        marks.value[path] = _pos(node)
        if isinstance(node, yaml.MappingNode):
            constructor.flatten_mapping(node)  # resolve YAML merge keys (<<)
            out: dict[Any, Any] = {}
            for key_node, value_node in node.value:
                key = scalar(key_node)
                if not isinstance(key, str | int | float | bool) or key is None:
                    problems.append((_pos(key_node), "mapping keys must be plain scalars"))
                    continue
                skey = str(key)
                if skey in out:
                    first = marks.key.get((*path, skey), (0, 0))
                    problems.append(
                        (_pos(key_node), f"duplicate key '{skey}' (first given on line {first[0]})")
                    )
                    continue
                marks.key[(*path, skey)] = _pos(key_node)
                out[skey] = build(value_node, (*path, skey))
            return out
        if isinstance(node, yaml.SequenceNode):
            return [build(item, (*path, i)) for i, item in enumerate(node.value)]
        return scalar(node)

    return build(root, ()), marks, problems
