"""Inputs that broke the fuzzing contract before their fix (docs/reliability.md, "Fuzzing"): each now
gives a one-line error or an invalid Assessment naming the cause. The same inputs are in
fuzz/corpus/<target>/crash-*, which test_corpus.py replays."""

import sys
from pathlib import Path

import pytest

from bridge_monitor.errors import MAX_MESSAGE, InputError
from bridge_monitor.estimation.assessment import Assessment
from bridge_monitor.msgs import record_message
from bridge_monitor.safe_input import read_bytes

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from fuzz.targets import CORPUS, SEED_BAG, check  # noqa: E402

DIGITS = "9" * 4301  # one more than Python converts to int (sys.int_info.default_max_str_digits)
HUGE = "1" + "0" * 400  # an int no float holds (OverflowError)
META = (SEED_BAG / "metadata.yaml").read_text()


def _record_with_vehicle_ids(text: str) -> bytes:
    msg = record_message.to_message(record_message.from_cdr((CORPUS / "record" / "seed-intact").read_bytes()))
    msg.name = [("vehicle_ids=" + text) if n.startswith("vehicle_ids=") else n for n in msg.name]
    return bytes(record_message.TYPESTORE.serialize_cdr(msg, record_message.TYPE))


def test_a_finite_but_absurd_specific_force_gives_an_invalid_assessment():
    # found by make fuzz: one sample of 1.4e308 m/s^2 overflowed Step 1's integration to inf, and
    # scipy's CubicSpline raised ValueError out of estimate()
    # (with the default 4 g full scale, accel_range, such a sample is missing; with the check off Step 1's own
    # overflow check refuses the pass: test/estimation/test_stages.py)
    out = check("pass", (CORPUS / "pass" / "crash-specific-force-1e308").read_bytes())
    assert isinstance(out, Assessment) and not out.valid
    assert out.reason.startswith("vehicle 3, sample 26: specific_force missing for 2 sample(s)")


FOUND = {  # target -> (input, expected start of the error text); before: the exception in the id
    "baseline-RecursionError": ("baseline", b"[" * 3000, "is not usable JSON (nested too deeply)"),
    "baseline-ValueError": ("baseline", f'{{"positions_m": [{DIGITS}], "mode_shapes": [[1]]}}'.encode(),
                            "values must be finite"),
    "baseline-OverflowError": ("baseline", f'{{"positions_m": [1], "mode_shapes": [[{HUGE}]]}}'.encode(),
                               "values must be finite"),
    "record-RecursionError": ("record", _record_with_vehicle_ids("[" * 3000), "vehicle_ids is not a JSON list"),
    "scenario-ValueError": ("scenario", f"bridge:\n  length: {DIGITS}\n".encode(), "a value of 4301 characters"),
    "scenario-OverflowError": ("scenario", f"road:\n  profile: {{amplitude: {HUGE}, wavelength: 1}}\n".encode(),
                               "a value of 401 characters (at most 250)"),
    "scenario-ValueError-date": ("scenario", b"name: 2001-13-01\n", "cannot parse YAML: month must be in 1..12"),
    "route-ValueError": ("route", f"name: r\nbridges:\n- {{id: A, start: 0, length: 9, modes: {DIGITS}}}\n".encode(),
                         "a value of 4301 characters"),
    "bag_metadata-ValueError-date": ("bag_metadata", META.replace("nanoseconds_since_epoch: 0",
                                     "nanoseconds_since_epoch: 2001-13-01", 1).encode(), "month must be in 1..12"),
    "bag_metadata-ValueError-digits": ("bag_metadata", META.replace("version: 9", f"version: {DIGITS}").encode(),
                                       "Exceeds the limit (4300 digits)"),
    "bag_metadata-long-vehicle-count": ("bag_metadata", META.replace("vehicle_count: '4'", f"vehicle_count: '{DIGITS}'")
                                        .encode(), None),
    "bag_metadata-superscript-count": ("bag_metadata", META.replace("vehicle_count: '4'", "vehicle_count: '²'")
                                       .encode(), None),
    "route-long-key": ("route", ("name: r\nbridges:\n- {id: A, start: 0, length: 9, modes: 3, " + "k" * 240 + ": 1}\n")
                       .encode(), "unknown key 'kkk"),
    "route-OverflowError": ("route", f"name: r\nbridges:\n- {{id: A, start: {HUGE}, length: 9, modes: 3}}\n".encode(),
                            "a value of 401 characters"),
    "bag_metadata-infinite-length": ("bag_metadata", META.replace("bridge_length: '30.0'", "bridge_length: 'inf'")
                                     .encode(), "bridge geometry start 20.0 m, length inf m is not finite"),
}


