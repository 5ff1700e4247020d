"""Synchronisation by position: smooth positions from quantised tire counts, crossings, resampling.

Each vehicle's position comes from its own tire-count distance, never from time x speed.
Counts are floored to the counter resolution q, so count = x_true - e with e in [0, q).
The position is a least-squares cubic spline of the counts against time (knots every
``knot_spacing`` seconds: it averages the quantisation and follows +-2 % speed changes),
which estimates x_true - mean(e). The floor bias mean(e) is then estimated as the largest
count-minus-fit residual (residual = mean(e) - e_k, largest where e_k ~ 0), clipped to
[0, q]; q is inferred from the lattice the counts lie on (0 for continuous counts). This
is right both when the speed dithers the counts through the lattice (bias ~ q/2) and when
the vehicle advances an exact number of counts per sample (constant e, e.g. 0 when the
counts start on the lattice): a fixed q/2 would be up to q/2 wrong there, and Step 3
amplifies millimetre position errors (kappa ~ 100-400).

Wherever v dt is close to a whole number of counts the floor error barely changes for a while,
and least squares follows its local mean, not its global one: up to q/2 wrong there (0.7 mm at
1 mm counts and 12 m/s +-2 %, several mm at 1 cm). ``method='auto'`` then uses the
set-membership fit instead: the cubic spline with the smallest total |4th difference| of its
coefficients (least change of jerk) that keeps every sample inside its count interval
[count, count + q], a linear programme (HiGHS), then centred where the count intervals pin it
(see _feasible_positions). Every sample's interval holds, so where they are narrow they pin the
position locally, which one global bias cannot. 'auto' chooses it for dithering counts (per-sample
steps that vary; q >= FEASIBLE_MIN_STEP) whose least-squares fit violates the count intervals
(its residuals span more than q + FEASIBLE_MIN_STEP): a varying speed, 1 mm and 1 cm alike. At a
constant speed (a periodic dither such as 7.5 or 12.5 counts per sample, or a well-mixed one)
least squares is consistent with every interval and its error is constant in time, and it is
kept: there the band is wide and an LP vertex wanders in it (12.5 m/s, 5 mm counts: MAC 0.61
against 0.9999 with least squares). The set-membership fit falls back to least squares, and
says so, when the intervals are infeasible.

The pipeline fits over the crop plus FIT_EXTENSION_S of samples before it (fit_crop), so that the
spline's end effects fall outside the positions that are used. After the crop it extends the fit
only for the set-membership fit, whose end effects matter (up to 0.1 mm over the last 0.05 s at
1 mm counts); least squares at a constant speed has none worth the wait (MACs within 0.004 with
and without over 24 constant-speed cases, docs/estimation.md). The choice is made on the samples
up to the crop's end, so the sync node can tell, when a vehicle reaches its crop end, whether the
estimator needs more of it (exit_extension_needed): for least squares the MAC latency is then the
crop margin over the speed, not that plus 0.5 s.

Information limit: how well the counts determine what Step 2 needs, the position difference
X(t + tau) - X(t) between leader and follower, is the width of the set of splines that satisfy
every count interval (docs/estimation.md): ~0.05 mm at 1 mm counts, 0.3-0.5 mm and up to
9 mm near v dt = q at 1 cm counts and 10 m/s +-2 %. Roughness cancellation needs ~0.01 mm.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from bridge_monitor import memo

if TYPE_CHECKING:
    from scipy.interpolate import CubicSpline

# scipy is imported in the functions that use it: the estimator's configuration imports POSITION_METHODS from here,
# and loading a scenario or printing `bridge-monitor --help` needs no scipy.optimize.

#: Below this a lattice step is treated as "continuous counts" [m].
_MIN_STEP = 1e-6

#: method='auto': counts finer than this [m] stay least squares (within q/2 = 5 um, which Step 2 tolerates; a 1 um
#: band can be tighter than the spline's own approximation error). Also the tolerance on the count intervals
#: within which a least-squares fit counts as consistent with them.
FEASIBLE_MIN_STEP = 1e-5

#: The pipeline fits positions over the crop plus this much of the record on each side [s] (fit_slice).
FIT_EXTENSION_S = 0.5

POSITION_METHODS = ("auto", "lsq", "feasible")

#: The set-membership fit minimises the total |difference of this order| of the spline coefficients.
SMOOTHNESS_ORDER = 4

#: Largest centring shift of the set-membership fit, in count steps (see _feasible_positions).
CENTRING_LIMIT = 0.1

#: Window of the centring room, in knot spacings.
CENTRING_WINDOW = 10

#: How the set-membership LP is solved: one LP over every count interval, the active-set loop (_active_set_lp), or
#: that loop in one HiGHS model re-solved from its last basis (_warm_active_set_lp, needs the highspy package).
POSITION_SOLVERS = ("full", "active_set", "warm")

#: The active-set loop starts with every this many-th sample (besides those near a bound).
ACTIVE_SET_STRIDE = 50

#: ... and the samples whose least-squares position is within this many count steps of a bound.
ACTIVE_SET_NEAR = 0.05

#: A position beyond its count interval by more than this [m] adds its sample to the active set.
ACTIVE_SET_TOL = 1e-9

#: Rounds of the active-set loop before it solves the whole LP instead.
ACTIVE_SET_ROUNDS = 20


def lattice_step(distance: np.ndarray, tol: float = 1e-7) -> float:
    """Counter resolution q such that every count is a multiple of q (0.0 if none is found).

    Parameters
    ----------
    distance : ndarray, shape (n,)
        Tire-count distances [m].
    tol : float
        Rounding tolerance [m].

    Returns
    -------
    float
        q [m], or 0.0 (continuous counts).
    """
    values = np.unique(np.asarray(distance, dtype=float))
    if len(values) < 2:
        return 0.0
    diffs = np.unique(np.round(np.diff(values) / tol).astype(np.int64))
    diffs = diffs[diffs > 0]
    if len(diffs) > 1000:  # far too many distinct steps: continuous counts
        return 0.0
    step = int(np.gcd.reduce(diffs))
    q = step * tol
    if q < _MIN_STEP:
        return 0.0
    # the rounding above is to tol: accept q only if every diff is a multiple of q to within tol
    ratio = np.diff(values) / q
    if np.max(np.abs(ratio - np.round(ratio))) * q > 10 * tol:
        return 0.0
    return q


def _uniform_cubic_basis(t: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Uniform cubic B-spline basis with knot spacing h from t[0]: (first coefficient index, 4 weights, n_coef)."""
    s = (t - t[0]) / h
    n_int = max(int(np.ceil(s[-1] - 1e-9)), 1)
    j = np.minimum(np.floor(s).astype(np.int64), n_int - 1)
    u = s - j
    u2, u3 = u * u, u * u * u
    w = np.stack([(1 - u) ** 3, 3 * u3 - 6 * u2 + 4, -3 * u3 + 3 * u2 + 3 * u + 1, u3], axis=1) / 6.0
    return j, w, n_int + 3


