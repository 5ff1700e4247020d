"""HMAC-SHA256 signatures of assessment records and alarm states (core, no rclpy; docs/security.md).

A record is signed over its canonical bytes: the record's dict form (``AssessmentRecord.to_dict``)
without the ``signature`` field (``key_id`` is signed with the rest) and without ``f1_hz``, ``speed_mps`` and
``band_share`` when they are null (records signed before those fields existed lack them: their signatures cover the same
bytes as before, and a value given or removed changes the bytes), with integers as integers and
every other number as a float, written as JSON with sorted keys, no whitespace (separators ``,``
and ``:``), ASCII only (other characters as ``\\uXXXX``) and floats in Python's ``repr`` (the
shortest text that reads back as the same float64). Those bytes are the same for a record built by
the estimator, decoded from its message, read from a bag, printed by ``assess --json`` or stored in
the history, because each of them carries every field exactly.

A key is the content of a key file without surrounding whitespace (at least 16 bytes); its id is the
first 8 bytes of the key's SHA-256 in hex. The key file must be a regular file of at most 4 KiB that
only its owner may read (``safe_input.read_private_bytes``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import json
from dataclasses import dataclass, field

from bridge_monitor import safe_input
from bridge_monitor.errors import InputError

KEY_MIN_BYTES = 16
KEY_MAX_BYTES = 4096
#: Record fields that hold integers; every other number is a float in the canonical bytes.
_INT_FIELDS = ("sequence", "entry_ns", "exit_ns", "stamp_ns")
_FLOAT_FIELDS = ("threshold", "mac_mean")
_FLOAT_LIST_FIELDS = ("mac", "positions_m")
#: Fields added after records were first signed: left out of the canonical bytes when null.
_LATER_FIELDS = ("f1_hz", "speed_mps", "band_share")

SIGNED, UNSIGNED, FORGED, UNKNOWN_KEY, UNVERIFIED = "signed", "unsigned", "forged", "unknown_key", "unverified"


@dataclass(frozen=True)
class Key:
    """A signing key and its id (the secret is never shown in a repr)."""

    key_id: str
    secret: bytes = field(repr=False)

    @classmethod
    def from_secret(cls, secret: bytes) -> Key:
        return cls(hashlib.sha256(secret).hexdigest()[:16], secret)


def load_key(path, what: str = "signing key") -> Key:
    """The key in the file at ``path``; InputError (one line, never the key) when it cannot be used."""
    secret = safe_input.read_private_bytes(path, what, KEY_MAX_BYTES).strip()
    if len(secret) < KEY_MIN_BYTES:
        raise InputError(f"cannot read {what} {path}: shorter than {KEY_MIN_BYTES} bytes "
                         f"(e.g. 'openssl rand -hex 32 > {path}')")
    return Key.from_secret(secret)


def _canonical_dict(record) -> dict:
    d = record.to_dict()
    d.pop("signature", None)
    for k in _INT_FIELDS:
        d[k] = int(d[k])
    for k in _FLOAT_FIELDS:
        d[k] = None if d[k] is None else float(d[k])
    for k in _FLOAT_LIST_FIELDS:
        d[k] = [float(x) for x in d[k]]
    d["mode_shapes"] = [[float(x) for x in s] for s in d["mode_shapes"]]
    for k in _LATER_FIELDS:
        if d[k] is None:
            del d[k]
        else:
            d[k] = float(d[k])
    return d


def canonical_bytes(record) -> bytes:
    """The bytes a record's signature covers (see the module docstring)."""
    text = json.dumps(_canonical_dict(record), sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False)
    return text.encode("ascii")


def mac_of(secret: bytes, data: bytes) -> str:
    """HMAC-SHA256 of ``data`` in hex: the signature of a record's (or an alarm's) canonical bytes."""
    return hmac.new(secret, data, hashlib.sha256).hexdigest()


def sign(record, key: Key | None):
    """The record with ``key_id`` and ``signature`` set (unchanged when ``key`` is None: unsigned)."""
    if key is None:
        return record
    keyed = dataclasses.replace(record, key_id=key.key_id, signature=None)
    return dataclasses.replace(keyed, signature=mac_of(key.secret, canonical_bytes(keyed)))


@dataclass(frozen=True)
class Verification:
    """What a verifier found: ``status`` is one of signed, unsigned, forged, unknown_key (a key id the
    verifier has no key for) and unverified (signed, but the verifier has no keys at all)."""

    status: str
    key_id: str | None = None

    @property
    def genuine(self) -> bool:
        return self.status == SIGNED

    @property
    def text(self) -> str:
        """One line for people: 'signed (id)', 'unsigned' or 'FORGED (...)'."""
        kid = (self.key_id or "")[:32]
        return {SIGNED: f"signed ({kid})", UNSIGNED: "unsigned",
                FORGED: f"FORGED (signature does not match key {kid})" if kid else "FORGED (no key id)",
                UNKNOWN_KEY: f"FORGED (unknown key {kid})",
                UNVERIFIED: f"signed ({kid}), not verified: no key"}[self.status]

    def to_dict(self) -> dict:
        return {"status": self.status, "key_id": self.key_id, "text": self.text}


class Keyring:
    """The keys a verifier accepts, by key id (several: a key being rotated out and its successor)."""

    def __init__(self, keys=()):
        self.keys = {k.key_id: k for k in keys}

    @classmethod
    def load(cls, paths) -> Keyring:
        return cls(load_key(p, "verify key") for p in paths)

    def __bool__(self) -> bool:
        return bool(self.keys)

    def verify(self, record) -> Verification:
        """A record's signature (``key_id``, ``signature``) over its canonical bytes."""
        return self.verify_bytes(lambda: canonical_bytes(record), record.key_id, record.signature)

    def verify_bytes(self, data, key_id: str | None, signature: str | None) -> Verification:
        """A signature over the bytes ``data()`` gives (called only when there is a signature to check)."""
        if signature is None and key_id is None:
            return Verification(UNSIGNED)
        if signature is None or key_id is None:
            return Verification(FORGED, key_id)
        if not self.keys:
            return Verification(UNVERIFIED, key_id)
        key = self.keys.get(key_id)
        if key is None:
            return Verification(UNKNOWN_KEY, key_id)
        # as bytes: compare_digest refuses str with non-ASCII characters, which a peer may send
        ok = hmac.compare_digest(mac_of(key.secret, data()).encode(), signature.encode("utf-8", "replace"))
        return Verification(SIGNED if ok else FORGED, key_id)


def admitted(verification: Verification, keyring: Keyring) -> bool:
    """Whether a record counts as a result: genuine, or anything when the verifier has no keys
    (unsigned operation, the default)."""
    return verification.genuine or (not keyring and verification.status in (UNSIGNED, UNVERIFIED))
