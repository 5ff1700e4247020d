"""Regenerate the shipped regression bags and their golden MACs.

    python bags/generate.py                 # every bag below, into bags/<name>/ (replaces them)
    python bags/generate.py intact          # one bag
    python bags/generate.py --check         # regenerate into a temporary dir, compare byte for byte
    python bags/generate.py --golden        # recompute test/ros/golden.json from the shipped bags

Each bag is one pass of a named scenario with the default settings, written by
``rosbag_io.write_bag`` exactly as ``bridge-monitor simulate NAME --out DIR`` does.
"""

from __future__ import annotations

import argparse
import filecmp
import json
import shutil
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
GOLDEN = HERE.parent / "test" / "ros" / "golden.json"

#: bag name -> (scenario, overrides)
BAGS = {
    "intact": ("intact", []),
    "support_fixed": ("support_fixed", []),
    "stiffness_loss": ("stiffness_loss", []),
    "intact_noise1": ("intact", ["sensors.noise=0.01", "sensors.noise_seed=1"]),
}


def generate(name: str, out: Path) -> Path:
    from bridge_monitor.rosbag_io import write_bag
    from bridge_monitor.simulation import simulate
    from bridge_monitor.simulation.scenario import load_scenario

    scenario, overrides = BAGS[name]
    sc = load_scenario(scenario, overrides=overrides)
    return write_bag(out, sc, [simulate(sc).pass_data], overwrite=True)


def golden() -> dict:
    from bridge_monitor.estimation import EstimatorConfig, estimate
    from bridge_monitor.rosbag_io import read_passes

    out = {}
    for name in BAGS:
        passes = read_passes(HERE / name)
        a = estimate(passes[0], EstimatorConfig(), None).to_dict()
        out[name] = {"mac_mean": a["mac_mean"], "mac": list(a["mac"]), "passes": len(passes)}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help=f"bags to generate: {', '.join(BAGS)} (default: all)")
    ap.add_argument("--check", action="store_true", help="compare regenerated bags with the shipped ones")
    ap.add_argument("--golden", action="store_true", help=f"rewrite {GOLDEN.relative_to(HERE.parent)}")
    args = ap.parse_args(argv)
    names = args.names or list(BAGS)
    unknown = [n for n in names if n not in BAGS]
    if unknown:
        ap.error(f"unknown bag {', '.join(unknown)} (choose from {', '.join(BAGS)})")
    if args.golden:
        GOLDEN.write_text(json.dumps(golden(), indent=2, sort_keys=True) + "\n")
        print(f"wrote {GOLDEN}")
        return 0
    if args.check:
        bad = []
        with tempfile.TemporaryDirectory() as tmp:
            for name in names:
                new = generate(name, Path(tmp) / name)
                files = sorted(p.name for p in (HERE / name).iterdir())
                same = files == sorted(p.name for p in new.iterdir()) and all(
                    filecmp.cmp(HERE / name / f, new / f, shallow=False) for f in files
                )
                print(f"{name}: {'identical' if same else 'DIFFERENT'}")
                bad += [] if same else [name]
        return 1 if bad else 0
    for name in names:
        path = generate(name, HERE / name)
        size = sum(p.stat().st_size for p in path.iterdir())
        print(f"{name}: {path} ({size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE.parent))
    shutil.rmtree(HERE / "__pycache__", ignore_errors=True)
    sys.exit(main())
