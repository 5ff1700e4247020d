"""Property-based tests (hypothesis) of the targets added last: the robust method's stages, sqlite3 bags, history
database files and the dashboard's WebSocket events. Mutated seeds and random bytes give a result or a one-line
BridgeMonitorError (``fuzz.targets.check`` raises on anything else), and no wrong verdict: an accepted pass's
state follows from its MAC and threshold, a damaged sqlite3 bag of an unfinished crossing yields no pass, a
history file read back holds only records that pass the record's own checks."""

import math
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from fuzz.targets import CORPUS, check  # noqa: E402

#: Examples per target: each robust run that decodes costs about 1 s, the others milliseconds.
EXAMPLES = {"robust": 12, "sqlite_bag": 30, "history": 40, "dashboard": 60}


def _input(data, target: str) -> bytes:
    seeds = sorted((CORPUS / target).glob("seed-*"))
    if data.draw(st.booleans()):
        return data.draw(st.binary(max_size=2048))
    seed = data.draw(st.sampled_from(seeds)).read_bytes()
    b = bytearray(seed)
    for pos, value in data.draw(st.lists(st.tuples(st.integers(0, 2**31), st.integers(0, 255)), max_size=8)):
        b[pos % len(b)] = value
    cut = data.draw(st.none() | st.integers(0, len(seed)))
    return bytes(b[:cut] if cut is not None else b)


def _settings(target: str):
    return settings(max_examples=EXAMPLES[target], deadline=None, suppress_health_check=[HealthCheck.too_slow])


@_settings("robust")
@given(data=st.data())
def test_robust_method_keeps_the_contract_and_its_verdict_follows_its_mac(data):
    got = check("robust", _input(data, "robust"))
    if isinstance(got, str):
        return
    if got.valid:
        assert got.mac_mean is not None and 0.0 <= got.mac_mean <= 1.0 + 1e-12, got.mac_mean
        assert all(math.isfinite(m) for m in got.mac)
        assert got.state == ("consistent" if got.mac_mean >= got.threshold else "deviates"), (got.state, got.mac_mean)
    else:
        assert got.reason and "\n" not in got.reason


@_settings("sqlite_bag")
@given(data=st.data())
def test_sqlite3_bags_keep_the_contract_and_give_no_pass_from_an_unfinished_crossing(data):
    got = check("sqlite_bag", _input(data, "sqlite_bag"))
    if not isinstance(got, str):
        passes, _refused, stopped = got
        assert passes == 0, got  # the seed's crossing is unfinished: no damage may complete it
        assert stopped is None or ("\n" not in stopped and stopped)


@_settings("history")
@given(data=st.data())
def test_history_files_keep_the_contract(data):
    got = check("history", _input(data, "history"))
    if not isinstance(got, str):
        records, _alarms, integrity, _healthy = got
        assert records <= 2 and isinstance(integrity, str)  # the seed holds 2; damage adds none


@_settings("dashboard")
@given(data=st.data())
def test_dashboard_events_are_json_for_any_record_message(data):
    got = check("dashboard", _input(data, "dashboard"))
    assert isinstance(got, (int, str))


@pytest.mark.parametrize("target", sorted(EXAMPLES))
def test_the_seeds_give_results(target):
    for f in sorted((CORPUS / target).glob("seed-*")):
        assert not isinstance(check(target, f.read_bytes()), str), f.name
