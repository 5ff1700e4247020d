"""Many bags -> assessment records: serially, in a process pool, or on a dask.distributed cluster (core).

A task is one bag. The worker reads it, cuts its passes (the sync node's assembler, as ``assess``),
assesses each against its bridge's baseline and returns a ``BagResult``: the records, the refused
crossings, or one line saying why the bag could not be assessed. Workers never write anything; the
caller (one process) is the only writer of the history. Results come back in the order of the bag
list whatever order the workers finish in (``in_order``), so the records, the history and its alarm
changes are the same for every way of running. docs/fleet.md.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import multiprocessing
import os
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from bridge_monitor import safe_input
from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.records.record import DEFAULT_BRIDGE_ID, AssessmentRecord

if TYPE_CHECKING:  # the estimation code is imported by the workers, not to print --help
    from bridge_monitor.assessing.assessor import Assessor

if TYPE_CHECKING:
    from bridge_monitor.estimation.baseline import Baseline
    from bridge_monitor.route import Route

#: Bytes read from the head and from the tail of each file of a bag for its identity.
IDENTITY_BYTES = 64 * 1024
#: Files of a bag folder taken into its identity (a bag has metadata.yaml and a few storage files).
IDENTITY_MAX_FILES = 1000
#: Environment that keeps numpy's BLAS/OpenMP at one thread in each worker process.
ONE_THREAD_ENV = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                                   "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")}


@dataclass(frozen=True)
class BridgeSetup:
    """How one bridge's passes are judged, as sent to the workers (each makes it an ``assessor.BridgeSetup``).
    ``bridge_id`` None: the bags' own bridge (no route)."""

    bridge_id: str | None
    baseline: Baseline | None  # None for the sines
    threshold: float
    pairing: str = "index"
    modes: int | None = None  # the route's expected mode count


@dataclass(frozen=True)
class FleetSpec:
    """Everything a worker needs besides the bag path (picklable, sent once per worker)."""

    method: str
    bridges: tuple[BridgeSetup, ...]
    default_bridge_id: str = DEFAULT_BRIDGE_ID
    route: Route | None = None  # None: bags with this project's metadata
    vehicles: int | None = None
    topic_map: tuple = ()  # ((vehicle, kind), topic) pairs
    frames: tuple = ()  # (key, template) pairs
    estimation: tuple = ()  # (field, value) pairs of the other EstimatorConfig fields given (--estimation)

    def settings_key(self) -> str:
        """16 hex digits naming what a bag's records depend on besides the bag: package version, method,
        baselines, thresholds, pairing, route, topics and frames (part of the resume key)."""
        bridges = [{"id": b.bridge_id, "baseline": getattr(b.baseline, "source", None),
                    "baseline_id": getattr(b.baseline, "id", None), "threshold": b.threshold,
                    "pairing": b.pairing, "modes": b.modes} for b in self.bridges]
        from bridge_monitor import __version__

        doc = {"version": __version__, "method": self.method, "bridges": bridges,
               "default_bridge_id": self.default_bridge_id,
               "route": asdict(self.route) if self.route is not None else None, "vehicles": self.vehicles,
               "topic_map": [list(k) + [t] for k, t in self.topic_map], "frames": list(self.frames)}
        if self.estimation:  # absent when none is given: resume keys of earlier runs stay valid
            doc["estimation"] = [list(pair) for pair in self.estimation]
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Refusal:
    bridge_id: str
    sequence: int
    reason: str


@dataclass(frozen=True)
class BagResult:
    """What one bag gave. ``error`` (one line) when it could not be assessed; then nothing else is set."""

    bag: str
    records: tuple[AssessmentRecord, ...] = ()
    refused: tuple[Refusal, ...] = ()
    warnings: tuple[str, ...] = ()
    error: str | None = None
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return self.error is None


# -- one bag ----------------------------------------------------------------------------------------

_ASSESSORS: dict[str, Assessor] = {}  # settings key -> its Assessor, per process


