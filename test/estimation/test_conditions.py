"""The conditions a pass was driven under against those of its learned baseline (estimation/conditions.py):
the measured speed, the stored ranges and their JSON round trip, and `undetermined` (never `deviates`)
for a pass outside them, in the single-pass verdict, the multi-pass decision, the alarm and the CLI."""

from __future__ import annotations

import dataclasses
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from support.synthetic_pass import make_synthetic

from bridge_monitor.assessing.route_baselines import BridgeBaselines, Judge
from bridge_monitor.cli import main
from bridge_monitor.errors import InputError
from bridge_monitor.estimation import Assessment, decide, estimate, learn_baseline, load_baseline
from bridge_monitor.estimation.baseline import save_learned_baseline, sine_baseline
from bridge_monitor.estimation.conditions import (
    Conditions,
    Coverage,
    check,
    convoy_speed,
    coverage_of,
    judge,
    pass_conditions,
)
from bridge_monitor.history.alarm import evaluate

POS = np.array([7.5, 15.0, 22.5])
L = 30.0


def _healthy(n: int, seed: int = 0) -> list[Assessment]:
    """n valid Assessments whose shapes are the sines at the quarter points plus small noise."""
    rng = np.random.default_rng(seed)
    sines = sine_baseline(POS, L).shapes
    out = []
    for k in range(n):
        shapes = sines + 0.01 * rng.standard_normal(sines.shape)
        out.append(Assessment(valid=True, mac_mean=0.99, mac=[0.99] * 3, positions_m=list(POS),
                              mode_shapes=[list(shapes[:, j]) for j in range(3)], sequence=k))
    return out


def _learned(speeds, temperatures=None, masses=None):
    n = len(speeds)
    temperatures = temperatures or [None] * n
    masses = masses or [None] * n
    conds = [Conditions(v, t, m) for v, t, m in zip(speeds, temperatures, masses, strict=True)]
    return learn_baseline(_healthy(n), L, 0.05, conditions=conds)


def _pass(mac: float, sequence: int = 0) -> Assessment:
    return Assessment(valid=True, mac_mean=mac, mac=[mac] * 3, positions_m=list(POS), threshold=0.98,
                      sequence=sequence)


@pytest.mark.parametrize("speed", [8.0, 10.0, 13.0])
def test_convoy_speed_is_the_speed_the_vehicles_drove(speed):
    # constant speed in the synthetic pass: distance / time over the bridge is that speed
    assert convoy_speed(make_synthetic(speed=speed).pass_data) == pytest.approx(speed, rel=1e-9)


def test_convoy_speed_is_none_without_samples_on_the_bridge():
    p = make_synthetic().pass_data
    far = dataclasses.replace(p, bridge_start=1e6)
    assert convoy_speed(far) is None
    assert pass_conditions(far, math.nan, 18000.0) == Conditions(None, None, 18000.0)


def test_coverage_tolerance_rule():
    cov = coverage_of([Conditions(9.0, 10.0, 18000.0), Conditions(11.0, 20.0, None)])
    assert set(cov.ranges) == {"speed", "temperature"}  # a truck mass unknown for one pass is not covered
    assert cov.bounds("speed") == pytest.approx((9.0 * 0.98, 11.0 * 1.02))  # +-2 % of the range's ends
    assert cov.bounds("temperature") == pytest.approx((8.0, 22.0))  # +-2 degC
    lines = cov.lines()
    assert len(lines) == 3 and lines[0].startswith("speed: 9.00..11.00 m/s")
    assert lines[2].startswith("truck_mass: any")


def test_check_names_the_condition_outside():
    cov = Coverage({"speed": (10.0, 10.0), "truck_mass": (18000.0, 18000.0)})
    found = check(cov, Conditions(11.0, 25.0, 18500.0))
    assert found["outside"] == ["speed 11.00 m/s outside the baseline's 9.80-10.20 m/s"]
    assert found["checked"] == ["speed", "truck_mass"]
    assert found["not_checked"] == {"temperature": "the baseline does not record it"}
    assert check(cov, Conditions(10.1))["not_checked"]["truck_mass"] == "not known for this pass"
    assert check(cov, Conditions(20.0, 5.0, 1.0))["outside"][1].startswith("truck_mass 1 kg outside")


def test_conditions_round_trip_through_the_baseline_file(tmp_path):
    base = _learned([9.0 + 0.05 * k for k in range(40)], [15.0] * 40, [18000.0 + k for k in range(40)])
    assert base.conditions.ranges["speed"] == pytest.approx((9.0, 10.95))
    path = tmp_path / "b.json"
    save_learned_baseline(base, path)
    doc = json.loads(path.read_text())
    assert doc["conditions"]["speed_mps"]["tolerance"] == 0.02
    back = load_baseline(path)
    assert back.conditions == base.conditions
    assert "conditions" not in back.info


