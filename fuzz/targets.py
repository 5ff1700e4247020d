"""Fuzz targets: one per decoder or loader, each a function of one byte string.

The contract (``check``): any input gives a result or a BridgeMonitorError (the InputError family,
ScenarioError) whose message is one line; never another exception. Hangs (over 5 s) and memory
(over 1 GB) are watched from outside: by libFuzzer's ``-timeout``/``-rss_limit_mb`` in ``make fuzz``
(fuzz/run.py) and by the corpus replay test (test/fuzz/test_corpus.py).

Loaders that read files get the bytes as a file in a private temporary directory, so the real
path is exercised: the size and type checks, the UTF-8 decoding, the parser, the validation.
"""

from __future__ import annotations

import atexit
import dataclasses
import json
import shutil
import tempfile
from pathlib import Path

from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.estimation import estimate
from bridge_monitor.estimation.baseline import load_baseline
from bridge_monitor.msgs import pass_message, record_message
from bridge_monitor.msgs import sensors as messages
from bridge_monitor.rosbag_io import read_bag_passes
from bridge_monitor.rosbag_io.reader import McapScan
from bridge_monitor.route import load_route
from bridge_monitor.simulation.scenario import load_scenario

#: Samples per vehicle, and vehicles, of the sqlite3 seed bag (the seed bag's first ones; the bag stays small).
SQLITE_SAMPLES, SQLITE_VEHICLES = 15, 2

HERE = Path(__file__).resolve().parent
CORPUS = HERE / "corpus"
#: The bag the bag targets complete: a small bag written by write_bag, metadata.yaml cut short (fuzz/seed.py).
SEED_BAG = HERE / "seed_bag"
#: Longest accepted error message (paths are part of many).
MAX_MESSAGE = 1000

_work: Path | None = None


class ContractViolation(AssertionError):
    """An error that broke the one-line rule (the fuzzer reports it as a crash)."""


def _scratch() -> Path:
    """This process's temporary directory (in memory where /dev/shm exists), removed at exit."""
    global _work
    if _work is None:
        shm = Path("/dev/shm")
        _work = Path(tempfile.mkdtemp(prefix="bm-fuzz-", dir=shm if shm.is_dir() else None))
        atexit.register(shutil.rmtree, _work, True)
    return _work


def _as_file(data: bytes, name: str) -> Path:
    path = _scratch() / name
    path.write_bytes(data)
    return path


def _bag_dir(mcap: bytes, metadata: bytes) -> Path:
    """A bag directory holding ``metadata`` as metadata.yaml and ``mcap`` as the seed bag's storage file."""
    d = _scratch() / "bag"
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir()
    (d / "metadata.yaml").write_bytes(metadata)
    (d / _seed_storage().name).write_bytes(mcap)
    return d


def _seed_storage() -> Path:
    return next(SEED_BAG.glob("*.mcap"))


# --- the targets --------------------------------------------------------------------------------


def pass_msg(data: bytes):
    """bridge_monitor/pass CDR -> validated PassData -> the estimator (as the estimator node does)."""
    return estimate(pass_message.from_cdr(data))


def imu(data: bytes):
    return messages.decode_imu(data)


def range_(data: bytes):
    return messages.decode_range(data)


def odom(data: bytes):
    return messages.decode_odom(data)


def record(data: bytes):
    """bridge_monitor/assessment CDR -> AssessmentRecord (watch, the dashboard, assess of a bag)."""
    return record_message.from_cdr(data)


def mcap_scan(data: bytes):
    """The project's sequential MCAP scan (damaged or unclosed files) over any bytes."""
    scan = McapScan(data, "fuzz.mcap")
    return sum(1 for _ in scan.messages()), scan.stopped


def bag(data: bytes):
    """The bytes as the storage file of the seed bag: bounds check, rosbags/scan, pass assembly."""
    res = read_bag_passes(_bag_dir(data, (SEED_BAG / "metadata.yaml").read_bytes()))
    return len(res.passes), len(res.refused), res.stopped


def bag_metadata(data: bytes):
    """The bytes as the seed bag's metadata.yaml (storage files, custom data, geometry)."""
    res = read_bag_passes(_bag_dir(_seed_storage().read_bytes(), data))
    return len(res.passes), len(res.refused), res.stopped


