"""Bench: the set-membership position fit against the true positions, and two ways to make its optimum unique.

For every vehicle whose counts ``position_method auto`` gives the set-membership fit (synchronisation.py), the
position error against the truth (what the counter counts before it floors: the simulation's position times
the vehicle's wheel scale, with scale drift and slip where the scenario has them) of:

- ``lsq``: the least-squares spline (what ``auto`` would give otherwise);
- ``full`` and ``warm``: the product's LP (least total |4th difference| of the coefficients inside every count
  interval), solved by scipy's HiGHS over every interval or by the warm active set (highspy);
- ``nearest``: a strictly convex replacement, the spline inside every interval nearest the least-squares fit
  (a QP, HiGHS's QP solver, active set): unique, but another criterion;
- ``tie``: the LP's optimum made unique by a second stage, the spline nearest the least-squares fit among those
  within 1e-6 counts of the least total |4th difference| (a QP over the optimal face; first stage ``full`` or
  ``warm``, in count units). ``tie`` falls back to the first stage's spline where HiGHS's QP fails (counted).

Also printed: the LP's optimum J* in metres (scipy's objective) and in counts (the LP solved in units of q), and
HiGHS's default tolerances (1e-7) for comparison.

With ``--cubic``, instead: for every set-membership record of target-1 passes (seeds 1-3) and of
``bench/position_fit_options.py``'s varying-speed cases, whether one cubic polynomial in time lies inside every
count interval (an LP in its four coefficients: then the least |4th difference| is zero and its optimum a
whole set of splines) and the largest position difference between ``full`` and ``warm``.

With ``--clarabel``, instead: the second stage (``tie``) solved by Clarabel, an interior-point solver (not a
dependency: ``pip install clarabel``), over every interval or over an active set, with its default tolerances
or with 1e-12 ones, after ``full`` and after ``warm``: the largest position difference between the two, the
error against the truth and the CPU of both stages.

With ``--cubic-rule``, instead: a tie-break for the case where a cubic fits. Then the LP's optimal face is
exactly the set of cubics inside every interval, and the rule takes the one nearest the interval midpoints (a QP
in the cubic's four coefficients, HiGHS), which is unique whatever solved the LP. On target-1 passes (seeds 1-5)
it prints the pass MACs of robust, field and frequency (field stages) with ``full`` and ``warm``, without and
with the rule (the rule patched into the fit here, not in the product), the rule's position error against the
truth, its CPU per record, and the AUC of the pass MAC (robust, frequency) over 30 intact and 30 seized
passes without and with it.

    .venv/bin/python bench/position_fit_truth.py [--cubic | --clarabel | --cubic-rule]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import highspy
from frequency_statistic import TARGET1
from scipy import sparse

from bridge_monitor.estimation import synchronisation as sync
from bridge_monitor.simulation import simulate
from bridge_monitor.simulation.scenario import load_scenario
from bridge_monitor.simulation.sensors import SensorModel
from bridge_monitor.studies.bound import lateral_overrides

KNOTS = 0.1
CASES = [("target 1, seed 1", "intact", lateral_overrides(0.02, TARGET1), 1),
         ("target 1, seed 2", "intact", lateral_overrides(0.02, TARGET1), 2),
         ("realistic", "realistic", [], None),
         ("intact, +-2 % speed", "intact", ["convoy.speed_variation.amplitude=0.02"], None)]
FIT_NAMES = ("lsq", "full", "warm", "nearest", "tie/full", "tie/warm")


def _counted(result, sensors, seed: int, vehicle: int) -> np.ndarray:
    """What vehicle ``vehicle``'s counter counts before it floors (as ``SensorModel.apply``): the true distance
    times its wheel scale, or with scale drift or slip ``counted_distance``."""
    position = np.asarray(result.truth.position[vehicle], dtype=float)
    if sensors.wheel_circumference_error and not (sensors.scale_drift or sensors.slip):
        return position * sensors.wheel_scale(seed, vehicle)
    if sensors.odometry_active:
        clean = result.clean_pass_data.vehicles[vehicle]
        return sensors.counted_distance(clean.stamps, position, clean.speed, seed, vehicle)[0]
    return position


def _case(name: str, overrides, seed):
    """(the simulation of a case's pass, or of pass ``seed`` of it; its SensorModel; its noise seed)."""
    sc = load_scenario(name, overrides)
    base = simulate(sc)
    r = base if seed is None else base.result_for_seed(seed)
    return r, SensorModel.from_scenario(sc), r.scenario["sensors.noise_seed"]


def _feasible_records(r, sensors, noise_seed):
    """(vehicle, stamps, counts, q, least-squares positions, truth) of each record ``auto`` fits by set membership."""
    for i, v in enumerate(r.pass_data.vehicles):
        t, d = np.asarray(v.stamps, dtype=float), np.asarray(v.distance, dtype=float)
        how, q, _, lsq = sync._decide(t, d, KNOTS, "auto")
        if how == "feasible":
            yield i, t, d, q, lsq, _counted(r, sensors, noise_seed, i)


def _matrices(t):
    j, w, n_coef = sync._uniform_cubic_basis(t, KNOTS)
    n = len(t)
    basis = sparse.csr_array((w.ravel(), (np.repeat(np.arange(n), 4), (j[:, None] + np.arange(4)).ravel())),
                             shape=(n, n_coef))
    stencil = [(-1.0) ** (4 - k) * math.comb(4, k) for k in range(5)]
    return basis, sparse.diags_array(stencil, offsets=list(range(5)), shape=(n_coef - 4, n_coef))


def _qp(n_free, n_zero, hessian, linear, rows, lo, hi, intervals, ilo, ihi, first, tol=1e-9, rounds=30):
    """min 1/2 x'Hx + g'x over columns [n_free free, n_zero >= 0] with ``rows`` always and the ``intervals``
    rows as an active set from ``first``: (x, rounds) or (None, HiGHS's status)."""
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    inf = highspy.kHighsInf
    n_col = n_free + n_zero
    h.addVars(n_col, np.r_[np.full(n_free, -inf), np.zeros(n_zero)], np.full(n_col, inf))
    h.changeColsCost(n_col, np.arange(n_col, dtype=np.int32), linear)
    tri = sparse.tril(sparse.csc_array(hessian), format="csc")
    hess = highspy.HighsHessian()
    hess.dim_, hess.format_ = n_col, highspy.HessianFormat.kTriangular
    hess.start_, hess.index_, hess.value_ = tri.indptr.astype(np.int32), tri.indices.astype(np.int32), tri.data
    h.passHessian(hess)

    def add(a, rlo, rhi):
        a = sparse.csr_array(a)
        h.addRows(a.shape[0], np.where(np.isinf(rlo), -inf, rlo), rhi, a.nnz, a.indptr[:-1].astype(np.int32),
                  a.indices.astype(np.int32), a.data)

    if rows is not None:
        add(rows, lo, hi)
    act = first.copy()
    new = np.flatnonzero(act)
    for r in range(rounds):
        if len(new):
            add(intervals[new], ilo[new], ihi[new])
        h.run()
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return None, h.getModelStatus()
        x = np.asarray(h.getSolution().col_value)
        y = intervals @ x
        new = np.flatnonzero(((y < ilo - tol) | (y > ihi + tol)) & ~act)
        if not len(new):
            return x, r + 1
        act[new] = True
    return x, rounds


def _nearest(basis, lo, hi, target):
    """The spline inside every interval nearest ``target`` (count units): coefficients or None."""
    first = (target < lo - 1e-9) | (target > hi + 1e-9)
    x, _ = _qp(basis.shape[1], 0, basis.T @ basis, -(basis.T @ target), None, None, None, basis, lo, hi, first)
    return x


def _face(basis, diff, target, c1):
    """The second stage's parts over columns [c, s]: the LP optimum c1's total |4th difference| J*, the rows
    |diff c| <= s (``synchronisation.ranged_lp``'s first rows) and sum s (bounded by J* + slack by the caller),
    and the objective 1/2 |B c - target|^2 as (Hessian, linear term)."""
    n_coef, rows = basis.shape[1], diff.shape[0]
    none = np.zeros(0)
    smooth = sparse.vstack([sync.ranged_lp(diff, basis[:0], none, none)[0],
                            sparse.hstack([sparse.csr_array((1, n_coef)), sparse.csr_array(np.ones((1, rows)))])])
    hessian = sparse.block_diag([basis.T @ basis, sparse.csc_array((rows, rows))], format="csc")
    return float(np.abs(diff @ c1).sum()), smooth, hessian, np.r_[-(basis.T @ target), np.zeros(rows)]


def _tie(basis, diff, lo, hi, target, c1, slack=1e-6):
    """Among the splines within ``slack`` of the LP optimum c1's total |4th difference|, the nearest ``target``."""
    n_coef, rows = basis.shape[1], diff.shape[0]
    j_star, smooth, hessian, linear = _face(basis, diff, target, c1)
    wide = sparse.hstack([basis, sparse.csr_array((basis.shape[0], rows))], format="csr")
    y1 = basis @ c1
    first = (y1 < lo + 1e-6) | (y1 > hi - 1e-6)
    first[::sync.ACTIVE_SET_STRIDE] = True
    x, status = _qp(n_coef, rows, hessian, linear, smooth, np.full(2 * rows + 1, -np.inf),
                    np.r_[np.zeros(2 * rows), j_star + slack], wide, lo, hi, first)
    return (None, status) if x is None else (x[:n_coef], j_star)


def _cubic_fits(t, d, q) -> bool:
    """Whether a cubic polynomial in time lies inside every count interval [d, d + q] (to HiGHS's tolerance)."""
    from scipy.optimize import linprog

    v = np.vander((t - t[0]) / (t[-1] - t[0]), 4, increasing=True)
    lo = (d - d[0]) / q
    res = linprog(np.zeros(4), A_ub=np.vstack([v, -v]), b_ub=np.r_[lo + 1.0, -lo], bounds=[(None, None)] * 4,
                  method="highs")
    return res.status == 0


def cubic_table() -> None:
    from position_fit_options import CASES as VARYING

    cases = [(f"target 1, seed {s}", "intact", lateral_overrides(0.02, TARGET1), s) for s in (1, 2, 3)]
    cases += [(" ".join([name, *over]), name, over, None) for name, over in VARYING]
    for label, name, overrides, seed in cases:
        base = simulate(load_scenario(name, overrides))
        r = base if seed is None else base.result_for_seed(seed)
        cells = []
        for v in r.pass_data.vehicles:
            t, d = np.asarray(v.stamps, dtype=float), np.asarray(v.distance, dtype=float)
            how, q, _, _ = sync._decide(t, d, KNOTS, "auto")
            if how != "feasible":
                cells.append("least squares")
                continue
            full, _ = sync.fit_positions(t, d, KNOTS, "feasible", "full")
            warm, _ = sync.fit_positions(t, d, KNOTS, "feasible", "warm")
            t0 = time.process_time()
            fits = _cubic_fits(t, d, q)
            cpu = time.process_time() - t0
            cells.append(f"cubic fits {'yes' if fits else 'no'} ({cpu * 1e3:.0f} ms), full - warm "
                         f"{np.abs(full - warm).max():.1e} m")
        print(f"{label}: " + "; ".join(cells), flush=True)


def _tie_ipm(basis, diff, lo, hi, target, c1, tight: bool, active: bool, slack=1e-6, tol=1e-9):
    """The second stage by Clarabel after the first stage's c1: over every interval, or over the intervals c1
    nearly binds (and every ACTIVE_SET_STRIDE-th) with the violated ones added until none is."""
    import clarabel

    n_coef, rows = basis.shape[1], diff.shape[0]
    j_star, smooth, hessian, linear = _face(basis, diff, target, c1)
    hess = sparse.csc_matrix(sparse.triu(hessian, format="csc"))  # Clarabel takes the upper triangle
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    if tight:
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-12
        settings.tol_ktratio, settings.max_iter = 1e-10, 400
    y1 = basis @ c1
    act = np.ones(len(lo), dtype=bool) if not active else (y1 < lo + 1e-3) | (y1 > hi - 1e-3)
    act[::sync.ACTIVE_SET_STRIDE] = True
    for _ in range(20):
        idx = np.flatnonzero(act)
        zero = sparse.csr_array((len(idx), rows))
        a = sparse.csc_matrix(sparse.vstack([smooth, sparse.hstack([basis[idx], zero]),
                                             sparse.hstack([-basis[idx], zero])]))
        b = np.r_[np.zeros(2 * rows), j_star + slack, hi[idx], -lo[idx]]
        sol = clarabel.DefaultSolver(hess, linear, a, b, [clarabel.NonnegativeConeT(a.shape[0])], settings).solve()
        c = np.asarray(sol.x[:n_coef])
        y = basis @ c
        new = ((y < lo - tol) | (y > hi + tol)) & ~act
        if not new.any():
            return c, str(sol.status)
        act |= new
    return c, "rounds"


def clarabel_table() -> None:
    try:
        import clarabel  # noqa: F401
    except ImportError:
        sys.exit("--clarabel needs the clarabel package (pip install clarabel)")
    cases = CASES + [("field", "field", [], None),
                     ("intact 13 m/s +-2 %", "intact", ["convoy.speed_variation.amplitude=0.02", "convoy.speed=13"],
                      None)]
    variants = [(rows, tight) for rows in ("every interval", "active set") for tight in (False, True)]
    for label, name, overrides, seed in cases:
        print(f"{label}:", flush=True)
        out: dict = {v: {"err": [], "cpu": 0.0, "spread": 0.0, "status": set()} for v in variants}
        for _, t, d, q, lsq, truth in _feasible_records(*_case(name, overrides, seed)):
            basis, diff = _matrices(t)
            lo, target = (d - d[0]) / q, (lsq - d[0]) / q
            for rows, tight in variants:
                got = {}
                for first in ("full", "warm"):
                    t0 = time.process_time()
                    c1 = (sync._interval_lp(diff, basis, lo, lo + 1.0) if first == "full"
                          else sync._warm_active_set_lp(diff, basis, lo, lo + 1.0, target, 1.0))
                    c2, status = _tie_ipm(basis, diff, lo, lo + 1.0, target, c1, tight, rows == "active set")
                    o = out[rows, tight]
                    o["cpu"] += time.process_time() - t0
                    o["status"].add(status)
                    got[first] = basis @ c2 * q + d[0]
                    o["err"].append(got[first] - truth)
                o["spread"] = max(o["spread"], float(np.abs(got["full"] - got["warm"]).max()))
        for (rows, tight), o in out.items():
            e = np.concatenate(o["err"])
            print(f"  {rows:14s} {'1e-12' if tight else 'default'} tolerances: after full / after warm differ by "
                  f"{o['spread']:.1e} m; error rms {np.sqrt(np.mean(e ** 2)) * 1e6:6.1f} um; CPU of both stages, "
                  f"both firsts {o['cpu'] * 1e3:6.0f} ms; Clarabel {sorted(o['status'])}", flush=True)


def _nearest_cubic(basis, lo, hi):
    """Coefficients of the cubic nearest the interval midpoints among the cubics inside every interval
    [lo, hi] (metres), or None if no cubic fits: a QP in the cubic's four coefficients (HiGHS), in counts."""
    q = float(np.median(hi - lo))
    n_coef = basis.shape[1]
    # a cubic's B-spline coefficients on uniform knots are a cubic in the coefficient index
    poly = np.vander(np.arange(n_coef) / (n_coef - 1), 4, increasing=True)
    design = np.asarray(basis @ poly)
    lo_c, hi_c = lo / q, hi / q
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    inf = highspy.kHighsInf
    h.addVars(4, np.full(4, -inf), np.full(4, inf))
    h.changeColsCost(4, np.arange(4, dtype=np.int32), -(design.T @ (0.5 * (lo_c + hi_c))))
    tri = sparse.csc_array(np.tril(design.T @ design))
    hess = highspy.HighsHessian()
    hess.dim_, hess.format_ = 4, highspy.HessianFormat.kTriangular
    hess.start_, hess.index_, hess.value_ = tri.indptr.astype(np.int32), tri.indices.astype(np.int32), tri.data
    h.passHessian(hess)
    rows = sparse.csr_array(design)
    h.addRows(rows.shape[0], lo_c, hi_c, rows.nnz, rows.indptr[:-1].astype(np.int32), rows.indices.astype(np.int32),
              rows.data)
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    return poly @ np.asarray(h.getSolution().col_value) * q


def cubic_rule_table() -> None:
    import dataclasses

    from bridge_monitor.estimation import methods

    stats = {"cubic": 0, "lp": 0, "cpu": 0.0}
    plain = (sync._interval_lp, sync._warm_active_set_lp)

    def with_rule(solve):
        def solve_or_cubic(diff, basis, lo, hi, *rest):
            t0 = time.process_time()
            coef = _nearest_cubic(basis, lo, hi)
            stats["cpu"] += time.process_time() - t0
            stats["cubic" if coef is not None else "lp"] += 1
            return coef if coef is not None else solve(diff, basis, lo, hi, *rest)
        return solve_or_cubic

    def rule(on: bool) -> None:
        sync._interval_lp, sync._warm_active_set_lp = (with_rule(plain[0]), with_rule(plain[1])) if on else plain

    sc = load_scenario("intact", lateral_overrides(0.02, TARGET1))
    base = simulate(sc.with_overrides({"sensors.noise_seed": 1}))
    results = [base.result_for_seed(s) for s in range(1, 6)]
    config = sc.estimator_config()
    sensors = SensorModel.from_scenario(sc)
    errors: dict = {"full": [], "warm": [], "rule": []}
    for r in results:
        noise_seed = r.scenario["sensors.noise_seed"]
        for _, t, d, _, _, truth in _feasible_records(r, sensors, noise_seed):
            for name, solver, on in (("full", "full", False), ("warm", "warm", False), ("rule", "full", True)):
                rule(on)
                errors[name].append(sync.fit_positions(t, d, KNOTS, "feasible", solver)[0] - truth)
            rule(False)
    print("position error against the truth, target-1 passes 1-5: " + ", ".join(
        f"{k} {np.sqrt(np.mean(np.concatenate(e) ** 2)) * 1e6:.1f} um rms" for k, e in errors.items()))
    stats.update(cubic=0, lp=0, cpu=0.0)
    for method in ("robust", "field", "frequency"):
        macs = {}
        for on in (False, True):
            rule(on)
            for solver in ("full", "warm"):
                c = dataclasses.replace(config, method=method, position_solver=solver)
                c = c.with_settings({"frequency.stages": "field"}) if method == "frequency" else c
                runs = [methods.create(c).run(r.pass_data) for r in results]
                macs[on, solver] = np.array([a.mac_mean if a.valid else np.nan for a in runs])
        rule(False)
        without = np.nanmax(np.abs(macs[False, "full"] - macs[False, "warm"]))
        with_it = np.nanmax(np.abs(macs[True, "full"] - macs[True, "warm"]))
        moved = np.nanmax(np.abs(macs[True, "full"] - macs[False, "full"]))
        print(f"{method}: largest |MAC(full) - MAC(warm)| {without:.1e} without the rule, {with_it:.1e} with it; "
              f"the rule moves full's MACs by up to {moved:.1e}")
    print(f"the rule's QP: a cubic fitted {stats['cubic']} of {stats['cubic'] + stats['lp']} LPs' intervals; "
          f"CPU {stats['cpu'] / max(stats['cubic'] + stats['lp'], 1) * 1e3:.1f} ms per LP")
    # does the rule change detection? AUC of the pass MAC, 30 intact against 30 seized target-1 passes
    drawn = {}
    for state in ("intact", "support_fixed"):
        s_sc = load_scenario(state, lateral_overrides(0.02, TARGET1))
        s_base = simulate(s_sc.with_overrides({"sensors.noise_seed": 100}))
        drawn[state] = [s_base.result_for_seed(k).pass_data for k in range(101, 131)]
    for method in ("robust", "frequency"):
        for on in (False, True):
            rule(on)
            c = dataclasses.replace(config, method=method)
            c = c.with_settings({"frequency.stages": "field"}) if method == "frequency" else c
            got = {st: np.array([a.mac_mean for a in (methods.create(c).run(p) for p in ps) if a.valid])
                   for st, ps in drawn.items()}
            rule(False)
            seized, intact = got["support_fixed"][:, None], got["intact"][None, :]
            auc = float(np.mean((seized < intact) + 0.5 * (seized == intact)))
            print(f"{method} {'with' if on else 'without'} the rule: AUC of the pass MAC, {intact.size} intact "
                  f"against {seized.size} seized passes (seeds 101-130): {auc:.3f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    how = ap.add_mutually_exclusive_group()
    how.add_argument("--cubic", action="store_true", help="which records a cubic fits, and full - warm")
    how.add_argument("--clarabel", action="store_true", help="the second stage by an interior-point solver")
    how.add_argument("--cubic-rule", action="store_true", help="the nearest cubic where a cubic fits")
    args = ap.parse_args()
    if args.cubic_rule:
        cubic_rule_table()
        return 0
    if args.cubic:
        cubic_table()
        return 0
    if args.clarabel:
        clarabel_table()
        return 0
    for label, name, overrides, seed in CASES:
        r, sensors, noise_seed = _case(name, overrides, seed)
        errors: dict = {k: [] for k in FIT_NAMES}
        fails = {"nearest": 0, "tie": 0}
        solves = 0
        cpu = dict.fromkeys(FIT_NAMES, 0.0)
        j_m, j_counts, spread = [], [], {"full - warm": 0.0, "tie/full - tie/warm": 0.0}
        for _, t, d, q, lsq, truth in _feasible_records(r, sensors, noise_seed):
            fits = {"lsq": lsq}
            for solver in ("full", "warm"):
                t0 = time.process_time()
                fits[solver], _ = sync.fit_positions(t, d, KNOTS, "feasible", solver)
                cpu[solver] += time.process_time() - t0
            basis, diff = _matrices(t)
            lo = (d - d[0]) / q
            target = (lsq - d[0]) / q
            j_m.append(float(np.abs(diff @ sync._interval_lp(diff, basis, d - d[0], d - d[0] + q)).sum()))
            t0 = time.process_time()
            c = _nearest(basis, lo, lo + 1.0, target)
            cpu["nearest"] += time.process_time() - t0
            fits["nearest"] = lsq if c is None else basis @ c * q + d[0]
            fails["nearest"] += c is None
            for first in ("full", "warm"):
                t0 = time.process_time()
                c1 = (sync._interval_lp(diff, basis, lo, lo + 1.0) if first == "full"
                      else sync._warm_active_set_lp(diff, basis, lo, lo + 1.0, target, 1.0))
                c2, info = _tie(basis, diff, lo, lo + 1.0, target, c1)
                cpu[f"tie/{first}"] += time.process_time() - t0
                solves += 1
                if c2 is None:
                    fails["tie"] += 1
                    c2 = c1
                else:
                    j_counts.append(info)
                fits[f"tie/{first}"] = basis @ c2 * q + d[0]
            for k, x in fits.items():
                errors[k].append(x - truth)
            spread["full - warm"] = max(spread["full - warm"], float(np.abs(fits["full"] - fits["warm"]).max()))
            spread["tie/full - tie/warm"] = max(spread["tie/full - tie/warm"],
                                                float(np.abs(fits["tie/full"] - fits["tie/warm"]).max()))
        q = sync.lattice_step(np.asarray(r.pass_data.vehicles[0].distance))
        print(f"{label}: {len(errors['lsq'])} set-membership records, counts {q * 1e3:g} mm; LP optimum "
              f"{min(j_m):.1e}-{max(j_m):.1e} m (HiGHS tolerances 1e-7), in counts "
              f"{min(j_counts, default=math.nan):.1e}-{max(j_counts, default=math.nan):.1e}; "
              f"HiGHS QP failures: nearest {fails['nearest']} of "
              f"{len(errors['lsq'])}, tie {fails['tie']} of {solves}")
        for k in FIT_NAMES:
            e = np.concatenate(errors[k])
            print(f"  {k:9s} error rms {np.sqrt(np.mean(e ** 2)) * 1e6:7.1f} um, max {np.abs(e).max() * 1e6:7.1f} um"
                  + (f", CPU {cpu[k] * 1e3:6.1f} ms" if k != "lsq" else ""))
        print("  largest position difference: " + ", ".join(f"{k} {v:.1e} m" for k, v in spread.items()),
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
