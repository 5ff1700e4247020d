"""Run study cases in a process pool, with an on-disk cache so an interrupted study resumes.

A case is a top-level function and its JSON-able keyword arguments. Its cache key is the
SHA-256 of (function, arguments, code tag); the code tag hashes the sources of the core
packages, so editing the simulator or the estimator invalidates the cache by itself.
Each worker writes its result to the cache (atomically) as soon as it is done, so a
SIGKILL of the parent loses at most the cases that were running.

Cases with the same ``share`` (e.g. one simulated pass estimated by several methods) run as one task,
in one process, inside ``memo.sharing()``: what they compute alike (the simulation, the position fits)
is computed once. Each keeps its own key and cache entry, so resumption is per case as before.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import multiprocessing
import os
import shutil
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bridge_monitor import memo
from bridge_monitor.errors import BridgeMonitorError

#: Bump to invalidate every cache entry when the result format changes.
CACHE_FORMAT = 1

#: Core sources whose content is part of the code tag (paths relative to bridge_monitor/).
_TAGGED_SOURCES = ("pass_data.py", "memo.py", "config_schema.py", "simulation", "estimation",
                   "studies/cases.py")


class StudyError(BridgeMonitorError):
    """A study cannot be run as asked (unknown study, bad --jobs, unwritable --out)."""


@dataclass(frozen=True)
class Case:
    """One unit of work. ``func(**params)`` returns a list of row dicts (usually one).

    ``labels`` (the study's axes, e.g. state and speed) go into every row but not into the key. Cases with
    the same non-empty ``share`` run as one task (module docstring); it is not part of the key either, and
    must not change a result.
    """

    study: str
    name: str
    func: Callable[..., list[dict]]
    params: dict = field(default_factory=dict)
    labels: dict = field(default_factory=dict)
    share: str = ""

    @property
    def func_ref(self) -> str:
        return f"{self.func.__module__}:{self.func.__qualname__}"

    def key(self, code_tag: str) -> str:
        blob = json.dumps(
            {"func": self.func_ref, "params": self.params, "code": code_tag, "format": CACHE_FORMAT},
            sort_keys=True,
        )
        return hashlib.sha256(blob.encode()).hexdigest()[:32]


@dataclass(frozen=True)
class RunStats:
    """What ``run_cases`` did: distinct cases, how many came from the cache, were computed, failed; wall time [s]."""

    total: int
    cached: int
    computed: int
    failed: int
    seconds: float


def code_tag() -> str:
    """Hash of the package version and the core source files that determine a case's result."""
    import bridge_monitor

    root = Path(bridge_monitor.__file__).parent
    h = hashlib.sha256(bridge_monitor.__version__.encode())
    for rel in _TAGGED_SOURCES:
        p = root / rel
        files = sorted(p.rglob("*")) if p.is_dir() else [p]
        for f in files:
            if f.is_file() and f.suffix in (".py", ".yaml", ".yml") and "__pycache__" not in f.parts:
                h.update(str(f.relative_to(root)).encode())
                h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _umask() -> int:
    """The process umask (os.umask can only be read by setting it; restored at once)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_text(path: Path, text: str) -> None:
    """Write via a temporary file in the same directory and os.replace, so readers never see half a file.
    The file gets the permissions a plain open() would give (0666 less the umask), not mkstemp's 0600."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _read_cache(path: Path) -> dict | None:
    try:
        entry = json.loads(path.read_text())
    except (OSError, ValueError):
        return None  # missing or unreadable (e.g. from an older format): recompute
    return entry if isinstance(entry, dict) and "rows" in entry else None


def _jsonable(value):
    """numpy scalars and arrays -> Python (json.dumps default)."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"a case returned a {type(value).__name__}, which is not JSON-serialisable")


def _execute(func_ref: str, params: dict, cache_path: str | None) -> dict:
    """Run one case (in a worker or in-process); never raises for a failing case.

    The result goes through JSON even when not cached, so fresh and cached rows are identical.
    """
    t0 = time.perf_counter()
    cacheable = True
    try:
        module, _, qualname = func_ref.partition(":")
        func: Any = importlib.import_module(module)  # then the function named by qualname in it
        for part in qualname.split("."):
            func = getattr(func, part)
        rows = func(**params)
        if isinstance(rows, dict):
            rows = [rows]
        entry = json.loads(json.dumps({"status": "ok", "reason": "", "rows": list(rows)}, default=_jsonable))
    except BridgeMonitorError as exc:  # expected failure: an invalid pass, a bad scenario
        entry = {"status": "failed", "reason": f"{type(exc).__name__}: {exc}", "rows": [{}]}
    except Exception as exc:  # a bug or a transient problem: record it, do not cache it
        last = traceback.extract_tb(exc.__traceback__)[-1]
        where = f" at {Path(last.filename).name}:{last.lineno}"
        entry = {"status": "failed", "reason": f"{type(exc).__name__}: {exc}{where}", "rows": [{}]}
        cacheable = False
    entry["seconds"] = time.perf_counter() - t0
    if cache_path is not None and cacheable:
        atomic_write_text(Path(cache_path), json.dumps(entry))
    return entry


def _execute_task(calls: list[tuple[str, dict, str | None]]) -> list[dict]:
    """Run cases that share work (``Case.share``) one after the other inside ``memo.sharing()``."""
    with memo.sharing():
        return [_execute(*call) for call in calls]


def _tasks(unique: dict[str, Case], todo: list[str]) -> list[list[str]]:
    """The case keys of ``todo`` grouped by ``Case.share`` (a case without one alone), in order of first case."""
    tasks: dict[str, list[str]] = {}
    for k in todo:
        tasks.setdefault(unique[k].share or f"key:{k}", []).append(k)
    return list(tasks.values())


def _progress(total: int, desc: str):
    """A tqdm bar with ETA on a terminal, nothing otherwise."""
    from tqdm import tqdm

    class Bar(tqdm):
        monitor_interval = 0  # no monitor thread: the pool forks workers while the bar is open

    # A terminal that reports no size (a bare pty) would make tqdm draw nothing; shutil falls back to 80x24.
    size = shutil.get_terminal_size()
    return Bar(
        total=total, desc=desc, unit="case", disable=not sys.stderr.isatty(), ncols=size.columns, nrows=size.lines
    )


def _pool_context():
    # fork starts workers fast and lets them see functions defined in already-imported modules.
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def _cached(unique: dict[str, Case], cache_dir: Path | None) -> dict[str, dict]:
    """The cached results of the cases of ``unique`` (case key -> result entry)."""
    results: dict[str, dict] = {}
    if cache_dir is not None:
        cache_dir.mkdir(parents=True, exist_ok=True)
        for k in unique:
            entry = _read_cache(cache_dir / f"{k}.json")
            if entry is not None:
                results[k] = entry
    return results


def _compute(unique: dict[str, Case], todo: list[str], jobs: int, cache_dir: Path | None, results: dict,
             bar) -> None:
    """Each case of ``todo`` run (in this process, or a pool of ``jobs``) into ``results``, the cases sharing work
    as one task (``_tasks``)."""

    def calls(task: list[str]) -> list[tuple[str, dict, str | None]]:
        return [(unique[k].func_ref, unique[k].params, None if cache_dir is None else str(cache_dir / f"{k}.json"))
                for k in task]

    tasks = _tasks(unique, todo)
    if jobs <= 1 or len(tasks) <= 1:
        for task in tasks:
            results.update(zip(task, _execute_task(calls(task)), strict=True))
            bar.update(len(task))
        return
    with ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=_pool_context()) as pool:
        pending = {pool.submit(_execute_task, calls(task)): task for task in tasks}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                task = pending.pop(fut)
                try:
                    results.update(zip(task, fut.result(), strict=True))
                except BrokenProcessPool:
                    raise StudyError(
                        "a worker process died (out of memory?); finished cases are cached, rerun to resume"
                    ) from None
                bar.update(len(task))


def run_cases(
    cases: list[Case], *, jobs: int, cache_dir: Path | None, desc: str = "study", tag: str | None = None
) -> tuple[list[dict], RunStats]:
    """Run every case (identical definitions once), in case order; return flat result rows and stats.

    Each row carries ``study``, ``case``, ``status`` and ``reason`` plus whatever the case returned.
    """
    t0 = time.perf_counter()
    tag = code_tag() if tag is None else tag
    keys = [c.key(tag) for c in cases]
    unique: dict[str, Case] = {}
    for k, c in zip(keys, cases, strict=True):
        unique.setdefault(k, c)
    results = _cached(unique, cache_dir)
    cached = len(results)
    todo = [k for k in unique if k not in results]
    with _progress(len(unique), desc) as bar:
        bar.update(cached)
        _compute(unique, todo, jobs, cache_dir, results, bar)
    rows: list[dict] = []
    for k, c in zip(keys, cases, strict=True):
        entry = results[k]
        for r in entry["rows"]:
            rows.append(
                {
                    "study": c.study,
                    "case": c.name,
                    **c.labels,
                    "status": entry["status"],
                    "reason": entry["reason"],
                    **r,
                }
            )
    failed = sum(results[k]["status"] != "ok" for k in unique)
    return rows, RunStats(len(unique), cached, len(todo), failed, time.perf_counter() - t0)