def assessor(spec: FleetSpec) -> Assessor:
    """The spec's Assessor (one per process for the current spec; unsigned records: the caller signs them)."""
    key = spec.settings_key()
    if key not in _ASSESSORS:
        from bridge_monitor.assessing.assessor import Assessor, BridgeSetup
        from bridge_monitor.estimation import EstimatorConfig

        _ASSESSORS.clear()  # one run's spec at a time
        given = dict(spec.estimation)
        setups = {b.bridge_id: BridgeSetup(EstimatorConfig.from_mapping(
            given | {"method": spec.method, "pairing": b.pairing, "threshold": b.threshold}), b.baseline, b.modes)
                  for b in spec.bridges}
        _ASSESSORS[key] = Assessor(setups, spec.route, default_bridge_id=spec.default_bridge_id)
    return _ASSESSORS[key]


def _read(path: str, spec: FleetSpec):
    from bridge_monitor.estimation import EstimatorConfig
    from bridge_monitor.rosbag_io import BagError, read_bag_passes

    res = read_bag_passes(path, spec.vehicles, route=spec.route, topic_map=dict(spec.topic_map) or None,
                          frames=dict(spec.frames) or None,
                          estimator_config=EstimatorConfig.from_mapping(
                              dict(spec.estimation) | {"method": spec.method}))
    if not res.passes:
        why = res.refused[0].reason if res.refused else "no vehicle crossed the bridge"
        raise BagError(f"{path}: no complete pass ({why})")
    warnings = (f"{path}: bag damaged, read what was readable: {res.stopped}",) if res.stopped else ()
    refused = tuple(Refusal(o.bridge_id or spec.default_bridge_id, o.sequence, o.reason) for o in res.refused)
    return res.passes, refused, warnings


def _one_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def assess_bag(path: str, spec: FleetSpec) -> BagResult:
    """Assess every pass of one bag; never raises (a bag that fails gives its reason in one line)."""
    t0 = time.perf_counter()
    try:
        passes, refused, warnings = _read(path, spec)
        judge = assessor(spec)  # judged as the estimator node judges (assessing/assessor.py)
        records = tuple(judge.assess(p).record for p in passes)
    except BridgeMonitorError as exc:
        return BagResult(path, error=_one_line(exc), seconds=time.perf_counter() - t0)
    except Exception as exc:  # damage the readers did not foresee: this bag fails, the run goes on
        return BagResult(path, error=f"{path}: {type(exc).__name__}: {_one_line(exc)}",
                         seconds=time.perf_counter() - t0)
    return BagResult(path, records, refused, warnings, seconds=time.perf_counter() - t0)


# -- bag lists and identities -----------------------------------------------------------------------

def expand_bags(paths: Iterable) -> list[str]:
    """Bags and folders of bags -> bag paths, in the order given (a folder's bags sorted by name), once each."""
    from bridge_monitor.rosbag_io.reader import bag_paths

    out: dict[str, None] = {}  # an ordered set
    for p in paths:
        for b in bag_paths(p):
            out.setdefault(str(b), None)
    return list(out)


def _bag_files(path: Path) -> list[Path]:
    if safe_input.path_kind(path) == "file":
        return [path]
    files = (f for f in sorted(path.rglob("*")) if safe_input.path_kind(f) == "file")
    return list(itertools.islice(files, IDENTITY_MAX_FILES))


def bag_identity(path) -> str | None:
    """32 hex digits naming a bag by its content, wherever it lies: SHA-256 over each of its files' name
    (within the bag), size, first and last ``IDENTITY_BYTES``. None when the bag cannot be read."""
    path = Path(path)
    h = hashlib.sha256()
    try:
        files = _bag_files(path)
        for f in files:
            size = f.stat().st_size
            with f.open("rb") as fh:
                head = fh.read(IDENTITY_BYTES)
                fh.seek(max(size - IDENTITY_BYTES, 0))
                tail = fh.read(IDENTITY_BYTES)
            rel = f.name if f == path else str(f.relative_to(path))
            h.update(f"{rel}\0{size}\0".encode() + head + tail)
    except OSError:
        return None
    return h.hexdigest()[:32] if files else None


# -- running many bags ------------------------------------------------------------------------------

@contextmanager
def one_thread_env():
    """ONE_THREAD_ENV in os.environ while worker processes are started (they read it when numpy loads)."""
    saved = {k: os.environ.get(k) for k in ONE_THREAD_ENV}
    os.environ.update(ONE_THREAD_ENV)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


_WORKER_SPEC: FleetSpec | None = None


def _init_worker(spec: FleetSpec) -> None:
    global _WORKER_SPEC
    _WORKER_SPEC = spec


