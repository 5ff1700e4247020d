"""``assess BAG... --jobs N`` and ``--dask``: the same records serially, in a process pool and on a dask
LocalCluster; a corrupt bag fails alone; ``--history`` resumes, skipping the bags it holds."""

from __future__ import annotations

import json
import shutil
import signal
import sqlite3
import subprocess
import sys
import time

import pytest
from support.cli import run_cli

from bridge_monitor.assessing import fleet
from bridge_monitor.history import HistoryReader
from bridge_monitor.records.record import AssessmentRecord
from bridge_monitor.rosbag_io import write_bag
from bridge_monitor.simulation import simulate
from bridge_monitor.simulation.scenario import load_scenario

#: A short crossing (10 m bridge, no trucks, sensors at 500 Hz): about 0.33 MB per bag.
SMALL = ["bridge.length=10", "road.approach_length=5", "convoy.trucks.enabled=false", "bridge.modes=3",
         "bridge.elements=100", "sensors.noise=0.001", "sensors.rate=500"]
GOOD = 4
CORRUPT = "bag_02_cut"


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    """A folder of GOOD bags (noise seeds 0..GOOD-1) and, third by name, one cut in half."""
    root = tmp_path_factory.mktemp("fleet") / "archive"
    sc = load_scenario("intact", overrides=SMALL)
    res = simulate(sc)
    names = [f"bag_{k:02d}" if k < 2 else f"bag_{k + 1:02d}" for k in range(GOOD)]
    for k, name in enumerate(names):
        write_bag(root / name, sc, [res.with_noise_seed(k)])
    shutil.copytree(root / names[0], root / CORRUPT)
    (mcap,) = (root / CORRUPT).glob("*.mcap")
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    return root


@pytest.fixture(scope="module")
def paths(archive):
    return fleet.expand_bags([archive])


@pytest.fixture(scope="module")
def spec():
    return fleet.FleetSpec("paper", (fleet.BridgeSetup(None, None, 0.95),))


@pytest.fixture(scope="module")
def serial(paths, spec):
    return list(fleet.assess_bags(paths, spec))



def _records(doc: dict) -> list:
    """Per bag: its status and its record dicts (timings and identities left out)."""
    return [(b["bag"], b["status"], [a for g in b["bridges"] for a in g["assessments"]]) for b in doc["bags"]]


def _fields(entry: dict) -> dict:
    """The record's fields of an ``assess --json`` entry (which adds the Assessment's diagnostics)."""
    return {k: entry[k] for k in (*AssessmentRecord.__dataclass_fields__, "format", "stamp_ns")}


def _mac_bits(entries) -> list[str]:
    """Every MAC's exact bits (JSON floats round-trip exactly)."""
    return [float(x).hex() for _, _, recs in entries for a in recs for x in (a["mac_mean"], *a["mac"])]


def test_folder_expands_in_name_order_and_the_cut_bag_fails_alone(paths, serial):
    assert [p.rsplit("/", 1)[1] for p in paths] == ["bag_00", "bag_01", CORRUPT, "bag_03", "bag_04"]
    assert [r.ok for r in serial] == [True, True, False, True, True]
    bad = serial[2]
    assert "\n" not in bad.error and CORRUPT in bad.error and "no complete pass" in bad.error
    assert all(len(r.records) == 1 and r.records[0].valid for r in serial if r.ok)
    assert len({r.records[0].mac_mean for r in serial if r.ok}) == GOOD  # other noise, other MAC


def test_a_baseline_of_another_bridge_makes_invalid_records_not_failed_bags(paths, serial):
    """As in the estimator node (route_baselines): a baseline built for a 30 m bridge, the bags' bridge is
    10 m: each pass gives an invalid record with the reason, the bag itself is assessed."""
    import numpy as np

    from bridge_monitor.estimation.baseline import Baseline

    other = Baseline(np.linspace(1, 29, 4), np.ones((4, 3)), "b30.json", bridge_length=30.0, method="paper")
    spec = fleet.FleetSpec("paper", (fleet.BridgeSetup(None, other, 0.95),))
    got = fleet.assess_bag(paths[0], spec)
    assert got.ok and len(got.records) == 1 and not got.records[0].valid
    assert got.records[0].reason == "baseline b30.json was built for a 30 m bridge, the pass is over a 10 m bridge"
    assert got.records[0].sequence == serial[0].records[0].sequence


def test_serial_records_equal_the_single_bag_assess(paths, serial):
    """The fleet core gives each bag the record the established ``assess BAG --json`` path gives it."""
    for path, res in zip(paths, serial, strict=True):
        if not res.ok:
            continue
        code, out, _ = run_cli("assess", path, "--json", "--threshold", "0.95")
        assert code == 0
        assert _fields(json.loads(out)) == res.records[0].to_dict()


