"""Single-bit flips of a shipped bag: how many are refused, give the same MAC, or a different one.

    PYTHONPATH=$PWD .venv/bin/python test/hardening/flipstudy.py [BAG_DIR] [--flips 300] [--seed 1]

Prints one JSON object: counts of refused (BridgeMonitorError), same (valid, MAC bit-identical to the
undamaged bag), different (valid, another MAC: a silently wrong number) and invalid (an Assessment
with a reason), plus the flipped offsets of the "different" ones.
"""

from __future__ import annotations

import argparse
import json
import random
import shutil
import tempfile
from pathlib import Path

from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.estimation import estimate
from bridge_monitor.rosbag_io import read_passes

ROOT = Path(__file__).resolve().parents[2]


def _write(work: Path, meta: Path, name: str, data: bytes) -> Path:
    d = work / "bag"
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir()
    shutil.copy(meta, d / "metadata.yaml")
    (d / name).write_bytes(data)
    return d


def study(bag: Path, flips: int = 300, seed: int = 1) -> dict:
    """Flip one random bit per trial in the bag's MCAP file and classify what ``assess`` would do."""
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    rng = random.Random(seed)
    out = {"refused": 0, "same": 0, "different": 0, "invalid": 0, "different_at": []}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        ref = estimate(read_passes(_write(work, bag / "metadata.yaml", mcap.name, data))[0]).mac_mean
        for _ in range(flips):
            b = bytearray(data)
            at = rng.randrange(len(b))
            b[at] ^= 1 << rng.randrange(8)
            try:
                a = estimate(read_passes(_write(work, bag / "metadata.yaml", mcap.name, bytes(b)))[0])
            except BridgeMonitorError:
                out["refused"] += 1
                continue
            kind = "invalid" if not a.valid else "same" if a.mac_mean == ref else "different"
            out[kind] += 1
            if kind == "different":
                out["different_at"].append(at)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bag", nargs="?", default=str(ROOT / "bags" / "intact"))
    ap.add_argument("--flips", type=int, default=300)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    print(json.dumps(study(Path(args.bag), args.flips, args.seed)))


if __name__ == "__main__":
    main()
