"""Typed, validated access to one section of a scene mapping.

``_Section(name, doc, source)`` wraps one ``[section]`` table; its getters
(``number``, ``integer``, ``choice``, ``number_list``, ...) return clean
Python values or raise a one-line :class:`runtime.plumbing.errors.SceneError` naming
``<section>.<key>``, the value and the accepted range (a :class:`_Range`).
"""
from __future__ import annotations

import math

from ..model.parts import NON_NEGATIVE, POISSON, POSITIVE, Bound
from ..plumbing.errors import NO_VALUE, SceneError
from .sections import _SECTION_KEYS

#: the scene files' intervals are the physical parts' (one description of a range)
_Range = Bound

_FINITE = _Range()
_POSITIVE, _NON_NEGATIVE, _POISSON = POSITIVE, NON_NEGATIVE, POISSON

_REQUIRED = object()


class _Section:
    """One [section] of the scene with typed, validated getters.

    Every getter returns a clean Python value or raises SceneError with the
    field ``<section>.<key>``.
    """

    def __init__(self, name: str, doc: dict, source: str, joiner: str = "."):
        self.name, self.source, self._joiner = name, source, joiner
        self.present = name in doc
        self.table = doc.get(name, {})

    @classmethod
    def of_table(cls, name: str, table: dict, source: str, joiner: str = ".") -> "_Section":
        """Pseudo-section over ``table`` (e.g. a list's items); fields ``name<joiner>key``."""
        return cls(name, {name: table}, source, joiner)

    def path(self, key: str) -> str:
        return f"{self.name}{self._joiner}{key}"

    def fail(self, key: str, message: str, value=NO_VALUE):
        raise SceneError(message, field=self.path(key), source=self.source, value=value)

    def fail_missing_section(self, hint: str):
        raise SceneError(f"is missing: the section [{self.name}] is required; {hint}",
                         field=self.name, source=self.source)

    def check_keys(self, allowed=None, hint=None) -> None:
        """Report the first key not in ``allowed`` (default: the section's keys)."""
        allowed = tuple(allowed if allowed is not None else _SECTION_KEYS[self.name])
        for key in self.table:
            if key not in allowed:
                extra = hint(key) if hint else _home_hint(key, self.name)
                tail = (f"; known keys: {', '.join(allowed)}" if extra
                        else _suggest(key, allowed, "known keys"))
                self.fail(key, f"is not a known key of [{self.name}]{extra}{tail}")

    def _get(self, key: str, default, missing: str):
        if key in self.table:
            return self.table[key]
        if default is _REQUIRED:
            self.fail(key, f"is missing: {missing}")
        return default

    def number(self, key: str, what: str, allowed: _Range = _FINITE, default=_REQUIRED,
               missing_hint: str = "") -> float:
        """A float (ints accepted, bools not), finite and within ``allowed``."""
        need = f"{what} must be {allowed.text()}"
        hint = f"; {missing_hint}" if missing_hint else ""
        value = self._get(key, default, f"{what} is required ({allowed.text()}){hint}")
        if key not in self.table:
            return value
        return self._check_number(key, value, need, allowed)

    def _check_number(self, key: str, value, need: str, allowed: _Range) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"has the wrong type: expected a number, got {_type_name(value)} "
                      f"({need})", value)
        try:
            x = float(value)
        except OverflowError:           # an integer literal beyond the float range
            self.fail(key, f"is out of range: it exceeds the largest float ({need})", value)
        if not math.isfinite(x):
            self.fail(key, f"is not finite: {need}", x)
        if not allowed.contains(x):
            self.fail(key, f"is out of range: {need}", value)
        return x

    def integer(self, key: str, what: str, lo: int, hi: int, default=_REQUIRED,
                limit_text: str | None = None) -> int:
        """An int in lo..hi (floats such as 3.0 and bools are rejected)."""
        need = f"{what} must be an integer in {lo}..{hi}" + (f" ({limit_text})" if limit_text
                                                             else "")
        value = self._get(key, default, f"{need.replace(' must be ', ' is required: ')}")
        if key not in self.table:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            fix = f"; write {int(value)}, not {value!r}" if (
                isinstance(value, float) and value.is_integer()) else ""
            self.fail(key, f"has the wrong type: expected an integer, got {_type_name(value)} "
                      f"({need}{fix})", value)
        if not lo <= value <= hi:
            self.fail(key, f"is out of range: {need}", value)
        return value

    def string(self, key: str, default=_REQUIRED) -> str:
        value = self._get(key, default, "a string is required")
        if key in self.table and not isinstance(value, str):
            self.fail(key, f"has the wrong type: expected a string, got {_type_name(value)}",
                      value)
        return value

    def boolean(self, key: str, default=_REQUIRED) -> bool:
        value = self._get(key, default, "true or false is required")
        if key in self.table and not isinstance(value, bool):
            self.fail(key, f"has the wrong type: expected true or false, got "
                      f"{_type_name(value)}", value)
        return value

    def choice(self, key: str, options, what: str, default=_REQUIRED) -> str:
        """A string from ``options``, with a did-you-mean suggestion."""
        accepted = " | ".join(f'"{o}"' for o in options)
        value = self._get(key, default, f"{what} is required: one of {accepted}")
        if key not in self.table:
            return value
        if not isinstance(value, str):
            self.fail(key, f"has the wrong type: expected a string, one of {accepted}, got "
                      f"{_type_name(value)}", value)
        if value not in options:
            self.fail(key, f"is not a known {what}" + _suggest(value, options, "one of"), value)
        return value

    def _list(self, key: str, what: str) -> list:
        value = self._get(key, _REQUIRED, f"{what} is required (a list)")
        if not isinstance(value, list):
            self.fail(key, f"has the wrong type: expected a list [...], got "
                      f"{_type_name(value)} ({what})", value)
        return value

    def number_list(self, key: str, what: str, allowed: _Range = _FINITE) -> tuple[float, ...]:
        """A list of finite numbers within ``allowed``; element errors name ``key[i]``."""
        need = f"each of {what} must be {allowed.text()}"
        return tuple(self._check_number(f"{key}[{i}]", v, need, allowed)
                     for i, v in enumerate(self._list(key, what)))

    def string_list(self, key: str) -> list[str]:
        values = self._list(key, "a list of names")
        for i, v in enumerate(values):
            if not isinstance(v, str):
                self.fail(f"{key}[{i}]", f"has the wrong type: expected a string, got "
                          f"{_type_name(v)}", v)
        return values


def _home_hint(key: str, section: str) -> str:
    """' (it belongs in [hub])' when the key is a key of another section."""
    homes = [s for s, keys in _SECTION_KEYS.items() if key in keys and s != section]
    return f" (it belongs in [{homes[0]}])" if homes else ""


def _suggest(word: str, options, label: str) -> str:
    """'; did you mean 'x'?' for the closest option, else '; <label>: a, b, c'."""
    options = [str(o) for o in options]
    lowered = {o.lower(): o for o in options}
    word = str(word)
    import difflib  # only to suggest a name for a misspelt one
    close = difflib.get_close_matches(word.lower(), list(lowered), n=1, cutoff=0.6)
    if word.lower() in lowered:
        close = [word.lower()]
    if close:
        return f"; did you mean '{lowered[close[0]]}'?"
    return f"; {label}: {', '.join(options)}"


def _type_name(value) -> str:
    """English name of a TOML value's type."""
    if isinstance(value, bool):
        return "a boolean"
    names = {int: "an integer", float: "a float", str: "a string", list: "a list",
             dict: "a table"}
    for t, n in names.items():
        if isinstance(value, t):
            return n
    return f"a {type(value).__name__}"