def test_a_methods_setting_reaches_the_fleet_workers_as_it_reaches_assess(paths):
    """--estimation robust.smoothing=0.03 on a fleet run: each bag's record is the single-bag assess's with the
    same flag, and not the default's (the setting reached the method); the resume key names it."""
    path = paths[0]
    given = fleet.FleetSpec("robust", (fleet.BridgeSetup(None, None, 0.95),), estimation=(("robust.smoothing", 0.03),))
    plain = fleet.FleetSpec("robust", (fleet.BridgeSetup(None, None, 0.95),))
    (res,) = fleet.assess_bags([path], given)
    (default,) = fleet.assess_bags([path], plain)
    code, out, err = run_cli("assess", path, "--method", "robust", "--estimation", "robust.smoothing=0.03", "--json",
                             "--threshold", "0.95")
    assert code == 0, err
    assert _fields(json.loads(out)) == res.records[0].to_dict()
    assert res.records[0].mac != default.records[0].mac and given.settings_key() != plain.settings_key()


@pytest.mark.slow
def test_pool_and_local_cluster_give_the_serial_records_bit_for_bit(archive, paths, serial):
    from distributed import LocalCluster

    code, out, err = run_cli("assess", str(archive), "--jobs", "2", "--json", "--threshold", "0.95")
    assert code == 2 and err.count("\n") == 1 and "1 of 5 bags failed" in err
    pooled = json.loads(out)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        code, out, _ = run_cli("assess", str(archive), "--dask", cluster.scheduler_address, "--json",
                                     "--threshold", "0.95")
    assert code == 2
    dasked = json.loads(out)
    expected = [(p, "assessed" if r.ok else "failed", [x.to_dict() for x in r.records])
                for p, r in zip(paths, serial, strict=True)]
    assert _records(pooled) == expected
    assert _records(dasked) == expected
    assert pooled["summary"]["assessed"] == dasked["summary"]["assessed"] == GOOD
    assert pooled["bags"][2]["reason"] == dasked["bags"][2]["reason"]
    assert _mac_bits(_records(pooled)) == _mac_bits(_records(dasked)) == _mac_bits(expected)


def test_resume_skips_stored_bags(archive, paths, serial, tmp_path):
    store, opts = tmp_path / "h.sqlite", ["--history", str(tmp_path / "h.sqlite"), "--threshold", "0.95"]
    code, out, _ = run_cli("assess", paths[0], paths[1], "--jobs", "1", "--json", *opts)
    assert code == 0 and json.loads(out)["summary"]["assessed"] == 2  # as a run stopped after two bags
    code, out, err = run_cli("assess", str(archive), "--jobs", "1", *opts)
    assert code == 2 and "1 of 5 bags failed" in err
    assert f"bag {paths[0]}: skipped (its records are in {store})" in out
    assert "5 bags: 2 assessed, 2 skipped (stored before), 1 failed; 2 passes" in out
    assert "  the bridge (id 'bridge')\n" in out and "bridge bridge" not in out  # bags without a route
    code, out, _ = run_cli("assess", str(archive), "--jobs", "1", "--json", *opts)
    doc = json.loads(out)
    assert code == 2  # the cut bag is tried again and fails again
    assert (doc["summary"]["assessed"], doc["summary"]["skipped"], doc["summary"]["failed"]) == (0, GOOD, 1)
    assert [b["status"] for b in doc["bags"]] == ["skipped", "skipped", "failed", "skipped", "skipped"]
    with HistoryReader(store) as h:
        stored = h.records()
    assert sorted(stored, key=repr) == sorted((r.records[0] for r in serial if r.ok), key=repr)
    code, out, _ = run_cli("assess", str(archive), "--jobs", "1", "--json", "--history", str(store),
                                 "--threshold", "0.9")
    assert json.loads(out)["summary"]["assessed"] == GOOD  # other settings: the bags are assessed again


@pytest.mark.slow
def test_route_records_equal_the_single_bag_route_assess(archive, paths, tmp_path):
    """With --route the fleet gives each bag the records of ``assess BAG --route``, grouped per bridge."""
    route = tmp_path / "route.yaml"
    route.write_text("name: short\nframe: route\nbridges:\n  - {id: deck, start: 5.0, length: 10.0, modes: 3}\n"
                     "  - {id: never, start: 400.0, length: 10.0, modes: 3}\n")
    code, out, _ = run_cli("assess", str(archive), "--route", str(route), "--jobs", "1", "--json")
    doc = json.loads(out)
    assert code == 2 and [b["status"] for b in doc["bags"]] == ["assessed", "assessed", "failed", "assessed",
                                                               "assessed"]
    assert [g["id"] for g in doc["bags"][0]["bridges"]] == ["deck", "never"]
    code, out, _ = run_cli("assess", paths[0], "--route", str(route), "--json")
    single = json.loads(out)["bags"][0]["bridges"][0]["assessments"]
    fields = [_fields(e) for e in single]
    assert code == 0 and len(fields) == 1 and fields[0]["bridge_id"] == "deck"
    assert doc["bags"][0]["bridges"][0]["assessments"] == fields
    assert doc["bags"][0]["bridges"][1]["assessments"] == []


