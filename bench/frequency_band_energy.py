"""Bench: what limits the f1 statistic on the target-1 and target-4 worlds (issue 21, target 4).

Per pass of the target-1 world (``frequency_statistic.TARGET1`` at lateral offset sigma, with ``--set``
overrides on top, e.g. target 4's texture and line laser): the f1 the product reads (the highest peak of the
first modal coordinate history in 2-12 Hz, ``modal_frequency.peak_frequency``) and the share of that history's
spectral energy in 2-12 Hz that lies above ``--split`` Hz. Printed: the AUC of |f1 - median intact f1| and of
the energy share (intact against seized), and the seized passes whose peak lies below the split.

    BRIDGE_MONITOR_KERNEL=auto .venv/bin/python bench/frequency_band_energy.py [--sigma 0.02] [--passes 30]
        [--split 4.5] [--set k=v ...]
"""

from __future__ import annotations

import argparse

import numpy as np
from frequency_statistic import passes

from bridge_monitor.estimation import modal_frequency
from bridge_monitor.studies.detection import auc


def band_share(history: np.ndarray, dt: float, split: float, band=modal_frequency.DEFAULT_BAND_HZ) -> float:
    """Share of the Hann-windowed history's energy in ``band`` [Hz] that lies above ``split`` [Hz]."""
    n = history.size
    nfft = 1 << int(np.ceil(np.log2(modal_frequency.PAD * n)))
    p = np.abs(np.fft.rfft((history - history.mean()) * np.hanning(n), nfft)) ** 2
    f = np.fft.rfftfreq(nfft, dt)
    inside = (f >= band[0]) & (f <= band[1])
    return float(np.sum(p[inside & (f > split)]) / np.sum(p[inside]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sigma", type=float, default=0.02)
    ap.add_argument("--passes", type=int, default=30, help="per state")
    ap.add_argument("--split", type=float, default=4.5, help="Hz")
    ap.add_argument("--set", action="append", default=[], help="extra scenario override k=v")
    args = ap.parse_args()
    got = {}
    for role, state in (("intact", "intact"), ("support_fixed", "support_fixed")):
        rows, _ = passes(args.sigma, role, args.passes, args.set)
        got[state] = []
        for _, d, t, _ in rows:
            dt = float(np.median(np.diff(t)))
            h = modal_frequency.modal_histories(d, 1)[0]
            got[state].append((modal_frequency.peak_frequency(h, dt), band_share(h, dt, args.split)))
    f1 = {s: np.array([v[0] for v in rows]) for s, rows in got.items()}
    share = {s: np.array([v[1] for v in rows]) for s, rows in got.items()}
    centre = float(np.median(f1["intact"]))
    dev = {s: np.abs(v - centre) for s, v in f1.items()}
    low = share["support_fixed"][f1["support_fixed"] < args.split]
    print(f"sigma {args.sigma:g} m, {len(f1['intact'])} intact + {len(f1['support_fixed'])} seized passes, "
          f"overrides {args.set or 'none'}")
    print(f"  |f1 - {centre:.2f} Hz| AUC {auc(-dev['intact'], -dev['support_fixed']):.3f}; energy share above "
          f"{args.split:g} Hz AUC {auc(-share['intact'], -share['support_fixed']):.3f} (median intact "
          f"{np.median(share['intact']):.2f}, seized {np.median(share['support_fixed']):.2f})")
    print(f"  seized passes with f1 below {args.split:g} Hz: {low.size} of {f1['support_fixed'].size}; their energy "
          f"share above it {np.round(np.sort(low), 2).tolist()}")


if __name__ == "__main__":
    main()
