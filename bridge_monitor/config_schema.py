"""Typed configuration keys shared by the scenario and the estimator configuration.

A :class:`Key` declares one scalar setting: its dotted path, type, default, unit, description,
range and choices. :func:`coerce` checks a value against it and returns the typed value or a
reason (``"must be >= 0 m, got -1"``) that the caller turns into its own one-line error, so
the scenario (``scenario.py``), the estimator configuration (``estimation/config.py``), the
CLI's ``--estimation`` and the ROS nodes' parameters (``ros/estimation_params.py``) share one
schema and one set of checks.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

__all__ = ["Key", "Refused", "coerce", "suggestion"]


class Refused(ValueError):
    """A value the key does not accept; ``str()`` is the reason, without the key."""


def deprecation(old: str, new: str) -> str:
    """The one line said when a former parameter name (a :attr:`Key.old_names` entry) is used."""
    return f"parameter {old} is deprecated: it is now {new} (same meaning and values; the old name will go)"


@dataclass(frozen=True)
class Key:
    """One scalar setting: dotted path, type, default, unit, description, range and choices."""

    path: str
    kind: type  # float, int, bool or str
    default: Any
    unit: str
    doc: str
    low: float | None = None  # exclusive unless low_inclusive
    high: float | None = None  # inclusive unless high_exclusive
    low_inclusive: bool = False
    high_exclusive: bool = False
    allow_inf: bool = False  # +inf means "off" (e.g. an unlimited full scale)
    choices: tuple[str, ...] | Callable[[], tuple[str, ...]] | None = None  # a callable: known at run time
    optional: bool = False  # None (YAML null) is accepted and means "automatic"
    old_names: tuple[str, ...] = ()  # former ROS parameter names, still accepted with a deprecation line
    none_as: Any = None  # the ROS parameter value that stands for None (parameters cannot be null)
    null_means: str = "auto"  # what None means, in words, for docs and --help

    @property
    def name(self) -> str:
        return self.path.rpartition(".")[2]

    @property
    def param_name(self) -> str:
        """The ROS parameter name: the path, as the CLI's ``--estimation`` spells it (one name per setting); a
        method's setting ``robust.smoothing`` is a namespaced parameter (a nested map in a parameters file)."""
        return self.path

    def choice_list(self) -> tuple[str, ...] | None:
        return self.choices() if callable(self.choices) else self.choices

    def range_text(self) -> str:
        """The accepted values in words, for docs and --help: ``(0, 1]``, ``one of a, b``, ``true or false``."""
        if self.kind is bool:
            return "true or false"
        if self.kind is str:
            return "one of " + ", ".join(self.choice_list() or ())
        if self.low is None and self.high is None:
            return "any"
        left = "[" if self.low_inclusive else "("
        right = ")" if self.high_exclusive or self.high is None else "]"
        low = "-inf" if self.low is None else f"{self.low:g}"
        high = "inf" if self.high is None else f"{self.high:g}"
        text = f"{left}{low}, {high}{right}"
        return text + (f", null: {self.null_means}" if self.optional else "")


def _number(key: Key, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise Refused(f"expected a number ({key.unit}), got {value!r}")
    if key.kind is int:
        if isinstance(value, float) and not value.is_integer():
            raise Refused(f"expected a whole number, got {value!r}")
        return int(value)
    value = float(value)
    if not (math.isfinite(value) or (key.allow_inf and value == math.inf)):
        raise Refused(f"expected {'a finite number or .inf' if key.allow_inf else 'a finite number'}, got {value!r}")
    return value


def _check_range(key: Key, value) -> None:
    unit = "" if key.unit == "-" else f" {key.unit}"
    if key.low is not None and (value < key.low or (value == key.low and not key.low_inclusive)):
        op = ">=" if key.low_inclusive else ">"
        raise Refused(f"must be {op} {key.low:g}{unit}, got {value!r}")
    if key.high is not None and (value > key.high or (value == key.high and key.high_exclusive)):
        op = "<" if key.high_exclusive else "<="
        raise Refused(f"must be {op} {key.high:g}{unit}, got {value!r}")


def coerce(key: Key, value):
    """The value typed as ``key.kind`` (ints accepted for floats, nothing else) and checked; Refused otherwise."""
    if value is None and key.optional:
        return None
    if key.kind is bool:
        if not isinstance(value, bool):
            raise Refused(f"expected true or false, got {value!r}")
        return value
    if key.kind is str:
        choices = key.choice_list()
        if not isinstance(value, str) or (choices is not None and value not in choices):
            raise Refused(f"must be one of {', '.join(choices or ())}, got {value!r}")
        return value
    value = _number(key, value)
    _check_range(key, value)
    return value


def typed_inf(key: Key | None, value):
    """``inf``/``+inf`` typed on a command line (``--set``, ``--estimation``) as the float it means for a float
    key (YAML 1.2 reads only ``.inf``); any other value unchanged."""
    if key is not None and key.kind is float and value in ("inf", "+inf"):
        return math.inf
    return value


def suggestion(name: str, known: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for a close known name, else an empty string."""
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
