"""Typed, validated settings built from plain mappings (TOML tables).

A settings class is a frozen dataclass whose fields carry their unit and
meaning in ``metadata["doc"]`` and whose ``__post_init__`` checks ranges with
:func:`check`. :func:`from_mapping` builds one from a dict as read by
``tomllib``: unknown keys, wrong types and out-of-range values raise
:class:`~itnn_mujoco.errors.ConfigError` naming the file, the dotted key, the
value and what was expected.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar, get_args, get_origin

from itnn_mujoco.errors import MISSING, ConfigError

__all__ = ["check", "check_finite", "doc", "from_mapping", "to_mapping"]

T = TypeVar("T")


def doc(default: Any = dataclasses.MISSING, text: str = "", **kw: Any) -> Any:
    """A dataclass field with a documentation string (unit and meaning)."""
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata={"doc": text}, **kw)
    if isinstance(default, (list, dict, set)):
        raise TypeError("mutable default: use a tuple")
    return dataclasses.field(default=default, metadata={"doc": text}, **kw)


def check(ok: bool, key: str, value: Any, expected: str) -> None:
    """Raise :class:`ConfigError` for ``key`` unless ``ok``."""
    if not ok:
        raise ConfigError(key, value, expected)


@functools.cache
def _float_fields(cls: type) -> tuple[tuple[str, bool], ...]:
    """(name, is_tuple) of the fields of ``cls`` typed ``float`` or ``tuple[float, ...]``
    (also inside ``X | None``)."""
    out = []
    for name, tp in typing.get_type_hints(cls).items():
        args = get_args(tp) if get_origin(tp) in (typing.Union, types.UnionType) else (tp,)
        for a in args:
            if a is float:
                out.append((name, False))
            elif get_origin(a) is tuple and get_args(a) and get_args(a)[0] is float:
                out.append((name, True))
    return tuple(out)


def _finite_number(v: Any) -> bool:
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond the float range
        return False


def check_finite(obj: Any) -> None:
    """Refuse a NaN, an infinity or a non-number in any float field of a settings object.

    Called first by every settings class's ``__post_init__``, so a settings
    object built directly in code is checked like one read from a file
    (which :func:`from_mapping` already refuses). ``None`` passes where the
    field allows it.

    Raises:
        ConfigError: naming the field, the value and "a finite number".
    """
    for name, is_tuple in _float_fields(type(obj)):
        v = getattr(obj, name)
        if v is None:
            continue
        if is_tuple:
            ok = isinstance(v, tuple) and all(_finite_number(x) for x in v)
            check(ok, name, v, "finite numbers")
        else:
            check(_finite_number(v), name, v, "a finite number")


def _type_name(tp: Any) -> str:
    origin = get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in get_args(tp))
    if origin is typing.Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if origin is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return (
                "a number or a list of numbers"
                if args[0] is float
                else (f"a list of {_type_name(args[0])}")
            )
        return f"a list of {len(args)} items"
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    if tp is type(None):
        return "none"
    if dataclasses.is_dataclass(tp):
        return "a table"
    return getattr(tp, "__name__", str(tp))


def _convert(tp: Any, value: Any, key: str, source: str | None) -> Any:
    """Convert ``value`` to type ``tp`` or raise ConfigError."""
    origin = get_origin(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(arg, value, key, source)
            except ConfigError as exc:
                errors.append(exc)
        # an error inside a table (a nested key) says more than "a table or none"
        deeper = [e for e in errors if e.key != key]
        if deeper:
            raise deeper[0]
        raise ConfigError(key, value, _type_name(tp), source)
    if origin is typing.Literal:
        if value in get_args(tp) and type(value) in {type(a) for a in get_args(tp)}:
            return value
        raise ConfigError(key, value, _type_name(tp), source)
    if origin is tuple:
        args = get_args(tp)
        variadic = len(args) == 2 and args[1] is Ellipsis
        if variadic and args[0] is float and isinstance(value, (int, float)):
            value = [value]  # a single number stands for a one-item list
        if not isinstance(value, (list, tuple)):
            raise ConfigError(key, value, _type_name(tp), source)
        if variadic:
            return tuple(_convert(args[0], v, f"{key}[{j}]", source) for j, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(key, value, _type_name(tp), source)
        return tuple(
            _convert(a, v, f"{key}[{j}]", source)
            for j, (a, v) in enumerate(zip(args, value, strict=True))
        )
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(key, value, "true or false", source)
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ConfigError(key, value, "an integer", source)
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            try:
                number = float(value)
            except OverflowError:  # an integer beyond the float range
                number = math.inf
            if not math.isfinite(number):
                raise ConfigError(key, value, "a finite number", source)
            return number
        raise ConfigError(key, value, "a number", source)
    if tp is str:
        if isinstance(value, str):
            return value
        raise ConfigError(key, value, "a string", source)
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError(key, value, "a table", source)
        return from_mapping(tp, value, source=source, prefix=key)
    raise TypeError(f"unsupported settings type {tp!r} for {key}")


def from_mapping(
    cls: type[T],
    data: Mapping[str, Any],
    *,
    source: str | Path | None = None,
    prefix: str = "",
    base: Mapping[str, Any] | None = None,
) -> T:
    """Build settings class ``cls`` from ``data``, validating every key.

    Args:
        cls: A dataclass whose fields are annotated with supported types
            (float, int, bool, str, Literal, tuples, unions, nested dataclasses).
        data: Mapping of field name to value (e.g. a TOML table).
        source: File the data came from, for messages.
        prefix: Dotted path of ``data`` inside the file (e.g. ``"controller"``).
        base: values (already converted) for the fields ``data`` does not name,
            instead of the class defaults; the result is validated as a whole.

    Raises:
        ConfigError: Unknown key, wrong type, missing required key, or a value
            that ``cls.__post_init__`` rejects.
    """
    src = str(source) if source is not None else None
    pre = f"{prefix}." if prefix else ""
    if not isinstance(data, Mapping):
        raise ConfigError(prefix or "<top>", data, "a table", src)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for name in data:
        if name not in fields:
            valid = ", ".join(sorted(fields))
            raise ConfigError(f"{pre}{name}", data[name], f"one of the keys: {valid}", src)
    kwargs = {}
    for name, f in fields.items():
        if name in data:
            kwargs[name] = _convert(hints[name], data[name], f"{pre}{name}", src)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{pre}{name}", MISSING, _type_name(hints[name]), src)
    try:
        return cls(**{**(base or {}), **kwargs})
    except ConfigError as exc:
        key = exc.key if exc.key.startswith(pre) or not pre else f"{pre}{exc.key}"
        raise ConfigError(key, exc.value, exc.expected, src) from None


def to_mapping(obj: Any, *, minimal: bool = False) -> dict[str, Any]:
    """Inverse of :func:`from_mapping`: a plain dict (JSON/TOML friendly).

    With ``minimal``, only the values that differ from the field defaults
    (``from_mapping`` fills the rest back in, so the round trip is exact).
    """
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if minimal and f.default is not dataclasses.MISSING and v == f.default:
            continue
        if minimal and f.default_factory is not dataclasses.MISSING and v == f.default_factory():
            continue
        if dataclasses.is_dataclass(v):
            v = to_mapping(v, minimal=minimal)
        elif isinstance(v, tuple):
            v = [
                to_mapping(x, minimal=minimal)
                if dataclasses.is_dataclass(x)
                else (list(x) if isinstance(x, tuple) else x)
                for x in v
            ]
        out[f.name] = v
    return out