def _marked(store) -> int:
    try:
        with sqlite3.connect(f"file:{store}?mode=ro", uri=True) as conn:
            return conn.execute("SELECT COUNT(*) FROM bags").fetchone()[0]
    except sqlite3.Error:  # not created yet
        return 0


def test_a_killed_run_resumes_where_it_stopped(archive, serial, tmp_path):
    store = tmp_path / "h.sqlite"
    proc = subprocess.Popen([sys.executable, "-m", "bridge_monitor.cli", "assess", str(archive), "--jobs", "1",
                             "--threshold", "0.95", "--history", str(store)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while _marked(store) == 0 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(10)
    assert proc.returncode == -signal.SIGKILL  # killed with bags left to do
    before = _marked(store)
    assert 1 <= before < GOOD
    code, out, _ = run_cli("assess", str(archive), "--jobs", "1", "--threshold", "0.95", "--history", str(store),
                                 "--json")
    summary = json.loads(out)["summary"]
    assert code == 2  # the cut bag
    assert (summary["skipped"], summary["assessed"], summary["failed"]) == (before, GOOD - before, 1)
    with HistoryReader(store) as h:
        assert h.integrity() == "ok"
        assert sorted(h.records(), key=repr) == sorted((r.records[0] for r in serial if r.ok), key=repr)


@pytest.mark.slow
def test_two_office_imports_into_one_postgresql_history_at_once(archive, serial, postgres, pg_url):
    """Two ``assess --jobs --history URL`` runs of the same archive at the same time: every record once, every bag
    marked once, and a third run skips every bag (resume works on the shared database too)."""
    from bridge_monitor.history import open_reader

    argv = [sys.executable, "-m", "bridge_monitor.cli", "assess", str(archive), "--jobs", "1", "--threshold", "0.95",
            "--history", pg_url]
    procs = [subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for _ in range(2)]
    assert [p.wait(timeout=300) for p in procs] == [2, 2]  # the cut bag fails in each
    with open_reader(pg_url) as h:
        assert sorted(h.records(), key=repr) == sorted((r.records[0] for r in serial if r.ok), key=repr)
    assert postgres.psql("SELECT count(*) FROM bags", pg_url) == str(GOOD)
    third = subprocess.run(argv + ["--json"], capture_output=True, text=True, timeout=300)
    assert json.loads(third.stdout)["summary"]["skipped"] == GOOD


def test_a_copied_bag_keeps_its_identity(archive, tmp_path):
    copy = shutil.copytree(archive / "bag_00", tmp_path / "elsewhere")
    assert fleet.bag_identity(copy) == fleet.bag_identity(archive / "bag_00") is not None
    assert fleet.bag_identity(archive / "bag_01") != fleet.bag_identity(archive / "bag_00")
    assert fleet.bag_identity(tmp_path / "missing") is None


@pytest.mark.parametrize(("argv", "message"), [
    (["--jobs", "0"], "--jobs must be a positive integer"),
    (["--jobs", "2", "--dask", "tcp://127.0.0.1:1"], "either --jobs or --dask"),
    (["--jobs", "2", "--plot", "x.png"], "--plot is not used with --jobs"),
])
def test_bad_options_give_one_line(archive, argv, message):
    code, _, err = run_cli("assess", str(archive), *argv)
    assert code == 2 and err.count("\n") == 1 and message in err


@pytest.mark.slow
def test_signing_key_signs_every_record_as_the_single_bag_assess_does(archive, paths, serial, tmp_path):
    """With --signing-key the pool's records carry the signature the single-bag path gives the same record
    (HMAC over the same canonical bytes), and the store keeps them as genuine; --verify-key is refused."""
    key = tmp_path / "k.key"
    key.write_text("0123456789abcdef0123456789abcdef\n")
    key.chmod(0o600)
    store = tmp_path / "h.sqlite"
    code, out, _ = run_cli("assess", paths[0], paths[1], "--jobs", "2", "--json", "--threshold", "0.95",
                                 "--signing-key", str(key), "--history", str(store))
    assert code == 0
    pooled = [a for _, _, recs in _records(json.loads(out)) for a in recs]
    single = []
    for path in paths[:2]:
        code, out2, _ = run_cli("assess", path, "--json", "--threshold", "0.95", "--signing-key", str(key))
        assert code == 0
        single.append(json.loads(out2))
    assert [a["signature"] for a in pooled] == [d["signature"] for d in single] and pooled[0]["signature"]
    code, out, _ = run_cli("history", str(store), "--verify-key", str(key))
    assert code == 0 and out.count("signed (") == 2 and "FORGED" not in out
    code, _, err = run_cli("assess", str(archive), "--jobs", "2", "--verify-key", str(key))
    assert code == 2 and "--verify-key is not used with --jobs or --dask" in err
