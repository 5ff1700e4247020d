"""Work shared between computations of one task: a content-keyed memo, active only inside ``sharing()``.

Study cases that simulate the same pass and differ only in the estimation method repeat work whose
result depends on its inputs alone (the simulation, the position fit of each vehicle's tire counts).
The study runner runs such cases as one task inside ``sharing()``; there a function that calls
``recall(key, compute)`` computes once per distinct key and hands out copies afterwards. Outside
``sharing()`` (the nodes, ``assess``, a case run alone) ``recall`` just calls ``compute``: nothing is
kept, so a long-running process does not grow. The key must name everything the result depends on
(``digest`` of the inputs); a hit returns a deep copy, so a caller that modifies its result cannot
change another's.
"""

from __future__ import annotations

import copy
import hashlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")


@dataclass
class Counts:
    """Calls of ``recall`` inside ``sharing()``: computed (``misses``) and answered from the memo (``hits``)."""

    hits: int = 0
    misses: int = 0


_store: dict[str, Any] | None = None  # None: not sharing
_counts = Counts()


@contextmanager
def sharing() -> Iterator[Counts]:
    """Keep ``recall``'s results until the outermost ``sharing()`` ends; yields its counts.

    A nested block shares the outer block's memo and counts.
    """
    global _store, _counts
    if _store is not None:
        yield _counts
        return
    _store, _counts = {}, Counts()
    try:
        yield _counts
    finally:
        _store = None


def digest(*parts: Any) -> str:
    """A SHA-256 hex key of ``parts``: arrays by dtype, shape and bytes; slices by their bounds; other values
    by ``repr`` (numbers, strings, None, and tuples or lists of these)."""
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, np.ndarray):
            a = np.ascontiguousarray(p)
            h.update(f"array {a.dtype.str} {a.shape}|".encode())
            h.update(a.tobytes())
        elif isinstance(p, slice):
            h.update(f"slice {p.start!r} {p.stop!r} {p.step!r}|".encode())
        else:
            h.update(f"{type(p).__name__} {p!r}|".encode())
    return h.hexdigest()


def recall(key: str, compute: Callable[[], T]) -> T:
    """``compute()``, or inside ``sharing()`` a copy of the result kept under ``key`` by an earlier call.

    Parameters
    ----------
    key : str
        Names everything the result depends on (``digest``), including what is computed.
    compute : callable
        Returns the result; an exception is not kept (the next call computes again).

    Returns
    -------
    A deep copy of the kept result when sharing (the first call keeps its own copy), else ``compute()``.
    """
    if _store is None:
        return compute()
    if key in _store:
        _counts.hits += 1
        return copy.deepcopy(_store[key])
    _counts.misses += 1
    value = compute()
    _store[key] = copy.deepcopy(value)
    return value