def scenario(data: bytes):
    return load_scenario(_as_file(data, "scenario.yaml"))


def route(data: bytes):
    return load_route(_as_file(data, "route.yaml"))


def baseline(data: bytes):
    return load_baseline(_as_file(data, "baseline.json"))


def robust(data: bytes):
    """bridge_monitor/pass CDR -> validated PassData -> the ``robust`` method's stages (alignment, band-pass,
    smooth Step 3, sweep fit), as an estimator with ``method:=robust`` runs them."""
    from bridge_monitor.estimation import EstimatorConfig, methods

    return methods.create(EstimatorConfig(method="robust")).run(pass_message.from_cdr(data))


def sqlite_bag_dir() -> Path:
    """A sqlite3 bag of the seed bag's first samples (``write_bag(storage="sqlite3")``), in the scratch directory;
    fuzz/seed.py puts its .db3 into the corpus."""
    from bridge_monitor.pass_data import VehicleRecord
    from bridge_monitor.rosbag_io import read_passes, write_bag

    d = _scratch() / "sqlite_seed"
    if not (d / "metadata.yaml").is_file():
        p = read_passes(SEED_BAG)[0]
        recs = tuple(VehicleRecord(*(getattr(v, f)[:SQLITE_SAMPLES] for f in
                                     ("stamps", "specific_force", "laser_range", "distance", "speed")))
                     for v in p.vehicles[:SQLITE_VEHICLES])
        shutil.rmtree(d, ignore_errors=True)
        write_bag(d, None, [dataclasses.replace(p, vehicles=recs)], storage="sqlite3")
    return d


def sqlite_bag(data: bytes):
    """The bytes as the .db3 storage file of a sqlite3 bag: rosbags' sqlite3 reader, then pass assembly."""
    seed = sqlite_bag_dir()
    d = _scratch() / "sqlite_bag"
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir()
    shutil.copy(seed / "metadata.yaml", d / "metadata.yaml")
    (d / next(seed.glob("*.db3")).name).write_bytes(data)
    res = read_bag_passes(d)
    return len(res.passes), len(res.refused), res.stopped


def history(data: bytes):
    """The bytes as a history database file: opened read-only as ``bridge-monitor history`` does, every
    record and alarm read, the integrity check and the stored baselines' references (the alarm's)."""
    from bridge_monitor.history import HistoryReader

    with HistoryReader(_as_file(data, "history.sqlite")) as h:
        return len(h.records()), len(h.alarms()), h.integrity(), len(h.references())


def dashboard(data: bytes):
    """The bytes as a ``bridge_monitor/assessment`` message and as a dropped pass's reason, through the
    dashboard's state into the events it sends on its WebSocket (``json.dumps(allow_nan=False)``, as
    ``web.Server.push`` does: a NaN or an object that is not JSON would end the push), and its snapshot."""
    from bridge_monitor.dashboard.state import DashboardState

    state = DashboardState()
    events = [state.add_drop("b", "sync", "1", data.decode("utf-8", "replace"))]
    try:
        events.append(state.add_record(record_message.from_cdr(data)))
    finally:
        texts = [json.dumps(e, allow_nan=False) for e in events if e is not None]
        texts.append(json.dumps(state.snapshot(0.0), allow_nan=False))
    return sum(map(len, texts))


TARGETS = {
    "pass": pass_msg,
    "imu": imu,
    "range": range_,
    "odom": odom,
    "record": record,
    "mcap_scan": mcap_scan,
    "bag": bag,
    "bag_metadata": bag_metadata,
    "scenario": scenario,
    "route": route,
    "baseline": baseline,
    "robust": robust,
    "sqlite_bag": sqlite_bag,
    "history": history,
    "dashboard": dashboard,
}


def check(name: str, data: bytes):
    """Run target ``name`` on ``data`` under the contract: its result, or the one-line error text.

    Any other exception propagates (a crash); a BridgeMonitorError whose message is empty, has a
    line break or is longer than MAX_MESSAGE raises ContractViolation."""
    try:
        return TARGETS[name](data)
    except BridgeMonitorError as exc:
        text = str(exc)
        if not text or "\n" in text or "\r" in text or len(text) > MAX_MESSAGE:
            raise ContractViolation(f"{type(exc).__name__} message is not one line: {text[:300]!r}") from exc
        return text
