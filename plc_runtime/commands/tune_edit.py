"""``tune fuzzy --write``: put the factors into the project file, leaving the rest as it was.

The file is edited as text, as ``plc-runtime user add`` does: the YAML is composed to
find where each value sits, only those scalars are replaced (a comment after a value
stays), a missing key is added as a line after the mapping's last key, and the edited
text is loaded and validated before it atomically replaces the file.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from .user import UserEditError, _get, _insert_at, _splice, _validate, _write_atomic

__all__ = ["ProjectEditError", "set_values", "write_fuzzy_factors"]


class ProjectEditError(ValueError):
    """The project file cannot be edited safely; the message says what to do instead."""


def _node_at(root: yaml.Node | None, path: list[str | int]) -> yaml.MappingNode:
    if root is None:
        raise ProjectEditError("the project file is empty")
    node = root
    where = ""
    for key in path:
        where = f"{where}.{key}" if where else str(key)
        if isinstance(key, int):
            if not isinstance(node, yaml.SequenceNode) or key >= len(node.value):
                raise ProjectEditError(f"the project file has no '{where}'")
            node = node.value[key]
        else:
            found = _get(node, key)
            if found is None:
                raise ProjectEditError(f"the project file has no '{where}'")
            node = found[1]
    if not isinstance(node, yaml.MappingNode) or getattr(node, "flow_style", False) or (
            not node.value):
        raise ProjectEditError(f"'{where}' is not a block mapping with keys; edit it by hand")
    return node


def set_values(text: str, path: list[str | int], values: dict[str, str]) -> str:
    """``text`` with the mapping at ``path`` holding ``values`` (YAML scalars as text)."""
    root = yaml.compose(text, Loader=yaml.SafeLoader)
    node = _node_at(root, path)
    edits: list[tuple[int, int, str]] = []
    missing: list[str] = []
    for key, value in values.items():
        found = _get(node, key)
        if found is None:
            missing.append(key)
            continue
        v = found[1]
        if not isinstance(v, yaml.ScalarNode):
            raise ProjectEditError(f"'{key}' is not a plain value; edit it by hand")
        edits.append((v.start_mark.index, v.end_mark.index, value))
    for start, end, value in sorted(edits, reverse=True):
        text = text[:start] + value + text[end:]
    if missing:
        node = _node_at(yaml.compose(text, Loader=yaml.SafeLoader), path)
        pad = " " * node.value[0][0].start_mark.column
        text = _splice(text, _insert_at(text, node), [f"{pad}{k}: {values[k]}" for k in missing])
    return text


def _paper_program(cfg: object) -> int:
    for i, prog in enumerate(getattr(cfg, "programs", ())):
        if hasattr(prog.params, "fuzzy"):
            return i
    raise ProjectEditError("the project has no program with fuzzy parameters (paper_loop)")


def write_fuzzy_factors(path: Path, factors: dict[str, float | str]) -> None:
    """Put ``factors`` into ``programs[i].params.fuzzy`` of the project file at ``path``."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ProjectEditError(f"cannot read {path}: {exc.strerror}") from None
    try:
        cfg = _validate(text, str(path), path)
        index = _paper_program(cfg)
        values = {k: (v if isinstance(v, str) else f"{v:.6g}") for k, v in factors.items()}
        new_text = set_values(text, ["programs", index, "params", "fuzzy"], values)
        new_cfg = _validate(new_text, str(path), path)
    except UserEditError as exc:
        raise ProjectEditError(str(exc)) from None
    got = new_cfg.programs[index].params.fuzzy
    for k, v in values.items():
        want = v if isinstance(factors[k], str) else float(v)
        if getattr(got, k) != want:  # pragma: no cover - a bug in the text edit
            raise ProjectEditError(f"the edited file does not hold {k} = {v}; nothing written")
    _write_atomic(path, new_text)
