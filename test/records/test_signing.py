"""Signed assessment records (bridge_monitor/records/signing.py): round trips, tampering, keys, the store's refusal."""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import json
import os

import pytest
from support.history import to_version_1
from support.keys import OTHER, SECRET, key_file

from bridge_monitor.errors import InputError
from bridge_monitor.history import History, HistoryReader, HistoryWriter
from bridge_monitor.msgs import record_message
from bridge_monitor.records import signing
from bridge_monitor.records.record import AssessmentRecord, build_record, crossing


@pytest.fixture(scope="module")
def record(passes):
    pd, a = passes("intact")
    return build_record(a, crossing(pd, "b1"))


@pytest.fixture(scope="module")
def key():
    return signing.Key.from_secret(SECRET)


def test_canonical_bytes_are_sorted_compact_json_without_the_signature(record, key):
    signed = signing.sign(record, key)
    text = signing.canonical_bytes(signed).decode("ascii")
    d = json.loads(text)
    assert list(d) == sorted(d) and "signature" not in d and d["key_id"] == key.key_id
    assert ", " not in text and ": " not in text
    assert d == {k: v for k, v in json.loads(json.dumps(signed.to_dict())).items() if k != "signature"}
    # independent: HMAC-SHA256 of those bytes with the key, computed here with the standard library
    assert signed.signature == hmac.new(SECRET, text.encode(), hashlib.sha256).hexdigest()
    assert key.key_id == hashlib.sha256(SECRET).hexdigest()[:16]


def test_signed_record_round_trips_message_json_and_store_and_verifies(record, key, tmp_path):
    signed = signing.sign(record, key)
    ring = signing.Keyring([key])
    via_msg = record_message.from_cdr(record_message.to_cdr(signed))
    via_json = AssessmentRecord.from_dict(json.loads(json.dumps(signed.to_dict())))
    with HistoryWriter(tmp_path / "h.sqlite", ring) as w:
        assert w.append(signed)
    with HistoryReader(tmp_path / "h.sqlite") as db:
        (stored,) = db.records()
    for r in (signed, via_msg, via_json, stored):
        assert r == signed
        v = ring.verify(r)
        assert (v.status, v.text) == ("signed", f"signed ({key.key_id})")


def _flip_bit(value):
    """The same value with one bit changed (the lowest mantissa bit of a float, the last bit of a string)."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value ^ 1
    if isinstance(value, float):
        import struct

        return struct.unpack("<d", (struct.unpack("<Q", struct.pack("<d", value))[0] ^ 1).to_bytes(8, "little"))[0]
    if isinstance(value, str):
        return value[:-1] + chr(ord(value[-1]) ^ 1) if value else "0"  # an empty run id given one
    if isinstance(value, tuple):
        return (_flip_bit(value[0]), *value[1:])
    raise TypeError(value)


FIELDS = [f.name for f in dataclasses.fields(AssessmentRecord) if f.name not in ("signature", "reason", "baseline_id",
                                                                                  "valid", "state")]


@pytest.mark.parametrize("name", FIELDS)
def test_a_one_bit_change_of_any_field_is_reported_forged(record, key, name):
    signed = signing.sign(record, key)
    changed = dataclasses.replace(signed, **{name: _flip_bit(getattr(signed, name))})
    assert changed != signed
    v = signing.Keyring([key]).verify(changed)
    assert v.status == ("unknown_key" if name == "key_id" else "forged") and not v.genuine
    assert v.text.startswith("FORGED")


def test_state_and_reason_changes_are_forged_too(record, key):
    signed = signing.sign(record, key)
    ring = signing.Keyring([key])
    assert ring.verify(dataclasses.replace(signed, state="deviates")).status == "forged"
    assert ring.verify(dataclasses.replace(signed, baseline_id="0" * 16)).status == "forged"
    assert ring.verify(dataclasses.replace(signed, signature=_flip_bit(signed.signature))).status == "forged"
    assert ring.verify(dataclasses.replace(signed, signature="é" * 64)).status == "forged"  # not hex, not ASCII


def test_wrong_key_missing_signature_and_no_verifier_are_each_named(record, key):
    signed = signing.sign(record, key)
    other = signing.Key.from_secret(OTHER)
    v = signing.Keyring([other]).verify(signed)
    assert (v.status, v.text) == ("unknown_key", f"FORGED (unknown key {key.key_id})")
    # a forger who claims our key id but signs with another key
    claimed = dataclasses.replace(signing.sign(record, other), key_id=key.key_id)
    assert signing.Keyring([key]).verify(claimed).status == "forged"
    assert signing.Keyring([key]).verify(record).text == "unsigned"
    assert signing.Keyring([key]).verify(dataclasses.replace(signed, signature=None)).status == "forged"
    assert signing.Keyring().verify(signed).text == f"signed ({key.key_id}), not verified: no key"
    assert signing.Keyring([other, key]).verify(signed).genuine  # several keys, chosen by key id
    assert signing.sign(record, None) is record  # no key: unsigned, unchanged


def test_key_files_are_checked(tmp_path):
    assert signing.load_key(key_file(tmp_path / "k")).secret == SECRET  # the trailing newline is not the key
    with pytest.raises(InputError, match=r"^cannot read signing key .*: readable or writable by group or others "
                                         r"\(mode 0640\); chmod 600 it$"):
        signing.load_key(key_file(tmp_path / "open", mode=0o640))
    with pytest.raises(InputError, match="no such file"):
        signing.load_key(tmp_path / "missing")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo, 0o600)
    with pytest.raises(InputError, match="not a regular file"):
        signing.load_key(fifo)  # refused without blocking on the FIFO
    with pytest.raises(InputError, match="shorter than 16 bytes"):
        signing.load_key(key_file(tmp_path / "short", b"abc"))
    with pytest.raises(InputError, match="larger than 4096 bytes"):
        signing.load_key(key_file(tmp_path / "big", b"x" * 5000))
    assert repr(SECRET)[2:-1] not in repr(signing.load_key(tmp_path / "k"))


def test_store_with_a_key_refuses_unsigned_and_forged_records(record, key, tmp_path):
    ring = signing.Keyring([key])
    signed = signing.sign(record, key)
    forged = dataclasses.replace(signed, mac_mean=0.5, state="deviates")
    with History(tmp_path / "h.sqlite", keyring=ring) as h:
        for bad, why in ((record, "unsigned"), (forged, "FORGED")):
            with pytest.raises(InputError, match=f"pass {record.sequence} refused: {why}"):
                h.keep(bad)
        h.keep(signed)
    with HistoryReader(tmp_path / "h.sqlite") as db:
        assert db.records() == [signed]


def test_version_1_database_is_read_and_upgraded(record, key, tmp_path):
    path = tmp_path / "v1.sqlite"
    with HistoryWriter(path) as w:
        w.append(record)
    to_version_1(path)  # make it what a version 1 writer left: no signature, run id, f1 or speed columns
    old = dataclasses.replace(record, f1_hz=None, speed_mps=None, band_share=None)  # a version-1 record has none
    with HistoryReader(path) as db:
        assert db.records() == [old]
    later = signing.sign(dataclasses.replace(record, sequence=record.sequence + 1), key)
    with HistoryWriter(path) as w:
        assert w.append(later)
    with HistoryReader(path) as db:
        assert db.records() == [old, later]