def _lsq_positions(t, d, q, j, w, n_coef):
    from scipy.linalg import cho_factor, cho_solve

    # normal equations of the banded B-spline least squares: entry (j+a, j+b) collects w_a w_b
    normal = np.zeros((n_coef, n_coef))
    rhs = np.zeros(n_coef)
    n_j = n_coef - 3  # first-coefficient indices j take values 0 .. n_coef - 4
    idx = np.arange(n_j)
    for a in range(4):
        rhs[a:a + n_j] += np.bincount(j, weights=w[:, a] * d, minlength=n_j)
        for b in range(a, 4):
            acc = np.bincount(j, weights=w[:, a] * w[:, b], minlength=n_j)
            normal[idx + a, idx + b] += acc
            if b != a:
                normal[idx + b, idx + a] += acc
    d0 = d[0]  # solve for the offset from the first count: better conditioned right-hand side
    rhs -= d0 * normal.sum(axis=1)
    try:
        coef = cho_solve(cho_factor(normal), rhs) + d0
    except np.linalg.LinAlgError as exc:
        raise ValueError("too few samples between spline knots") from exc
    x = np.sum(w * coef[j[:, None] + np.arange(4)], axis=1)
    if q == 0.0:
        return x
    return x + float(np.clip(np.max(d - x), 0.0, q))