def test_an_older_baseline_file_without_conditions_loads_and_checks_nothing(tmp_path):
    path = tmp_path / "old.json"
    save_learned_baseline(_learned([10.0] * 40), path)
    doc = json.loads(path.read_text())
    del doc["conditions"]
    path.write_text(json.dumps(doc))
    old = load_baseline(path)
    assert old.conditions is None and old.threshold is not None
    a = judge(_pass(0.5), old, Conditions(20.0))
    assert a.state == "deviates"  # nothing to check against: the verdict of the threshold
    assert a.conditions["not_checked"] == {n: "the baseline records no conditions"
                                           for n in ("speed", "temperature", "truck_mass")}


@pytest.mark.parametrize("bad", [{"speed_mps": {"min": 2, "max": 1}}, {"speed_mps": {"min": "x", "max": 1}},
                                 {"wind": {"min": 1, "max": 2}}, [1, 2]])
def test_a_bad_conditions_key_is_one_line_naming_it(tmp_path, bad):
    path = tmp_path / "b.json"
    save_learned_baseline(_learned([10.0] * 40), path)
    doc = json.loads(path.read_text())
    doc["conditions"] = bad
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="conditions") as err:
        load_baseline(path)
    assert "\n" not in str(err.value)


def test_single_pass_outside_is_undetermined_inside_unchanged():
    base = _learned([10.0] * 40)
    low = _pass(0.5)  # far below any threshold: 'deviates' inside the conditions
    inside = judge(low, base, Conditions(10.1))
    assert inside.state == "deviates" and inside.mac_mean == low.mac_mean and inside.reason is None
    assert dataclasses.replace(inside, conditions=None) == low  # nothing else changed
    outside = judge(low, base, Conditions(11.0))
    assert outside.state == "undetermined" and outside.mac_mean == 0.5
    assert outside.reason == "speed 11.00 m/s outside the baseline's 9.80-10.20 m/s"
    assert outside.to_dict()["state"] == "undetermined" and outside.to_dict()["conditions"]["outside"]
    bad = Assessment.invalid("vehicle 2: no samples")
    assert judge(bad, base, Conditions(11.0)) is bad


def test_an_unchecked_assessment_has_the_json_it_had():
    # estimate() without a conditions check: no 'conditions' key (the bit-identity of defaults)
    assert "conditions" not in _pass(0.99).to_dict()


def test_multi_pass_decision_leaves_passes_outside_out():
    base = _learned([10.0] * 40)
    healthy = base.healthy_macs
    low = [judge(_pass(0.5, k), base, Conditions(11.0)) for k in range(10)]
    d = decide(low, healthy)
    assert d.state == "undetermined" and d.n == 0 and d.n_outside == 10
    assert d.reason.startswith("all 10 passes are outside the baseline's conditions (pass 0: speed 11.00 m/s")
    inside = [judge(_pass(0.5, k), base, Conditions(10.0)) for k in range(10)]
    mixed = decide(low + inside, healthy)
    plain = decide([0.5] * 10, healthy)
    assert mixed.state == plain.state == "deviates" and mixed.p_value == plain.p_value
    assert mixed.n == 10 and mixed.n_outside == 10 and mixed.reason.startswith("10 passes outside")
    assert plain.n_outside == 0 and plain.reason is None


def _record(mac, state, seq):
    return SimpleNamespace(valid=True, mac_mean=mac, state=state, sequence=seq, threshold=0.98,
                           reason="speed 11.00 m/s outside the baseline's 9.80-10.20 m/s" if state == "undetermined"
                           else None)


def test_alarm_leaves_records_outside_out():
    base = _learned([10.0] * 40)
    records = [_record(0.5, "undetermined", k) for k in range(10)]
    got = evaluate(records, base.healthy_macs)
    assert got["state"] == "undetermined" and got["n"] == 0 and got["n_outside"] == 10
    assert "outside the baseline's conditions" in got["reason"]
    assert evaluate([_record(0.5, "deviates", k) for k in range(10)], base.healthy_macs)["state"] == "deviates"


