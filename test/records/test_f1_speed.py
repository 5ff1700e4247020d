"""A record's f1 [Hz] and convoy speed [m/s]: where they come from, their signature, their message, and records
written and signed by the code before them (test/history/fixtures, made by commit 26f2347's code)."""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import json
from pathlib import Path

import pytest
from support.keys import SECRET

from bridge_monitor.errors import InputError
from bridge_monitor.msgs import record_message
from bridge_monitor.records import signing
from bridge_monitor.records.record import AssessmentRecord, build_record, crossing

FIXTURES = Path(__file__).resolve().parents[1] / "history" / "fixtures"
KEY = signing.Key.from_secret(SECRET)
RING = signing.Keyring([KEY])


@pytest.fixture(scope="module")
def judged(passes):
    pd, a = passes("intact")
    return pd, a, signing.sign(build_record(a, crossing(pd, "b1")), KEY)


def _old(name: str) -> dict:
    return json.loads((FIXTURES / name).read_text())


def test_a_record_carries_the_pass_f1_and_the_convoy_speed(judged):
    pd, a, rec = judged
    assert rec.f1_hz == a.frequencies_hz[0] and rec.f1_hz > 0
    # the intact scenario drives the convoy at convoy.speed = 10 m/s; the tire counters measure it to ~1 %
    assert rec.speed_mps == pytest.approx(10.0, rel=0.01)
    # the speed is each vehicle's distance over time between its first and last sample on the bridge, averaged
    v = pd.vehicles[0]
    on = [k for k, d in enumerate(v.distance) if pd.bridge_start <= d <= pd.bridge_end]
    first = (v.distance[on[-1]] - v.distance[on[0]]) / (v.stamps[on[-1]] - v.stamps[on[0]])
    assert rec.speed_mps == pytest.approx(first, rel=1e-3)  # the vehicles drive one speed


def test_an_invalid_pass_has_no_f1_but_keeps_its_speed(judged):
    pd, a, _ = judged
    bad = dataclasses.replace(a, valid=False, reason="vehicle_2: gap")
    rec = build_record(bad, crossing(pd))
    assert rec.f1_hz is None and rec.speed_mps == pytest.approx(10.0, rel=0.01)


def test_f1_and_speed_are_signed(judged):
    _, _, rec = judged
    assert RING.verify(rec).genuine
    d = json.loads(signing.canonical_bytes(rec))
    assert d["f1_hz"] == rec.f1_hz and d["speed_mps"] == rec.speed_mps
    for changed in (dataclasses.replace(rec, f1_hz=rec.f1_hz + 0.01), dataclasses.replace(rec, f1_hz=None),
                    dataclasses.replace(rec, speed_mps=rec.speed_mps * 1.1), dataclasses.replace(rec, speed_mps=None)):
        assert RING.verify(changed).status == signing.FORGED


@pytest.mark.parametrize("name", ["record_signed.json", "record_invalid_signed.json"])
def test_records_signed_before_f1_and_speed_load_and_verify_unchanged(name):
    doc = _old(name)
    assert "f1_hz" not in doc and "speed_mps" not in doc
    old = AssessmentRecord.from_dict(doc)
    assert old.f1_hz is None and old.speed_mps is None and RING.verify(old).genuine
    # the bytes signed are the file's fields without the signature, sorted and compact (independent of the code)
    fields = {k: v for k, v in doc.items() if k != "signature"}
    text = json.dumps(fields, sort_keys=True, separators=(",", ":"), ensure_ascii=True).encode()
    assert signing.canonical_bytes(old) == text
    assert hmac.new(SECRET, text, hashlib.sha256).hexdigest() == doc["signature"]
    # given an f1 or a speed it never had, it no longer verifies
    assert RING.verify(dataclasses.replace(old, speed_mps=10.0)).status == signing.FORGED
    assert RING.verify(dataclasses.replace(old, f1_hz=4.0)).status == signing.FORGED


def test_a_message_sent_before_f1_and_speed_decodes_and_verifies():
    old = record_message.from_cdr((FIXTURES / "record_signed.cdr").read_bytes())
    assert old == AssessmentRecord.from_dict(_old("record_signed.json"))
    assert old.f1_hz is None and old.speed_mps is None and RING.verify(old).genuine
    names = record_message.TYPESTORE.deserialize_cdr((FIXTURES / "record_signed.cdr").read_bytes(),
                                                     record_message.TYPE).name
    assert not {"f1_hz", "speed_mps"} & set(names)


def test_the_message_carries_f1_and_speed_exactly(judged):
    _, _, rec = judged
    msg = record_message.to_message(rec)
    got = dict(zip(msg.name, msg.position, strict=True))
    assert got["f1_hz"] == rec.f1_hz and got["speed_mps"] == rec.speed_mps
    back = record_message.from_cdr(record_message.to_cdr(rec))
    assert back == rec and RING.verify(back).genuine
    none = dataclasses.replace(rec, f1_hz=None, speed_mps=None, key_id=None, signature=None)
    assert not {"f1_hz", "speed_mps"} & set(record_message.to_message(none).name)  # as an older message
    assert record_message.from_cdr(record_message.to_cdr(none)) == none


@pytest.mark.parametrize("key, value, problem", [
    ("f1_hz", "4.0", "must hold finite numbers"), ("f1_hz", 0.0, "must be a number > 0 or null"),
    ("f1_hz", -3.9, "must be a number > 0 or null"), ("speed_mps", True, "must hold finite numbers"),
    ("speed_mps", float("nan"), "must hold finite numbers")])
def test_a_bad_f1_or_speed_is_one_line_naming_the_field(judged, key, value, problem):
    d = judged[2].to_dict() | {key: value}
    with pytest.raises(InputError, match=f"field '{key}' {problem}") as e:
        AssessmentRecord.from_dict(d)
    assert "\n" not in str(e.value)
