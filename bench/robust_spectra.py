"""Signal and noise of the Step-2 differences per frequency band (what the robust band-pass sees).

Run: python bench/robust_spectra.py [--set key=value ...] [--passes N]
For intact and support_fixed: Welch spectra (1024-sample segments) of the noise-free differences over
the sweep (RobustEstimator.differences without band-pass, all moving points on the bridge) and of
noisy-minus-clean differences at datasheet noise (bench/robust_study.py), integrated per band as rms.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.signal import welch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import robust_study as rs

from bridge_monitor.estimation.robust.method import RobustConfig, RobustEstimator

BANDS = ((0, 1), (1, 2), (2, 3), (3, 5), (5, 8), (8, 12), (12, 20), (20, 30), (30, 45), (45, 60), (60, 100),
         (100, 500))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", action="append", default=[], help="scenario override key=value")
    ap.add_argument("--passes", type=int, default=20)
    args = ap.parse_args()
    for state in ("intact", "support_fixed"):
        clean = rs.clean(state, tuple(args.set))
        est = RobustEstimator(robust=RobustConfig(band_hz=None, conversion="pointwise"))
        est.prepare(clean)
        sweep = est._sweep.sweep
        signal = est.differences(clean)[:, sweep]
        noise = [est.differences(rs.noisy(clean, k, ("datasheet", 1.0)))[:, sweep] - signal for k in range(args.passes)]
        rate = est._sweep.rate_hz
        f, ps = welch(signal, fs=rate, nperseg=1024, axis=1)
        pn = np.mean([welch(n, fs=rate, nperseg=1024, axis=1)[1] for n in noise], axis=0)
        df = f[1] - f[0]
        print(f"{state}: rms signal {np.sqrt(np.mean(signal ** 2)) * 1e6:.1f} um, "
              f"rms noise {np.sqrt(np.mean(np.square(noise))) * 1e6:.1f} um")
        for lo, hi in BANDS:
            sel = (f >= lo) & (f < hi)
            s, n = (np.sqrt(p.mean(axis=0)[sel].sum() * df) * 1e6 for p in (ps, pn))
            print(f"  {lo:>3}-{hi:<3} Hz: signal {s:8.2f} um  noise {n:8.2f} um")


if __name__ == "__main__":
    main()