#: Crash files of make fuzz -> what the one-line error says now. Before: a message quoting the
#: input's long value (over 1000 characters), which BridgeMonitorError now cuts (errors.MAX_MESSAGE).
FOUND_FILES = {
    "scenario/crash-long-error-message": "a value of",  # now refused before parsing (at most 250 characters)
    "baseline/crash-long-format": "unsupported format 'bridge_mo999",
    "route/crash-fuzzer-date": "cannot parse YAML: month must be in 1..12",  # before: ValueError
    "baseline/crash-fuzzer-huge-integer": "mode_shapes must be one list",  # before: OverflowError
    "scenario/crash-fuzzer-empty-float-tag": "explicit tags (tag:yaml.org,2002:float) are not supported",  # IndexError
    # the history seed with one byte of a stored text 0x80: sqlite3 raised UnicodeDecodeError out of HistoryReader
    "history/crash-non-utf8-text": "not a readable history database ('utf-8' codec can't decode",
    # the history seed with its column mode_shapes renamed mode_shapez (make fuzz: KeyError out of from_row)
    "history/crash-renamed-column": "records table has no column 'mode_shapes'",
}


def test_a_record_with_absurd_positions_gives_dashboard_events_without_nan():
    # found by make fuzz (dashboard): fixed points at 6e-310, 5e257 and 8e-315 m made the sine baseline's curve NaN,
    # and json.dumps(allow_nan=False) in the WebSocket push raised ValueError: the record is drawn without shapes
    out = check("dashboard", (CORPUS / "dashboard" / "crash-non-finite-shapes").read_bytes())
    assert isinstance(out, int) and out > 0, out


def test_a_record_naming_a_baseline_with_a_nul_byte_is_drawn_without_shapes():
    # found by the dashboard's property test (make check): a record whose baseline is '\x00ine' made os.open raise
    # ValueError (embedded null byte) out of the dashboard's baseline lookup; the name is now refused like any
    # unreadable file, and the record is drawn without shapes
    out = check("dashboard", (CORPUS / "dashboard" / "crash-nul-in-baseline-path").read_bytes())
    assert isinstance(out, int) and out > 0, out
    with pytest.raises(InputError, match=r"cannot read baseline '\\x00ine': a NUL byte in the name"):
        read_bytes("\x00ine", "baseline")


@pytest.mark.parametrize("path", sorted(FOUND_FILES))
def test_found_file_gives_one_short_line(path):
    out = check(path.split("/")[0], (CORPUS / path).read_bytes())
    assert isinstance(out, str) and FOUND_FILES[path] in out and len(out) <= MAX_MESSAGE, out
    if path == "baseline/crash-long-format":
        assert out.endswith(" characters)")  # cut by BridgeMonitorError, and says so


@pytest.mark.parametrize("name", sorted(FOUND))
def test_found_input_gives_one_line(name):
    target, data, expected = FOUND[name]
    out = check(target, data)
    if expected is None:  # a vehicle count that is no count is ignored, as any other non-number there
        assert out == (1, 0, None)
    else:
        assert isinstance(out, str) and expected in out and len(out) <= MAX_MESSAGE, out


def test_every_found_input_is_in_the_corpus():
    for name, (target, data, _) in FOUND.items():
        assert (CORPUS / target / f"crash-{name.split('-', 1)[1]}").read_bytes() == data, name
