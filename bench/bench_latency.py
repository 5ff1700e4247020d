"""MAC latency after the crossing, without DDS: the sync core's wait in stream time plus the estimate's time.

    .venv/bin/python bench/bench_latency.py [--repeat 7] [--method paper]

The live latency (``bench/bench_ros.py``) is the stream time the sync node waits after the last vehicle
leaves the bridge, plus the estimator's time, plus DDS and scheduling. On a shared machine the last part
swamps the rest (a simulator that cannot keep real time delays everything), so this measures the first
two alone, in one process, for each case:

- the wait: one pass of the default scenario (4 vehicles) is fed message by message, in the simulator's
  order (``msgs.sensors.sensor_stream``), into the sync node's core (``sync.PassAssembler``); the wait is
  the stamp of the message that completes the pass minus the stamp of the last vehicle's first sample
  beyond the bridge end, i.e. wall time at real time (rate 1);
- the estimate: best and median CPU time (``time.process_time``: the wall time of an idle core; under load
  the wall time is several times that) of ``estimate()`` on the assembled pass (``--repeat`` runs), checked
  equal (every MAC) to the estimate of the whole record, as the live graph must be.

Latency at real time on an idle machine = wait + best estimate. Cases: constant speed; speed +-2 % with
the defaults (the set-membership fit waits ``position_tail_s`` = 0.5 s after the crop); +-2 % with
``position_tail_s`` 0; and that with ``position_solver`` active_set, and with warm. Also printed: the sync core's
CPU per sensor message (decoding included), which bounds the sync node's throughput in one Python process.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge_monitor.estimation import EstimatorConfig, estimate
from bridge_monitor.msgs.sensors import sensor_stream
from bridge_monitor.simulation import simulate
from bridge_monitor.simulation.scenario import load_scenario
from bridge_monitor.sync.config import AssemblerConfig
from bridge_monitor.sync.passes import PassAssembler, sensor_messages

#: (label, speed variation, estimator settings)
CASES = [
    ("constant speed", 0.0, {}),
    ("+-2 %, defaults", 0.02, {}),
    ("+-2 %, position_tail_s 0", 0.02, {"position_tail_s": 0.0}),
    ("+-2 %, tail 0, active_set", 0.02, {"position_tail_s": 0.0, "position_solver": "active_set"}),
    ("+-2 %, tail 0, warm", 0.02, {"position_tail_s": 0.0, "position_solver": "warm"}),
]


def off_bridge_ns(pass_data) -> int:
    """Stamp [ns] of the last vehicle's first sample beyond the bridge end."""
    rec = pass_data.vehicles[-1]
    k = int(np.searchsorted(np.asarray(rec.distance), pass_data.bridge_end, side="right"))
    return round(float(rec.stamps[k]) * 1e9) + int(pass_data.stamp_origin_ns)


def assemble(pass_data, config: EstimatorConfig):
    """(the assembled PassData, stamp [ns] of the message completing it, CPU per sensor message [s])."""
    asm = PassAssembler(AssemblerConfig(len(pass_data.vehicles), pass_data.bridge_start, pass_data.bridge_length,
                                        estimator_config=config))
    stream = list(sensor_stream(pass_data, clock=False))
    done_ns, n = None, 0
    t0 = time.process_time()
    for (stamp, *_), (i, kind, data) in zip(stream, sensor_messages(stream, len(pass_data.vehicles)), strict=True):
        asm.add_message(i, kind, data)
        n += 1
        if done_ns is None and asm.outcomes:
            done_ns = stamp
    cpu = (time.process_time() - t0) / n
    outcomes = asm.pop_outcomes()
    if done_ns is None or not outcomes or outcomes[0].pass_data is None:
        raise SystemExit(f"the sync core assembled no pass: {outcomes[0].reason if outcomes else 'no outcome'}")
    return outcomes[0].pass_data, done_ns, cpu


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="estimates per case (default 7)")
    ap.add_argument("--method", default="paper", help="estimation method (default paper, as the estimator node)")
    args = ap.parse_args()
    print(f"{'case':28s} {'wait ms':>8s} {'estimate CPU ms best/median':>27s} {'latency ms':>10s} "
          f"{'sync us/msg':>11s}  MACs = whole record")
    for label, variation, est in CASES:
        sc = load_scenario(None, [f"convoy.speed_variation.amplitude={variation}"])
        pd = simulate(sc).pass_data
        config = EstimatorConfig(method=args.method, pairing="best", **est)
        assembled, done_ns, cpu = assemble(pd, config)
        wait = (done_ns - off_bridge_ns(pd)) / 1e6
        walls = []
        for _ in range(args.repeat):
            t = time.process_time()
            a = estimate(assembled, config)
            walls.append(time.process_time() - t)
        same = a.valid and a.mac == estimate(pd, config).mac
        best, med = min(walls) * 1e3, statistics.median(walls) * 1e3
        print(f"{label:28s} {wait:8.0f} {best:14.0f} / {med:<10.0f} {wait + best:10.0f} {cpu * 1e6:11.1f}  "
              f"{'yes' if same else 'NO'} (mean MAC {a.mac_mean})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