def ranged_lp(diff, basis, lo, hi):
    """The position LP as (A, row lower, row upper, cost, column lower): variables [c, s], minimise sum s with
    |diff c| <= s and lo <= basis c <= hi, each count interval one ranged row (columns unbounded above)."""
    from scipy import sparse

    rows, n_coef = diff.shape
    eye = sparse.eye_array(rows)
    a = sparse.vstack([sparse.hstack([diff, -eye]), sparse.hstack([-diff, -eye]),
                       sparse.hstack([basis, sparse.csr_array((basis.shape[0], rows))])], format="csr")
    return (a, np.concatenate([np.full(2 * rows, -np.inf), lo]), np.concatenate([np.zeros(2 * rows), hi]),
            np.concatenate([np.zeros(n_coef), np.ones(rows)]), np.concatenate([np.full(n_coef, -np.inf),
                                                                               np.zeros(rows)]))


def _interval_lp(diff, basis, lo, hi):
    """Coefficients c minimising sum |diff c| with lo <= basis c <= hi over the rows of ``basis`` given, or None
    if infeasible: ``ranged_lp`` solved by scipy's milp with no integer variable (HiGHS, presolve off; 1.3-1.8x
    faster than linprog's two inequality rows per interval, the same optimum to 2e-8 m, ``bench/position_lp.py``).
    """
    from scipy.optimize import Bounds, LinearConstraint, milp

    a, row_lo, row_hi, cost, col_lo = ranged_lp(diff, basis, lo, hi)
    res = milp(cost, constraints=LinearConstraint(a, row_lo, row_hi), bounds=Bounds(col_lo, np.inf),
               options={"presolve": False})
    return res.x[:diff.shape[1]] if res.status == 0 else None


def _active_set_lp(diff, basis, lo, hi, start, q):
    """The LP of _interval_lp solved over a growing subset of the intervals (a cutting-plane loop).

    It starts with every ACTIVE_SET_STRIDE-th sample and the samples whose positions ``start`` (the least-squares
    fit) come within ACTIVE_SET_NEAR * q of a bound, and adds the samples the subset's optimum violates by more
    than ACTIVE_SET_TOL until none does. That optimum satisfies every interval, so it is an optimum of the whole
    LP; where the optimum is unique it is the same one (positions within 1.5e-12 m of the full LP's on 12
    fits: docs/estimation.md, 'Position-fit tail and solver'). An infeasible subset means an infeasible whole.
    """
    act = _initial_active(start, lo, hi, q)
    for _ in range(ACTIVE_SET_ROUNDS):
        idx = np.flatnonzero(act)
        coef = _interval_lp(diff, basis[idx], lo[idx], hi[idx])
        if coef is None:
            return None
        violated = _violated(basis @ coef, lo, hi, act)
        if not violated.any():
            return coef
        act |= violated
    return _interval_lp(diff, basis, lo, hi)


def _initial_active(start, lo, hi, q):
    """The active-set loop's first samples: every ACTIVE_SET_STRIDE-th, the last, and those whose positions
    ``start`` come within ACTIVE_SET_NEAR * q of a bound."""
    act = np.zeros(len(lo), dtype=bool)
    act[::ACTIVE_SET_STRIDE] = True
    act[-1] = True
    act |= (start < lo + ACTIVE_SET_NEAR * q) | (start > hi - ACTIVE_SET_NEAR * q)
    return act


def _violated(x, lo, hi, act):
    """Samples outside the active set whose positions ``x`` leave their intervals by more than ACTIVE_SET_TOL."""
    return ((x < lo - ACTIVE_SET_TOL) | (x > hi + ACTIVE_SET_TOL)) & ~act


