"""A pytest plugin that writes each test's CPU (its worker's and its children's) and wall time, one JSON line per
test, into ``$CPU_PER_TEST_DIR/cpu_<worker>.jsonl`` (default the working directory).

    PYTHONPATH=test .venv/bin/python -m pytest -n 3 --dist loadgroup -p support.cpu_per_test

Children count once they are waited for (node processes stopped in the test's teardown are). Summarised by
``python test/support/cpu_per_test.py DIR``: CPU and wall per worker and per top-level test folder.
"""

from __future__ import annotations

import collections
import glob
import json
import os
import resource
import sys
import time
from pathlib import Path

import pytest

_out = None


def _cpu() -> tuple[float, float]:
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, kids.ru_utime + kids.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    global _out
    if _out is None:
        where = Path(os.environ.get("CPU_PER_TEST_DIR", "."))
        _out = open(where / f"cpu_{os.environ.get('PYTEST_XDIST_WORKER', 'main')}.jsonl", "a")
    own, kids, wall = *_cpu(), time.monotonic()
    yield
    own2, kids2 = _cpu()
    _out.write(json.dumps({"id": item.nodeid, "self": own2 - own, "children": kids2 - kids,
                           "wall": time.monotonic() - wall}) + "\n")
    _out.flush()


def summarise(where: str) -> None:
    by_folder: dict[str, float] = collections.defaultdict(float)
    total = 0.0
    for path in sorted(glob.glob(f"{where}/cpu_*.jsonl")):
        rows = [json.loads(line) for line in open(path)]
        cpu, wall = sum(r["self"] + r["children"] for r in rows), sum(r["wall"] for r in rows)
        total += cpu
        print(f"{Path(path).stem}: {len(rows)} tests, {cpu:.0f} s CPU in {wall:.0f} s wall ({cpu / wall:.0%} busy)")
        for r in rows:
            parts = r["id"].split("/")
            by_folder[parts[1] if len(parts) > 2 else "test/"] += r["self"] + r["children"]
    print(f"total {total:.0f} s CPU; by folder: "
          + ", ".join(f"{k} {v:.0f}" for k, v in sorted(by_folder.items(), key=lambda kv: -kv[1])))


if __name__ == "__main__":
    summarise(sys.argv[1] if len(sys.argv) > 1 else ".")
