"""Strict reading of a vehicle preset's TOML tables: every key is known, of its type, and present unless it
has a default; anything else is a `PresetError` naming the file and the key.

`Table.value(key, parse)` reads one key (parse: one of the parsers below, which raise TypeError or
ValueError saying what they expected), `Table.table(key)` a sub-table, `Table.dataclass(cls)` a frozen
dataclass whose field annotations are the schema, and `Table.done()` refuses the keys nobody read.
"""

import dataclasses
import math
import types
import typing
from pathlib import Path

import numpy as np

REQUIRED = object()  # Table.value's default: the key must be given


class PresetError(ValueError):
    """A vehicle preset that cannot be used; the message names the file and the key to blame, if one is."""


def _kind(value) -> str:
    names = {bool: "a boolean", str: "a string", list: "a list", dict: "a table"}
    return names.get(type(value), type(value).__name__)


def number(value) -> float:
    """A finite number (an integer is taken as a float)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"must be a number, not {_kind(value)}")
    if not math.isfinite(value):
        raise ValueError(f"must be finite, not {value}")
    return float(value)


def integer(value) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"must be an integer, not {_kind(value)}")
    return value


def boolean(value) -> bool:
    if not isinstance(value, bool):
        raise TypeError(f"must be true or false, not {_kind(value)}")
    return value


def string(value) -> str:
    if not isinstance(value, str):
        raise TypeError(f"must be a string, not {_kind(value)}")
    return value


def choice(*options: str):
    """A parser of one of the strings `options`."""

    def parse(value) -> str:
        if string(value) not in options:
            raise ValueError(f"must be one of {', '.join(map(repr, options))}, not {value!r}")
        return value

    return parse


def numbers(length: int | None = None):
    """A parser of a list of `length` finite numbers (any length ≥ 1 when None) into a float ndarray."""

    def parse(value) -> np.ndarray:
        if not isinstance(value, list):
            raise TypeError(f"must be a list of numbers, not {_kind(value)}")
        if (length is not None and len(value) != length) or not value:
            raise ValueError(f"must have {length or 'some'} numbers, not {len(value)}")
        try:
            return np.array([number(v) for v in value])
        except (TypeError, ValueError) as error:
            raise type(error)(f"element: {error}") from None

    return parse


def rows(width: int, count: int | None = None):
    """A parser of a list of `count` lists of `width` numbers (any count ≥ 1 when None) into a 2-D ndarray."""

    def parse(value) -> np.ndarray:
        if not isinstance(value, list) or (count is not None and len(value) != count) or not value:
            raise ValueError(f"must be a list of {count or 'some'} rows of {width} numbers")
        return np.array([numbers(width)(row) for row in value])

    return parse


def strings(value) -> tuple[str, ...]:
    if not isinstance(value, list) or not value:
        raise TypeError(f"must be a list of strings, not {_kind(value)}")
    return tuple(string(v) for v in value)


def _parser(annotation):
    """The parser of a dataclass field's annotation: float, int, bool, str, Literal[...], tuple[float, ...],
    tuple[float, float, float] (a fixed length), X | None (the key may be absent)."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        (inner,) = [a for a in args if a is not type(None)]
        return _parser(inner)
    if origin is typing.Literal:
        return choice(*args)
    if origin is tuple:
        length = None if args[-1] is Ellipsis else len(args)
        return lambda value: tuple(numbers(length)(value).tolist())
    return {float: number, int: integer, bool: boolean, str: string}[annotation]


class Table:
    """One table of the preset at `path`; `name` is its header ("" for the top level)."""

    def __init__(self, data: dict, path: Path, name: str = ""):
        self.data, self.path, self.name = data, path, name
        self._known: set[str] = set()  # the keys asked for

    def _where(self, key: str) -> str:
        return f"{key!r} in [{self.name}]" if self.name else repr(key)

    def error(self, key: str, problem: str) -> PresetError:
        return PresetError(f"vehicle {self.path}: {self._where(key)} {problem}")

    def value(self, key: str, parse, default=REQUIRED):
        self._known.add(key)
        if key not in self.data:
            if default is REQUIRED:
                raise PresetError(f"vehicle {self.path}: missing {self._where(key)}")
            return default
        try:
            return parse(self.data[key])
        except (TypeError, ValueError) as error:
            raise self.error(key, str(error)) from None

    def table(self, key: str, required: bool = True) -> "Table | None":
        """The sub-table `key` (None when absent and not required)."""
        if key not in self.data and not required:
            self._known.add(key)
            return None
        value = self.value(key, lambda v: v if isinstance(v, dict) else _not_a_table(v))
        return Table(value, self.path, f"{self.name}.{key}" if self.name else key)

    def dataclass(self, cls):
        """An instance of the dataclass `cls` from this table: a key per field, of the field's annotated type;
        a field with a default may be absent."""
        hints = typing.get_type_hints(cls)
        values = {}
        self._known |= {field.name for field in dataclasses.fields(cls)}
        for field in dataclasses.fields(cls):
            required = field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING
            if field.name in self.data or required:
                values[field.name] = self.value(field.name, _parser(hints[field.name]))
        self.done()
        try:
            return cls(**values)
        except (TypeError, ValueError) as error:  # the dataclass's own checks of its values
            raise PresetError(f"vehicle {self.path}: [{self.name}] {error}") from None

    def done(self) -> None:
        """Refuse the keys nobody read."""
        unknown = sorted(set(self.data) - self._known)
        if unknown:
            known = ", ".join(sorted(self._known))
            raise PresetError(f"vehicle {self.path}: unknown {self._where(unknown[0])} (known: {known})")


def _not_a_table(value):
    raise TypeError(f"must be a table, not {_kind(value)}")
