"""The content-keyed memo: off outside sharing(), one computation per key inside, copies handed out."""

from __future__ import annotations

import numpy as np
import pytest

from bridge_monitor import memo


def _counter():
    calls = []

    def compute():
        calls.append(1)
        return {"x": np.arange(3.0), "how": "lsq"}

    return calls, compute


def test_outside_sharing_every_call_computes_and_nothing_is_kept():
    calls, compute = _counter()
    memo.recall("k", compute)
    memo.recall("k", compute)
    assert len(calls) == 2
    with memo.sharing() as counts:  # nothing was kept from before the block
        memo.recall("k", compute)
    assert len(calls) == 3 and (counts.hits, counts.misses) == (0, 1)


def test_inside_sharing_a_key_is_computed_once_and_each_caller_gets_its_own_copy():
    calls, compute = _counter()
    with memo.sharing() as counts:
        first = memo.recall("k", compute)
        first["x"][0] = 99.0  # the first caller modifies its result ...
        second = memo.recall("k", compute)
        second["x"][1] = -1.0  # ... and so does the second
        third = memo.recall("k", compute)
        other = memo.recall("other", compute)
    assert len(calls) == 2 and (counts.hits, counts.misses) == (2, 2)
    np.testing.assert_array_equal(third["x"], [0.0, 1.0, 2.0])  # neither change reached the kept value
    assert other is not third
    with memo.sharing():  # a new block starts empty
        memo.recall("k", compute)
    assert len(calls) == 3


def test_a_nested_block_shares_the_outer_memo_and_an_exception_is_not_kept():
    calls, compute = _counter()

    def fails():
        raise ValueError("infeasible")

    with memo.sharing() as outer:
        with memo.sharing() as inner:
            memo.recall("k", compute)
        memo.recall("k", compute)  # kept after the inner block ended
        for _ in range(2):
            with pytest.raises(ValueError):
                memo.recall("bad", fails)
    assert inner is outer and len(calls) == 1 and (outer.hits, outer.misses) == (1, 3)


def test_digest_tells_arrays_apart_by_dtype_shape_and_content_and_slices_by_bounds():
    a = np.arange(4.0)
    keys = {memo.digest(a), memo.digest(a.reshape(2, 2)), memo.digest(a.astype(np.float32)),
            memo.digest(a + 1e-15 * (a == 3)), memo.digest(list(a)), memo.digest(slice(0, 4)),
            memo.digest(slice(0, 3)), memo.digest(a[:2], a[2:]), memo.digest(a[:3], a[3:])}
    assert len(keys) == 9
    assert memo.digest(a, slice(1, 2), 0.5, None) == memo.digest(a.copy(), slice(1, 2), 0.5, None)
    assert memo.digest(a[::2]) == memo.digest(np.array([0.0, 2.0]))  # a view by its values