def _warm_active_set_lp(diff, basis, lo, hi, start, q):
    """_active_set_lp's loop in one HiGHS model (highspy): each round adds the violated intervals as rows and
    re-solves from the last optimal basis, which stays dual feasible, so the dual simplex takes a few pivots
    where a fresh solve takes hundreds. The optimum meets every interval, so it is an optimum of the whole LP;
    where that is not unique it can be another vertex of the optimal face than ``full``'s (docs/estimation.md,
    'Position-fit tail and solver'). After ACTIVE_SET_ROUNDS rounds it solves the whole LP (_interval_lp)."""
    try:
        import highspy
    except ImportError:
        raise ValueError("position_solver 'warm' needs the highspy package (pip install highspy)") from None

    a, row_lo, row_hi, cost, col_lo = ranged_lp(diff, basis, lo, hi)  # smoothness rows first, then intervals
    inf = highspy.kHighsInf
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("presolve", "off")
    n_col, n_smooth = len(cost), 2 * diff.shape[0]
    h.addVars(n_col, np.where(np.isinf(col_lo), -inf, col_lo), np.full(n_col, inf))
    h.changeColsCost(n_col, np.arange(n_col, dtype=np.int32), cost)

    def add(rows, rlo, rhi):
        h.addRows(rows.shape[0], np.where(np.isinf(rlo), -inf, rlo), rhi, rows.nnz,
                  rows.indptr[:-1].astype(np.int32), rows.indices.astype(np.int32), rows.data)

    add(a[:n_smooth], row_lo[:n_smooth], row_hi[:n_smooth])
    intervals = a[n_smooth:]
    act = _initial_active(start, lo, hi, q)
    new = np.flatnonzero(act)
    for _ in range(ACTIVE_SET_ROUNDS):
        add(intervals[new], lo[new], hi[new])
        h.run()
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return None  # an infeasible subset means an infeasible whole
        coef = np.asarray(h.getSolution().col_value[:diff.shape[1]])
        violated = _violated(basis @ coef, lo, hi, act)
        if not violated.any():
            return coef
        act |= violated
        new = np.flatnonzero(violated)
    return _interval_lp(diff, basis, lo, hi)


def _feasible_positions(t, d, q, j, w, n_coef, start=None, solver="full"):
    """Least-|change of jerk| cubic spline inside the count intervals (LP), or None if infeasible.

    ``solver`` (POSITION_SOLVERS): ``full`` solves one LP over every sample; ``active_set`` (_active_set_lp) and
    ``warm`` (_warm_active_set_lp) start from ``start`` (shape (n,) [m], the least-squares positions)."""
    from scipy import sparse
    from scipy.ndimage import minimum_filter1d

    n = len(t)
    basis = sparse.csr_array((w.ravel(), (np.repeat(np.arange(n), 4), (j[:, None] + np.arange(4)).ravel())),
                             shape=(n, n_coef))
    order = SMOOTHNESS_ORDER
    rows = n_coef - order
    if rows < 1:
        return None
    stencil = [(-1.0) ** (order - k) * math.comb(order, k) for k in range(order + 1)]
    diff = sparse.diags_array(stencil, offsets=list(range(order + 1)), shape=(rows, n_coef))
    d0 = d[0]  # the LP in offsets from the first count
    lo = d - d0
    if solver == "full":
        coef = _interval_lp(diff, basis, lo, lo + q)
    else:
        loop = _warm_active_set_lp if solver == "warm" else _active_set_lp
        coef = loop(diff, basis, lo, lo + q, np.asarray(start) - d0, q)
    if coef is None:
        return None
    x = basis @ coef + d0
    # An LP optimum sits on an edge of the feasible band. Where the band is narrow (the counts pin the position),
    # centre it within the room a uniform shift has (running minima, over CENTRING_WINDOW knot spacings, of the
    # slack to the lower and upper count bounds); where it is wide (counts barely changing their phase) keep the
    # least-jerk bridge, hence the clip at CENTRING_LIMIT * q.
    win = max(round(CENTRING_WINDOW * n / max(n_coef - 3, 1)), 3)
    room_lo = minimum_filter1d(x - d, win, mode="nearest")
    room_hi = minimum_filter1d(d + q - x, win, mode="nearest")
    shift = np.clip(0.5 * (room_hi - room_lo), -CENTRING_LIMIT * q, CENTRING_LIMIT * q)
    return x + _lsq_positions(t, shift, 0.0, j, w, n_coef)