def test_route_judgement_checks_the_measured_speed():
    syn = make_synthetic(speed=10.0)
    p = syn.pass_data
    plain = estimate(p)
    sines = dataclasses.replace(sine_baseline(plain.positions_m, syn.length),
                                conditions=Coverage({"speed": (8.0, 9.0)}))
    judges = BridgeBaselines.of({None: Judge(sines)})
    _, a = judges.assess(p, "bridge", "paper", 0.98, lambda q, j: estimate(q, None, j.baseline))
    assert a.state == "undetermined" and a.reason == "speed 10.00 m/s outside the baseline's 7.84-9.18 m/s"
    assert a.mac_mean == plain.mac_mean
    wide = dataclasses.replace(sines, conditions=Coverage({"speed": (9.0, 11.0), "temperature": (0.0, 5.0)}))
    _, b = BridgeBaselines.of({None: Judge(wide)}).assess(p, "bridge", "paper", 0.98,
                                                         lambda q, j: estimate(q, None, j.baseline),
                                                         Conditions(None, 30.0))
    assert b.state == "undetermined" and b.reason.startswith("temperature 30.0 degC outside")
    _, c = BridgeBaselines.of({None: Judge(wide)}).assess(p, "bridge", "paper", 0.98,
                                                         lambda q, j: estimate(q, None, j.baseline))
    assert c.state == plain.state and c.mac_mean == plain.mac_mean and c.conditions["checked"] == ["speed"]


def test_cli_build_prints_covered_conditions_and_assess_says_undetermined(tmp_path, capsys):
    out = tmp_path / "b.json"
    noise = "sensors.noise=0.01"
    assert main(["baseline", "build", "--simulate", "--set", noise, "--passes", "6", "--false-alarm", "0.25",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    head, bands = text.split("  per speed band")  # the covered conditions, then the report per speed band
    covers = [line.strip() for line in head.splitlines() if line.startswith("    ")]
    assert [c.split(":")[0] for c in covers] == ["speed", "temperature", "truck_mass"], text
    assert bands.splitlines()[1].strip().startswith("10.00-10.00 m/s: 3 MACs"), text  # one band, 3 held out
    assert covers[1].startswith("temperature: 20.0..20.0 degC learned")  # the intact scenario's bridge at 20 degC
    speed = load_baseline(out).conditions.ranges["speed"]
    assert speed[0] == pytest.approx(10.0, rel=1e-3) and speed[1] == pytest.approx(10.0, rel=1e-3)
    argv = ["assess", "--simulate", "--set", noise, "--set", "sensors.noise_seed=100", "--baseline", str(out),
            "--passes", "2"]
    assert main([*argv, "--set", "convoy.speed=11"]) == 0
    text = capsys.readouterr().out
    assert "pass 0: undetermined" in text and "speed 11.00 m/s outside the baseline's 9.80-10.20 m/s" in text
    assert "state undetermined" in text and "all 2 passes are outside the baseline's conditions" in text
    assert main([*argv, "--temperature", "30", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [p["state"] for p in doc["passes"]] == ["undetermined"] * 2
    assert doc["passes"][0]["reason"].startswith("temperature 30.0 degC outside the baseline's 18.0-22.0 degC")
    assert doc["summary"]["n_outside"] == 2


def test_an_undetermined_record_round_trips_and_is_left_out_of_the_alarm():
    from bridge_monitor.history.alarm import AlarmTracker
    from bridge_monitor.msgs import record_message
    from bridge_monitor.records.record import AssessmentRecord, Crossing, build_record

    base = _learned([10.0] * 40)
    where = Crossing("b1", 3, ("vehicle_1", "vehicle_2"), 10, 20)
    a = judge(_pass(0.5, 3), base, Conditions(11.0))
    a = dataclasses.replace(a, mode_shapes=[[1.0, 0.5, 0.2]] * 3)
    rec = build_record(a, where, base)
    assert rec.state == "undetermined" and rec.valid and rec.reason.startswith("speed 11.00 m/s")
    assert record_message.from_cdr(record_message.to_cdr(rec)) == rec
    assert AssessmentRecord.from_dict(rec.to_dict()) == rec
    tracker = AlarmTracker({base.id: list(base.healthy_macs)}, window=10)
    changes = [tracker.update(dataclasses.replace(rec, sequence=k)) for k in range(10)]
    assert tracker.states["b1"] == "undetermined" and changes[0].detail["n_outside"] == 1


def test_a_shipped_bag_gives_the_temperature_and_truck_mass_of_its_scenario():
    from pathlib import Path

    from bridge_monitor.cli.baseline import bag_conditions, bag_passes

    bag = Path(__file__).resolve().parents[2] / "bags" / "intact"
    # the intact scenario: bridge at passes.temperature.mean = 20 degC, trucks of Table 2's 10 000 kg, no spread
    assert bag_conditions(bag) == Conditions(None, 20.0, 10000.0)
    got: list = []
    passes = bag_passes([bag], None, got)
    assert len(got) == len(passes) == 1 and got[0].speed == pytest.approx(10.0, rel=0.01)  # convoy.speed 10 m/s
