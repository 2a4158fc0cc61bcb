"""Build the frozen parameter dataclass of a program or an I/O driver from config data.

``build_params(cls, data)`` returns ``(instance, errors)``; each error is ``(key, message)``
so the config loader can point at the offending line. Supported field types: bool, int,
float, str, ``Literal[...]``, ``X | None``, nested dataclasses, ``tuple[X, ...]`` and
``dict[str, X]``. Unknown keys are errors (a misspelt option must not pass silently).
"""

from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from typing import Any, Literal, TypeVar, Union, get_args, get_origin, get_type_hints

P = TypeVar("P")
Error = tuple[tuple[str | int, ...], str]


def build_params(cls: type[P], data: object) -> tuple[P | None, list[Error]]:
    value, errors = _convert(cls, data, ())
    return (value if not errors else None), errors


def suggest(word: str, choices: typing.Iterable[str]) -> str:
    near = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"; did you mean '{near[0]}'?" if near else ""


def _describe(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal:
        return " or ".join(repr(a) for a in get_args(tp))
    if origin in (Union, types.UnionType):
        return " or ".join(_describe(a) for a in get_args(tp))
    if tp is type(None):
        return "null"
    return getattr(tp, "__name__", str(tp))


def _convert(tp: Any, data: object, path: tuple[str | int, ...]) -> tuple[Any, list[Error]]:
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return _convert_dataclass(tp, data, path)
    if origin is Literal:
        if data in get_args(tp):
            return data, []
        return None, [(path, f"must be {_describe(tp)}, not {data!r}")]
    if origin in (Union, types.UnionType):
        args = get_args(tp)
        if data is None and type(None) in args:
            return None, []
        for a in args:
            if a is type(None):
                continue
            value, errs = _convert(a, data, path)
            if not errs:
                return value, []
        return None, [(path, f"must be {_describe(tp)}, not {data!r}")]
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(data, list | tuple):
            return None, [(path, f"must be a list, not {data!r}")]
        item_tp = args[0]
        out, errs = [], []
        for i, item in enumerate(data):
            v, e = _convert(item_tp, item, (*path, i))
            out.append(v)
            errs += e
        return tuple(out), errs
    if origin is dict:
        _k, v_tp = get_args(tp)
        if not isinstance(data, dict):
            return None, [(path, f"must be a mapping, not {data!r}")]
        outd, errs = {}, []
        for k, item in data.items():
            v, e = _convert(v_tp, item, (*path, k))
            outd[k] = v
            errs += e
        return outd, errs
    if tp is bool:
        if isinstance(data, bool):
            return data, []
        return None, [(path, f"must be true or false, not {data!r}")]
    if tp is int:
        if isinstance(data, int) and not isinstance(data, bool):
            return data, []
        return None, [(path, f"must be an integer, not {data!r}")]
    if tp is float:
        if isinstance(data, int | float) and not isinstance(data, bool):
            return float(data), []
        return None, [(path, f"must be a number, not {data!r}")]
    if tp is str:
        if isinstance(data, str):
            return data, []
        return None, [(path, f"must be a string, not {data!r}")]
    if tp is Any or tp is object:
        return data, []
    raise TypeError(f"build_params cannot convert to {tp!r}")  # a programming error


def _convert_dataclass(
    cls: type, data: object, path: tuple[str | int, ...]
) -> tuple[Any, list[Error]]:
    if data is None:
        data = {}
    if not isinstance(data, dict):
        return None, [(path, f"must be a mapping of parameters, not {data!r}")]
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    errors: list[Error] = []
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key not in fields:
            errors.append(((*path, key), f"unknown parameter '{key}'{suggest(str(key), fields)}"))
            continue
        v, e = _convert(hints[key], value, (*path, key))
        errors += e
        kwargs[key] = v
    for name, f in fields.items():
        no_default = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if name not in data and no_default:
            errors.append((path, f"missing parameter '{name}'"))
    if errors:
        return None, errors
    try:
        return cls(**kwargs), []
    except (TypeError, ValueError) as exc:  # __post_init__ checks of the dataclass
        return None, [(path, str(exc))]
