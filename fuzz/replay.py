"""Replay corpus files through their targets under the contract (no atheris needed).

    .venv/bin/python fuzz/replay.py                       # every file of fuzz/corpus/<target>/
    .venv/bin/python fuzz/replay.py TARGET FILE [FILE ...] # e.g. a crash file from make fuzz

Prints one JSON line per file: target, file, seconds, and ``outcome`` ("result" or "error", the
one-line error text) or ``crash`` (exception type and message); the last line is
``{"peak_rss_mb": ...}``. Exits 1 when a file crashed. test/fuzz/test_corpus.py runs it.
"""

from __future__ import annotations

import json
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def replay(target: str, path: Path) -> dict:
    from fuzz.targets import check

    data = path.read_bytes()
    t0 = time.perf_counter()
    line = {"target": target, "file": path.name}
    try:
        out = check(target, data)
    except Exception as exc:  # the contract's breach, reported rather than raised
        line["crash"] = f"{type(exc).__name__}: {exc}"[:500]
    else:
        line["outcome"] = "error" if isinstance(out, str) else "result"
        if isinstance(out, str):
            line["error"] = out
    line["seconds"] = round(time.perf_counter() - t0, 4)
    return line


def _work(argv: list[str]) -> list[tuple[str, Path]]:
    from fuzz.targets import CORPUS, TARGETS

    if argv:
        return [(argv[0], Path(f)) for f in argv[1:]]
    return [(t, f) for t in TARGETS for f in sorted((CORPUS / t).glob("*"))]


def main(argv: list[str]) -> int:
    sys.path.insert(0, str(ROOT))
    crashed = False
    for target, path in _work(argv):
        line = replay(target, path)
        crashed |= "crash" in line
        print(json.dumps(line), flush=True)
    print(json.dumps({"peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
    return 1 if crashed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
