"""Parsing a bag's metadata.yaml: the project's reader (safe_input.yaml_load, ruamel.yaml, pure Python) against
PyYAML's pure-Python safe_load (the reader before), on the fuzz seed bag's full (10 kB) and cut (0.7 kB) files.

Both run alternately in one process, so they see the same machine load: compare them as a ratio.

    .venv/bin/python bench/bench_yaml_metadata.py [--runs 20]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import yaml

from bridge_monitor.safe_input import yaml_load

CORPUS = Path(__file__).resolve().parents[1] / "fuzz" / "corpus" / "bag_metadata"


def _best(parse, text: str, runs: int) -> float:
    best = float("inf")
    for _ in range(runs):
        start = time.perf_counter()
        parse(text)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    runs = ap.parse_args().runs
    for name in ("seed-seed-bag", "seed-seed-bag-minimal"):
        text = (CORPUS / name).read_text()
        ours = _best(lambda t: yaml_load(t, "metadata", bounded=False), text, runs)
        pyyaml = _best(yaml.safe_load, text, runs)
        print(f"{name} ({len(text)} bytes): safe_input {ours * 1e3:.1f} ms, PyYAML {pyyaml * 1e3:.1f} ms "
              f"(best of {runs}), ratio {ours / pyyaml:.1f}")


if __name__ == "__main__":
    main()
