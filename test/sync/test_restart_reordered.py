"""A stamp restart (a run cut mid-bridge, then a new run from stamp 0, as ``test/ros/test_sync_real_vans.py``
publishes it) with the topics delivered out of order against each other, as a loaded node's executor can take
each topic's reader in bursts: every topic delayed by its own number of messages (up to 3000, about 0.25 s of
the stream, or up to 20 000, 1.7 s), each topic's own order kept. The cut run is refused as a restart and the
next two passes are complete, equal to the in-order ones bit for bit. Beyond about 0.8 s of lag, a topic that
restarted after the first vehicle entered the new run's window used to drop that pass as a second restart (the
live test lost it under load, CI included); and a lagging topic's old samples made rows with the others' new
ones. Now such a topic joins the new run (``channels.Channels._restart``)."""

import random

import numpy as np
import pytest
from support.streams import trimmed_stream
from support.synth import synthetic_pass

from bridge_monitor.sync.passes import PassAssembler


def _streams():
    p, q = synthetic_pass(seed=31), synthetic_pass(seed=32)
    cut = trimmed_stream(p, 20 * 10**9)
    return [x for s in (cut[: len(cut) // 2], trimmed_stream(p, 0), trimmed_stream(q, 10 * 10**9)) for x in s]


def _outcomes(stream):
    wall = [0]
    asm = PassAssembler(4, 20.0, 30.0, frames={"imu": "imu_link"}, wall_clock=lambda: wall[0])
    out = []
    for k, item in enumerate(stream):
        wall[0] = k * 100_000  # 10 000 messages per second of wall time
        out += asm.feed([item])
    return out


@pytest.mark.slow  # about 15 s alone: three passes assembled twice
@pytest.mark.parametrize(("seed", "most"), [(1, 3000), (2, 20000)])
def test_restart_with_topics_reordered_keeps_the_next_passes(seed, most):
    flat = _streams()
    ref = _outcomes(flat)
    assert [o.ok for o in ref] == [False, True, True] and "stamps restarted" in ref[0].reason
    rng = random.Random(seed)
    delay = {t: rng.randint(0, most) for t in sorted({x[1] for x in flat})}
    got = _outcomes([flat[k] for k in sorted(range(len(flat)), key=lambda k: k + delay[flat[k][1]])])
    assert [o.ok for o in got] == [False, True, True] and "stamps restarted" in got[0].reason, got
    for a, b in zip(ref[1:], got[1:], strict=True):
        for x, y in zip(a.pass_data.vehicles, b.pass_data.vehicles, strict=True):
            assert np.array_equal(x.stamps, y.stamps) and np.array_equal(x.specific_force, y.specific_force)
