"""The schema of a problem file's tables: a key's type, description and check, and the validation of a table
against it (unknown keys with a suggestion, types, checks, required keys), shared by the fly's problem files
(:mod:`flycas.problems`) and the equilibrium problem files (:mod:`flycas.equilibrium_problems`)."""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from .errors import FlycasError

NUMBER = (int, float)
"""The type of a numeric key: an integer or a float (never a boolean)."""


@dataclass(frozen=True)
class Key:
    """One key of the schema: a type, a description, a check returning what was expected (or None)."""

    type: type | tuple
    doc: str
    check: Callable[[Any], str | None] | None = None
    required: bool = False


def type_name(t) -> str:
    """The type ``t`` in words, as an error message says it."""
    names = {str: "a string", int: "an integer", float: "a number", bool: "true or false", list: "a list",
             dict: "a table"}
    if t is NUMBER:
        return "a number"
    if isinstance(t, tuple):
        return " or ".join(names.get(x, str(x)) for x in t)
    return names.get(t, str(t))


def has_type(value, t) -> bool:
    """Whether ``value`` is of type ``t`` (TOML's booleans are not numbers)."""
    if isinstance(value, bool) and t is not bool:
        return False
    return isinstance(value, t)


def validate_table(where: str, section: str, table: Mapping[str, Any], schema: Mapping[str, Key]) -> dict[str, Any]:
    """``table`` checked against ``schema``: the first problem raises FlycasError naming ``where``, the section, the
    key, its value and what was expected; returns the table's keys and values."""
    label = f"[{section}] " if section else ""
    out = {}
    for key, value in table.items():
        if key not in schema:
            close = difflib.get_close_matches(key, list(schema), n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else f"; valid keys: {', '.join(schema)}"
            raise FlycasError(f"{where}: {label}unknown key {key!r}{hint}")
        k = schema[key]
        if not has_type(value, k.type):
            raise FlycasError(f"{where}: {label}{key} = {value!r}: expected {type_name(k.type)} ({k.doc})")
        if k.check is not None:
            problem = k.check(float(value) if k.type is NUMBER else value)
            if problem:
                raise FlycasError(f"{where}: {label}{key} = {value!r}: expected {problem}")
        out[key] = value
    for key, k in schema.items():
        if k.required and key not in out:
            raise FlycasError(f"{where}: {label}missing required key {key!r} ({k.doc})")
    return out