def _decide(t, d, knot_spacing, method):
    """(method to use: 'lsq' or 'feasible', q, basis, least-squares positions) for counts d at times t."""
    if method not in POSITION_METHODS:
        raise ValueError(f"unknown position method {method!r}")
    q = lattice_step(d)
    j, w, n_coef = _uniform_cubic_basis(t, knot_spacing)
    basis = (j, w, n_coef)
    if method == "lsq" or q == 0.0:
        return "lsq", q, basis, _lsq_positions(t, d, q, *basis)
    x0 = _lsq_positions(t, d, 0.0, *basis)
    resid = d - x0  # = mean(e) - e_k where least squares follows the motion
    lsq = x0 + float(np.clip(np.max(resid), 0.0, q))
    if method == "auto":
        # set membership for dithering counts (not an exact progression, which least squares follows exactly) whose
        # least-squares fit breaks the count intervals: some count_k <= x_k < count_k + q fails by more than
        # FEASIBLE_MIN_STEP, i.e. the local mean of the floor error is not the global one (a varying speed). A
        # constant speed gives a periodic or well-mixed dither, least squares is consistent and its error constant.
        dither = q >= FEASIBLE_MIN_STEP and np.ptp(np.diff(d)) > 0.5 * q
        inconsistent = np.ptp(resid) > q + FEASIBLE_MIN_STEP
        if not (dither and inconsistent):
            return "lsq", q, basis, lsq
    return "feasible", q, basis, lsq


def fit_positions(t: np.ndarray, distance: np.ndarray, knot_spacing: float, method: str = "auto",
                  solver: str = "full"):
    """Smooth position at the sample times from quantised counts (see the module docstring).

    Parameters
    ----------
    t : ndarray, shape (n,)
        Stamps [s].
    distance : ndarray, shape (n,)
        Tire-count distances [m], non-decreasing.
    knot_spacing : float
        Spline knot spacing [s].
    method : str
        ``auto``, ``lsq`` or ``feasible`` (POSITION_METHODS).
    solver : str
        How the set-membership LP is solved (POSITION_SOLVERS): ``full`` or ``active_set``.

    Returns
    -------
    (positions, how) : ndarray of shape (n,) [m] and str
        ``how`` is the method used: 'lsq', 'feasible' or 'lsq (feasible fit failed)'.

    Raises
    ------
    ValueError
        When the samples cannot support the spline (e.g. a long gap).
    """
    t = np.asarray(t, dtype=float)
    d = np.asarray(distance, dtype=float)
    if solver not in POSITION_SOLVERS:
        raise ValueError(f"unknown position solver {solver!r}")
    how, q, basis, lsq = _decide(t, d, knot_spacing, method)
    if how == "lsq":
        return lsq, "lsq"
    j, w, n_coef = basis
    x = _feasible_positions(t, d, q, j, w, n_coef, start=lsq, solver=solver)
    if x is not None:
        return x, "feasible"
    return lsq, "lsq (feasible fit failed)"


def fit_crop(stamps, distance, sl: slice, knot_spacing: float, method: str = "auto",
             extension: float = FIT_EXTENSION_S, tail: float | None = None, solver: str = "full"):
    """Positions over the crop ``sl`` of a record.

    The method is chosen on the crop plus ``extension`` s before it (exit_extension_needed). Least squares
    is fitted over that; the set-membership fit, whose end effects are tens of um over the last ~0.05 s
    (docs/estimation.md), over ``tail`` s after the crop as well.

    Parameters
    ----------
    stamps, distance : array_like, shape (n,)
        The whole record's stamps [s] and tire-count distances [m].
    sl : slice
        The crop (``crop_slice``).
    knot_spacing : float
        [s].
    method : str
        POSITION_METHODS.
    extension : float
        [s].
    tail : float, optional
        [s] after the crop for the set-membership fit (default: ``extension``).
    solver : str
        POSITION_SOLVERS.

    Returns
    -------
    (positions, how) : ndarray of shape (len(stamps[sl]),) [m] (route frame) and str

    Notes
    -----
    Inside ``memo.sharing()`` (the study runner's cases of one simulated pass) the same arguments are fitted
    once; the result depends on them alone.
    """
    stamps, distance = np.asarray(stamps, dtype=float), np.asarray(distance, dtype=float)
    key = memo.digest("fit_crop", stamps, distance, sl, knot_spacing, method, extension, tail, solver)
    return memo.recall(key, lambda: _fit_crop(stamps, distance, sl, knot_spacing, method, extension, tail, solver))