def _assess_in_worker(path: str) -> BagResult:
    assert _WORKER_SPEC is not None, "_init_worker sets the spec in every worker before its first task"
    return assess_bag(path, _WORKER_SPEC)


def _serial(paths: list[str], spec: FleetSpec) -> Iterator[tuple[int, BagResult]]:
    for i, p in enumerate(paths):
        yield i, assess_bag(p, spec)


def _pool(paths: list[str], spec: FleetSpec, jobs: int) -> Iterator[tuple[int, BagResult]]:
    """A spawn-started process pool (no state inherited from the parent, one BLAS thread per worker)."""
    from concurrent.futures.process import BrokenProcessPool

    pool = ProcessPoolExecutor(max_workers=min(jobs, len(paths)), mp_context=multiprocessing.get_context("spawn"),
                               initializer=_init_worker, initargs=(spec,))
    try:
        with one_thread_env():  # the workers start while the first tasks are submitted
            pending = {pool.submit(_assess_in_worker, p): i for i, p in enumerate(paths)}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                i = pending.pop(fut)
                try:
                    yield i, fut.result()
                except BrokenProcessPool:
                    yield i, BagResult(paths[i], error=f"{paths[i]}: a worker process died (out of memory?) "
                                                       "while this bag was in the pool")
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(paths: list[str], spec: FleetSpec, client) -> Iterator[tuple[int, BagResult]]:
    """The same tasks on a dask.distributed cluster: ``client`` is a ``distributed.Client``."""
    from distributed import as_completed

    shared = client.scatter(spec, broadcast=True)
    futures = client.map(assess_bag, paths, spec=shared, pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    try:
        for fut in as_completed(futures, loop=client.loop):
            i = index[fut.key]
            try:
                yield i, fut.result()
            except Exception as exc:  # a worker lost with the task, a task the scheduler gave up on
                yield i, BagResult(paths[i], error=f"{paths[i]}: dask task failed: {type(exc).__name__}: "
                                                   f"{_one_line(exc)}")
    finally:
        client.cancel(futures)


def in_order(results: Iterable[tuple[int, BagResult]], on_done=None) -> Iterator[BagResult]:
    """(index, result) pairs in any order -> results in index order, each as soon as all before it are in.
    ``on_done(result)`` is called as each one arrives (a progress bar)."""
    waiting: dict[int, BagResult] = {}
    nxt = 0
    for i, r in results:
        if on_done is not None:
            on_done(r)
        waiting[i] = r
        while nxt in waiting:
            yield waiting.pop(nxt)
            nxt += 1


def assess_bags(paths: list[str], spec: FleetSpec, *, jobs: int = 1, client=None,
                on_done=None) -> Iterator[BagResult]:
    """Every bag's BagResult, in the order of ``paths``: in this process (jobs 1), a pool of ``jobs``
    processes, or on the dask cluster of ``client``."""
    paths = [str(p) for p in paths]
    if not paths:
        return iter(())
    if client is not None:
        pairs = _dask(paths, spec, client)
    elif jobs > 1 and len(paths) > 1:
        pairs = _pool(paths, spec, jobs)
    else:
        pairs = _serial(paths, spec)
    return in_order(pairs, on_done)


@dataclass(frozen=True)
class FleetTotals:
    """A run's counts: bags, assessed, skipped (stored before), failed; their passes, the invalid and the
    refused ones; the wall time [s] and each failed bag's reason."""

    bags: int
    assessed: int
    skipped: int
    failed: int
    passes: int
    invalid: int
    refused: int
    seconds: float
    failures: tuple[str, ...]

    @classmethod
    def of(cls, results: Iterable[BagResult | None], seconds: float) -> FleetTotals:
        """The totals of each bag's result (None: skipped) in a run of ``seconds``."""
        every = list(results)
        done = [r for r in every if r is not None]
        records = [x for r in done for x in r.records]
        return cls(len(every), sum(r.ok for r in done), len(every) - len(done), sum(not r.ok for r in done),
                   len(records), sum(not x.valid for x in records), sum(len(r.refused) for r in done), seconds,
                   tuple(r.error for r in done if r.error is not None))

    @property
    def passes_per_second(self) -> float | None:
        return self.passes / self.seconds if self.seconds > 0 and self.passes else None

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("bags", "assessed", "skipped", "failed", "passes", "invalid", "refused",
                                           "seconds")}
        return d | {"passes_per_second": self.passes_per_second}
