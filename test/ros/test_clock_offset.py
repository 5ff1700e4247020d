"""A clock offset between vehicles over real DDS (issue 25, item 1): simulator (vehicle 2's stamps 1 ms late,
``sensors.timing.clock_*``) -> sync -> estimator with the convoy spacing set. The paper method refuses the pass
naming the clock, as offline; robust assesses it and reports the offset in /diagnostics."""

from __future__ import annotations

import pytest
from support.collect import Collect

from bridge_monitor.ros.diagnostics import values_of

pytestmark = pytest.mark.ros

LATE = ["sensors.timing.clock_vehicle=2", "sensors.timing.clock_offset=0.001"]


def test_live_clock_offset_is_refused_by_paper_and_reported_by_robust(probe, graph):
    from bridge_monitor.estimation import EstimatorConfig, estimate
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    pd = simulate(load_scenario("intact", LATE)).pass_data
    paper = estimate(pd, EstimatorConfig(vehicle_spacing_m=1.0))
    robust = estimate(pd, EstimatorConfig(method="robust", vehicle_spacing_m=1.0))
    assert not paper.valid and paper.reason.startswith("vehicle 2's clock ~1.0 ms ahead of vehicle 1's")
    assert robust.valid
    ca, cb = Collect(probe, "a"), Collect(probe, "b")
    try:
        procs = [graph.start("sync", namespace=ns) for ns in ("a", "b")]
        procs += [graph.start("estimator", {"vehicle_spacing_m": 1.0}, namespace="a"),
                  graph.start("estimator", {"vehicle_spacing_m": 1.0, "method": "robust"}, namespace="b")]
        for ns in ("a", "b"):
            graph.start("simulator", {"scenario": "intact", "set": LATE, "rate_factor": 0.0, "min_subscribers": 1},
                        namespace=ns)
        done = lambda: ca.estimates("a/estimator: estimate") and cb.estimates("b/estimator: estimate")  # noqa: E731
        assert probe.spin_until(done, 120, procs), graph.log_text()
        va = values_of(ca.estimates("a/estimator: estimate")[0])
        vb = values_of(cb.estimates("b/estimator: estimate")[0])
    finally:
        ca.close()
        cb.close()
    assert va["reason"] == paper.reason  # the same refusal live and offline
    assert not ca.mac  # no MAC published for a refused pass
    assert vb["state"] == "consistent" and abs(cb.mac[0] - robust.mac_mean) <= 1e-9
    assert abs(float(vb["clock_offset_vehicle_2_s"]) - 1e-3) < 1e-6
    assert abs(float(vb["clock_offset_vehicle_3_s"])) < 1e-6