def _fit_crop(stamps, distance, sl, knot_spacing, method, extension, tail, solver):
    """fit_crop's work, on float arrays."""
    head = fit_slice(stamps, sl, extension, after=0.0)
    how, _, _, lsq = _decide(stamps[head], distance[head], knot_spacing, method)
    if how == "lsq":
        x, fsl = lsq, head
    else:
        fsl = fit_slice(stamps, sl, extension, after=tail)
        x, how = fit_positions(stamps[fsl], distance[fsl], knot_spacing, "feasible", solver)
    return x[sl.start - fsl.start:sl.stop - fsl.start], how


def exit_extension_needed(stamps, distance, sl: slice, knot_spacing: float, method: str = "auto",
                          extension: float = FIT_EXTENSION_S, tail: float | None = None) -> bool:
    """Whether fit_crop uses samples after the crop ``sl``: only the samples up to the crop's end decide,
    so the sync node can close a vehicle's window at its crop end when this is False.

    Parameters
    ----------
    stamps, distance : array_like, shape (n,)
        Stamps [s] and distances [m], at least up to the crop's end.
    sl : slice
        The crop.
    knot_spacing, method, extension, tail
        As for ``fit_crop``.

    Returns
    -------
    bool
    """
    if tail == 0:
        return False
    stamps, distance = np.asarray(stamps, dtype=float), np.asarray(distance, dtype=float)
    head = fit_slice(stamps, sl, extension, after=0.0)
    return _decide(stamps[head], distance[head], knot_spacing, method)[0] == "feasible"


def crop_slice(distance: np.ndarray, lo: float, hi: float) -> slice:
    """Samples with distance in [lo, hi] plus one sample on each side (clipped to the record).

    Parameters
    ----------
    distance : ndarray, shape (n,)
        Non-decreasing distances [m].
    lo, hi : float
        Route positions [m] (``stages.crop_bounds``).

    Returns
    -------
    slice
    """
    d = np.asarray(distance)
    i0 = int(np.searchsorted(d, lo, side="left")) - 1
    i1 = int(np.searchsorted(d, hi, side="right")) + 1
    return slice(max(i0, 0), min(i1, len(d)))


def fit_slice(stamps: np.ndarray, sl: slice, extension: float = FIT_EXTENSION_S,
              after: float | None = None) -> slice:
    """The crop ``sl`` widened by ``extension`` seconds of samples before it and ``after`` (default:
    ``extension``) seconds after it, clipped to the record.

    Parameters
    ----------
    stamps : ndarray, shape (n,)
        [s]; compared in integer nanoseconds.
    sl : slice
    extension : float
        [s] before the crop.
    after : float, optional
        [s] after it.

    Returns
    -------
    slice
    """
    # In integer nanoseconds, so that a sample exactly `extension` away is in or out on every path alike.
    t = np.round(np.asarray(stamps, dtype=float) * 1e9).astype(np.int64)
    ext = round(extension * 1e9)
    ext_after = ext if after is None else round(after * 1e9)
    i0 = int(np.searchsorted(t, t[sl.start] - ext, side="left"))
    i1 = int(np.searchsorted(t, t[sl.stop - 1] + ext_after, side="right"))
    return slice(max(min(i0, sl.start), 0), min(max(i1, sl.stop), len(t)))


def crossing_time(t: np.ndarray, x: np.ndarray, x0: float) -> float:
    """Instant [s] at which the increasing position x(t) [m] (both shape (n,)) passes x0 [m], linear between samples."""
    return float(np.interp(x0, x, t))


def position_spline(x: np.ndarray, values: np.ndarray) -> CubicSpline:
    """Cubic spline of a vehicle's signal against its own position (linear leaves roughness: docs/measured_facts.md).

    Parameters
    ----------
    x : ndarray, shape (n,)
        Increasing positions [m].
    values : ndarray, shape (..., n)
        The signal at them (e.g. u [m]).

    Returns
    -------
    scipy.interpolate.CubicSpline
        Called with positions [m].
    """
    from scipy.interpolate import CubicSpline

    return CubicSpline(x, values, axis=-1)
