"""Bench: the set-membership position fit's LP (estimation/synchronisation.py) in other formulations and solvers.

Captures the LPs ``_interval_lp`` solves for a few target-1 passes (field method: datasheet sensors, 2e-3 wheels,
+-10 % speed, 2 cm lateral offsets), then solves each again, timing CPU per LP:

- ``linprog``: scipy.optimize.linprog (HiGHS), every count interval as two inequality rows (the product's LP
  before it took ranged rows);
- ``milp``: scipy.optimize.milp with no integer variable, each count interval one ranged row, presolve on / off
  (off: the product's, ``synchronisation._interval_lp`` on ``synchronisation.ranged_lp``);
- ``highspy``: HiGHS's own Python interface, ranged rows, presolve off, one LP; and the product's ``position_solver
  warm`` (``synchronisation._warm_active_set_lp``): an active-set loop that adds the violated intervals to the
  model and re-solves from the previous basis (a warm start, which scipy's interface does not offer).

Printed per variant: ms per LP, the largest coefficient difference from ``linprog``'s solution [m] and the largest
objective difference. An optimum that is not unique lets two solvers return different vertices of one optimal face:
equal objectives, different coefficients.

    .venv/bin/python bench/position_lp.py [--passes 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bridge_monitor.estimation import methods
from bridge_monitor.estimation import synchronisation as sync
from bridge_monitor.simulation import simulate
from bridge_monitor.simulation.scenario import load_scenario
from bridge_monitor.studies.bound import lateral_overrides


def capture(passes: int) -> list:
    from frequency_statistic import TARGET1

    got = []
    original = sync._interval_lp

    def keep(diff, basis, lo, hi):
        got.append((diff.tocsr(), basis.tocsr(), lo.copy(), hi.copy()))
        return original(diff, basis, lo, hi)

    sync._interval_lp = keep
    try:
        sc = load_scenario("intact", lateral_overrides(0.02, TARGET1))
        res = simulate(sc.with_overrides({"sensors.noise_seed": 1}))
        est = methods.create(dataclasses.replace(sc.estimator_config(), method="field"))
        for seed in range(1, passes + 1):
            est.run(res.result_for_seed(seed).pass_data)
    finally:
        sync._interval_lp = original
    return got


def by_linprog(diff, basis, lo, hi):
    from scipy import sparse
    from scipy.optimize import linprog

    rows, n = diff.shape
    eye = sparse.eye_array(rows)
    zero = sparse.csr_array((basis.shape[0], rows))
    a_ub = sparse.vstack([sparse.hstack([diff, -eye]), sparse.hstack([-diff, -eye]), sparse.hstack([basis, zero]),
                          sparse.hstack([-basis, zero])]).tocsr()
    b_ub = np.concatenate([np.zeros(2 * rows), hi, -lo])
    cost = np.concatenate([np.zeros(n), np.ones(rows)])
    res = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=[(None, None)] * n + [(0, None)] * rows, method="highs")
    return res.x[:n]


def by_milp(diff, basis, lo, hi, presolve: bool):
    from scipy.optimize import Bounds, LinearConstraint, milp

    a, rlo, rhi, cost, clo = sync.ranged_lp(diff, basis, lo, hi)
    res = milp(cost, constraints=LinearConstraint(a, rlo, rhi), bounds=Bounds(clo, np.inf),
               options={"presolve": presolve})
    return res.x[:diff.shape[1]]


def _highs(hs):
    h = hs.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("presolve", "off")
    return h


def _add_rows(h, a, lo, hi):
    h.addRows(a.shape[0], lo, hi, a.nnz, a.indptr[:-1].astype(np.int32), a.indices.astype(np.int32), a.data)


def by_highspy(hs, diff, basis, lo, hi):
    a, rlo, rhi, cost, clo = sync.ranged_lp(diff, basis, lo, hi)
    h = _highs(hs)
    n = len(cost)
    h.addVars(n, np.where(np.isinf(clo), -hs.kHighsInf, clo), np.full(n, hs.kHighsInf))
    h.changeColsCost(n, np.arange(n, dtype=np.int32), cost)
    _add_rows(h, a, np.where(np.isinf(rlo), -hs.kHighsInf, rlo), rhi)
    h.run()
    return np.array(h.getSolution().col_value[:diff.shape[1]])


def by_warm(diff, basis, lo, hi):
    """The product's ``position_solver warm`` (synchronisation._warm_active_set_lp) from a least-squares start."""
    from scipy import sparse

    start = basis @ sparse.linalg.lsqr(basis, 0.5 * (lo + hi))[0]
    return sync._warm_active_set_lp(diff, basis, lo, hi, start, float(np.median(hi - lo)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--passes", type=int, default=3)
    args = ap.parse_args()
    lps = capture(args.passes)
    shapes = sorted({(c[1].shape[0], c[1].shape[1], c[0].shape[0]) for c in lps})
    print(f"{len(lps)} LPs of {args.passes} passes; (samples, coefficients, smoothness rows): "
          f"{shapes[0]} .. {shapes[-1]}")
    variants = {"linprog, two rows per interval": by_linprog,
                "milp, ranged rows, presolve on": lambda *c: by_milp(*c, presolve=True),
                "milp, ranged rows, presolve off (product)": sync._interval_lp}
    try:
        import highspy

        variants["highspy, ranged rows, presolve off"] = lambda *c: by_highspy(highspy, *c)
        variants["highspy, active set, warm starts (warm)"] = by_warm
    except ImportError:
        print("highspy not importable: its rows are left out")
    ref = None
    for name, solve in variants.items():
        t = time.process_time()
        sols = [solve(*c) for c in lps]
        ms = (time.process_time() - t) / len(lps) * 1e3
        if ref is None:
            ref = sols
        dc = max(float(np.max(np.abs(s - r))) for s, r in zip(sols, ref, strict=True))
        dobj = max(abs(float(np.abs(c[0] @ s).sum() - np.abs(c[0] @ r).sum())) for s, r, c in zip(sols, ref, lps,
                                                                                                    strict=True))
        print(f"{name:42s} {ms:7.1f} ms per LP   max |coef - linprog| {dc:.2e} m   max |objective diff| {dobj:.1e}")


if __name__ == "__main__":
    main()
