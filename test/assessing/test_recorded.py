"""A bag's recorded records against the recomputed ones (bridge_monitor/assessing/recorded.py), without a bag."""

from __future__ import annotations

import dataclasses

from support.keys import SECRET

from bridge_monitor.assessing.recorded import Recorded, check, problems
from bridge_monitor.records import signing
from bridge_monitor.records.record import build_record, crossing

KEY = signing.Key.from_secret(SECRET)


def _found(*records) -> Recorded:
    found = Recorded(topics=1)
    for r in records:
        found.records.setdefault((r.entry_ns, r.exit_ns), []).append(r)
    return found


def test_each_outcome_is_named(passes):
    pd, a = passes("intact")
    mine = build_record(a, crossing(pd))
    live = signing.sign(dataclasses.replace(mine, sequence=7, baseline="/elsewhere/sine"), KEY)  # not compared
    ring = signing.Keyring([KEY])
    assert check(mine, Recorded(), ring) is None  # the bag has no records: nothing to say
    assert check(mine, _found(), ring)["status"] == "none"
    ok = check(mine, _found(live), ring)
    assert (ok["status"], ok["differs"]) == ("equal", []) and ok["text"].endswith("equal to the recomputed one")
    other = signing.sign(dataclasses.replace(live, threshold=0.9, key_id=None, signature=None), KEY)
    diff = check(mine, _found(other), ring)
    assert (diff["status"], diff["differs"]) == ("different", ["threshold"])
    forged = dataclasses.replace(live, mac_mean=0.5)
    bad = check(mine, _found(forged), ring)
    assert bad["status"] == "not genuine" and bad["verification"]["status"] == "forged"
    assert check(mine, _found(forged, live), ring)["status"] == "equal"  # the genuine one speaks for the crossing
    assert len(problems([ok, diff, bad, None])) == 2


def test_f1_speed_and_share_are_compared_when_the_recording_has_them(passes):
    pd, a = passes("intact")
    mine = dataclasses.replace(build_record(a, crossing(pd)), f1_hz=3.25, speed_mps=10.0, band_share=0.2)
    ring = signing.Keyring([KEY])
    for k in ("f1_hz", "speed_mps", "band_share"):
        moved = signing.sign(dataclasses.replace(mine, **{k: getattr(mine, k) + 0.01}), KEY)
        assert check(mine, _found(moved), ring)["differs"] == [k]
        older = signing.sign(dataclasses.replace(mine, **{k: None}), KEY)  # an estimator before it was recorded
        assert check(mine, _found(older), ring)["status"] == "equal"
