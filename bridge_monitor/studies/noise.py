"""Study `noise` (paper Sec. 3.2.3, Fig. 13): noisy realisations of one fixed noise-free pass per state.

Each realisation adds fresh white noise (a fraction of each signal's standard deviation) to the
same simulated sensor outputs, as the paper does. Seeds: state base (intact 100000, support_fixed
200000) + 10000 x level index + realisation index, so no two realisations share a seed.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from scipy import stats

from bridge_monitor.figures import new_figure, save_figure
from bridge_monitor.studies import power
from bridge_monitor.studies.base import STATE_COLOURS, STATE_LABELS, Study, overrides, pass_definition
from bridge_monitor.studies.cases import noise_case
from bridge_monitor.studies.output import fmt, md_table
from bridge_monitor.studies.runner import Case

STATES = ("intact", "support_fixed")
LEVELS = (0.01, 0.03, 0.05)
#: Beyond the paper: lower levels, to show where the noise starts to dominate (fewer realisations).
ONSET_LEVELS = (0.00001, 0.00003, 0.0001, 0.0003, 0.001, 0.003)
ONSET_REALISATIONS = {True: 20, False: 100}
REALISATIONS_FULL = 1000
REALISATIONS_QUICK = 100
CHUNK = 50  # realisations per case: the unit of caching and of parallel work
SEED_BASE = {"intact": 100000, "support_fixed": 200000}

#: The paper (Sec. 3.2.3): means at 1 % noise, and passes needed to resolve a difference at each level.
PAPER_MEANS_1PC = {"intact": 0.83, "support_fixed": 0.70}
PAPER_NEEDED = {0.01: (0.05, 16), 0.03: (0.01, 287), 0.05: (0.005, 755)}  # level: (difference, measurements)


def realisations(quick: bool) -> int:
    return REALISATIONS_QUICK if quick else REALISATIONS_FULL


def seed0(state: str, level_index: int) -> int:
    return SEED_BASE[state] + 10000 * level_index


def cases(quick: bool) -> list:
    n = realisations(quick)
    out = []
    for s in STATES:  # the noise-free pass itself, level 0
        c = pass_definition("noise", s)
        out.append(dataclasses.replace(c, labels={**c.labels, "level": 0.0}))
    plan = [(li, lv, n) for li, lv in enumerate(LEVELS)]
    plan += [(len(LEVELS) + i, lv, ONSET_REALISATIONS[quick]) for i, lv in enumerate(ONSET_LEVELS)]
    for li, level, n in plan:
        for s in STATES:
            for start in range(0, n, CHUNK):
                count = min(CHUNK, n - start)
                params = {
                    "scenario": s,
                    "overrides": overrides(),
                    "level": level,
                    "seed0": seed0(s, li) + start,
                    "count": count,
                }
                labels = {**out[STATES.index(s)].labels, "level": level}
                out.append(Case("noise", f"{s}/level={level}/from={start}", noise_case, params, labels))
    return out


def _lognorm(x: np.ndarray) -> tuple[float, float]:
    """Lognormal fit with location 0 (scipy.stats.lognorm): (shape s, scale)."""
    s, _, scale = stats.lognorm.fit(x, floc=0.0)
    return float(s), float(scale)


def summarise(rows: list[dict]) -> dict:
    """Per (level, state): valid MAC samples, count of invalid ones, mean, σ and the lognormal fit."""
    out = {}
    for level in LEVELS + ONSET_LEVELS:
        for s in STATES:
            sub = [r for r in rows if r.get("level") == level and r["state"] == s]
            ok = np.array([r["mac_mean"] for r in sub if r["status"] == "ok" and r.get("valid")], dtype=float)
            ok = ok[np.isfinite(ok) & (ok > 0)]
            entry = {"n": int(ok.size), "bad": len(sub) - int(ok.size), "mac": ok}
            if ok.size >= 2:
                entry.update(mean=float(ok.mean()), sigma=float(ok.std(ddof=1)))
                entry["lognorm"] = _lognorm(ok) if np.ptp(ok) > 0 else None
                if entry["lognorm"]:
                    shape, scale = entry["lognorm"]
                    entry["ks_p"] = float(stats.kstest(ok, "lognorm", args=(shape, 0.0, scale)).pvalue)
            out[level, s] = entry
    return out


def _plot(summary: dict, out: Path) -> str:
    fig = new_figure(14, 4.2)
    axes = fig.subplots(1, len(LEVELS))
    for ax, level in zip(axes, LEVELS, strict=True):
        data = [summary[level, s]["mac"] for s in STATES if summary[level, s]["n"]]
        if not data:
            ax.set_axis_off()
            continue
        lo, hi = min(d.min() for d in data), max(d.max() for d in data)
        bins = np.linspace(lo, hi, 31) if hi > lo else 10
        xs = np.linspace(lo, hi, 300)
        for s in STATES:
            e = summary[level, s]
            if not e["n"]:
                continue
            ax.hist(
                e["mac"],
                bins=bins,
                density=True,
                alpha=0.4,
                color=STATE_COLOURS[s],
                label=f"{STATE_LABELS[s]}: mean {e['mean']:.3f}, σ {e['sigma']:.3f}"
                if "mean" in e
                else STATE_LABELS[s],
            )
            if e.get("lognorm"):
                shape, scale = e["lognorm"]
                ax.plot(xs, stats.lognorm.pdf(xs, shape, scale=scale), color=STATE_COLOURS[s], lw=2)
        ax.set(xlabel="averaged MAC", ylabel="probability density", title=f"{level * 100:g} % noise")
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle("Fig. 13: averaged MAC of noisy realisations, with fitted lognormal densities", fontsize=10)
    return save_figure(fig, out / "noise_fig13.png")


def _plot_onset(summary: dict, clean: dict, out: Path) -> str:
    fig = new_figure(7.5, 4.5)
    ax = fig.subplots()
    levels = sorted(ONSET_LEVELS + LEVELS)
    for j, s in enumerate(STATES):
        pts = [(lv * 100 * (1 + 0.04 * j), summary[lv, s]) for lv in levels if "mean" in summary[lv, s]]
        ax.errorbar(
            [p for p, _ in pts],
            [e["mean"] for _, e in pts],
            yerr=[e["sigma"] for _, e in pts],
            fmt="o-",
            color=STATE_COLOURS[s],
            capsize=3,
            label=STATE_LABELS[s],
        )
    for s, v in clean.items():
        if v is not None:
            ax.axhline(v, color=STATE_COLOURS[s], ls="--", lw=1, label=f"{s}, no noise")
    ax.set_xscale("log")
    ax.axvspan(min(LEVELS) * 100 * 0.8, max(LEVELS) * 100 * 1.2, color="0.9", zorder=0, label="the paper's levels")
    ax.set(
        xlabel="noise [% of each signal's σ]",
        ylabel="averaged MAC (mean ± σ)",
        title="Where the noise takes over (GD1, 10 m/s, 4 vehicles)",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, out / "noise_onset.png")


def _intro(quick: bool) -> list[str]:
    n = realisations(quick)
    return [
        f"Scenario: GD1, 10 m/s, 4 monitoring vehicles, 10 t trucks. One noise-free pass per state; {n} noisy "
        f"realisations per state and level (levels {', '.join(f'{lv * 100:g} %' for lv in LEVELS)} of each "
        "signal's standard deviation, on acceleration and laser range). Seeds: intact 100000 + 10000 x level "
        "index + i, support_fixed 200000 + 10000 x level index + i (level index 0, 1, 2; i = 0 .. "
        f"{n - 1}). Beyond the paper, levels {', '.join(f'{lv * 100:g} %' for lv in ONSET_LEVELS)} with "
        f"{ONSET_REALISATIONS[quick]} realisations each (level index 3 to 6) show where the noise takes over.",
        "",
    ]


def _fit_tables(summary: dict) -> list[str]:
    """Per level and state: the valid count, mean, σ and lognormal fit; then the 1 % means beside the paper's."""
    table = []
    for level in LEVELS:
        for s in STATES:
            e = summary[level, s]
            ln = e.get("lognorm")
            table.append(
                [
                    f"{level * 100:g} %",
                    s,
                    e["n"],
                    e["bad"],
                    fmt(e.get("mean")),
                    fmt(e.get("sigma")),
                    f"s={ln[0]:.3f}, scale={ln[1]:.3f}" if ln else "-",
                    ("< 0.001" if e.get("ks_p", 1) < 0.001 else fmt(e.get("ks_p"), 3)),
                ]
            )
    e1 = {s: summary[0.01, s] for s in STATES}
    return [
        md_table(["noise", "state", "valid", "invalid", "mean MAC", "σ", "lognormal fit", "KS p of the fit"], table),
        "",
        md_table(
            ["1 % noise, mean MAC", "paper", "ours"],
            [[s, fmt(PAPER_MEANS_1PC[s], 2), fmt(e1[s].get("mean"), 3)] for s in STATES],
        ),
        "",
    ]


def _power_row(level: float, summary: dict) -> list:
    a, b = summary[level, "intact"], summary[level, "support_fixed"]
    delta_p, n_paper = PAPER_NEEDED[level]
    if "sigma" not in a or "sigma" not in b:
        return [f"{level * 100:g} %", delta_p, n_paper, "-", "-", "-", "-", "-", "-"]
    sigma = float(np.sqrt((a["sigma"] ** 2 + b["sigma"] ** 2) / 2))
    observed = a["mean"] - b["mean"]
    n_at_paper = power.samples_per_group(delta_p, sigma) if sigma > 0 else "-"
    n_observed = power.samples_per_group(abs(observed), sigma) if sigma > 0 and observed != 0 else "-"
    p_welch = float(stats.ttest_ind(a["mac"], b["mac"], equal_var=False).pvalue)
    return [
        f"{level * 100:g} %",
        delta_p,
        n_paper,
        fmt(sigma),
        n_at_paper,
        fmt(observed),
        n_observed,
        f"{p_welch:.2g}",
        fmt(power.implied_sigma(n_paper, delta_p)),
    ]


def _power_section(summary: dict) -> list[str]:
    """The power analysis: how many passes per state tell the states apart, ours beside the paper's."""
    header = [
        "noise",
        "Δ (paper)",
        "n (paper)",
        "our pooled σ",
        "our n at the paper's Δ",
        "our Δ (intact - damaged)",
        "our n at our Δ",
        "Welch t-test p, ours",
        "σ implied by the paper's n",
    ]
    return [
        f"Power analysis: two-sided two-sample t-test, α = {power.ALPHA}, power = {power.POWER}, equal numbers of "
        "passes per state, pooled σ = sqrt((σ_intact² + σ_damaged²)/2). n is the smallest number per state with "
        "P(|T| > t_{1-α/2, 2n-2}) ≥ power for T noncentral t (df 2n-2, noncentrality (Δ/σ)·sqrt(n/2)); "
        "it is close to n ≈ 2 (z_{1-α/2} + z_{power})² σ²/Δ². The paper does not state its test or power; the "
        "last column gives the σ for which our formula reproduces the paper's n.",
        "",
        md_table(header, [_power_row(level, summary) for level in LEVELS]),
        "",
        "'Welch t-test p, ours' tests our two samples of this level against each other (two-sided). "
        "'our n at our Δ' is the number of passes per state a t-test needs to detect the difference we observe; "
        "when our Δ is negative (intact below damaged) the states are not told apart in the useful direction at "
        "any n. A small KS p means the lognormal is a poor description of the histogram (the paper fitted one "
        "without a goodness-of-fit figure).",
        "",
        "Our σ and means differ from the paper's because the noise model and the integration chain differ in "
        "detail (docs/measured_facts.md; double integration turns white acceleration noise into a random walk "
        "that Eq. 7 cannot remove), so the MAC distributions at the same nominal noise level are not the same.",
    ]


def _onset_section(summary: dict, clean: dict) -> list[str]:
    """From the noise-free pass through the onset levels to the paper's: mean and σ per state."""
    onset = [["0 (the fixed pass)", 1, fmt(clean.get("intact")), "-", fmt(clean.get("support_fixed")), "-"]]
    for lv in sorted(ONSET_LEVELS + LEVELS):
        a, b = summary[lv, "intact"], summary[lv, "support_fixed"]
        onset.append(
            [
                f"{lv * 100:g} %",
                a["n"],
                fmt(a.get("mean")),
                fmt(a.get("sigma")),
                fmt(b.get("mean")),
                fmt(b.get("sigma")),
            ]
        )
    text = []
    lo, hi = summary[LEVELS[0], "intact"], summary[LEVELS[-1], "intact"]
    if "mean" in lo and "mean" in hi and clean.get("intact") is not None:
        text += [
            "",
            f"The intact mean MAC is {clean['intact']:.4f} without noise, {lo['mean']:.4f} at {LEVELS[0] * 100:g} % "
            f"and {hi['mean']:.4f} at {LEVELS[-1] * 100:g} %. Where it hardly changes over the paper's levels, the "
            "estimate is already noise-dominated at the lowest of them and the two states give the same "
            "distribution; the table below shows where that starts.",
        ]
    return text + [
        "",
        "From low noise to the paper's levels:",
        "",
        md_table(
            ["noise", "passes per state", "intact mean", "intact σ", "support_fixed mean", "support_fixed σ"], onset
        ),
    ]


def analyse(rows: list[dict], out: Path, quick: bool) -> str:
    summary = summarise(rows)
    clean = {r["state"]: r.get("mac_mean") for r in rows if r["level"] == 0 and r["status"] == "ok"}
    text = _intro(quick) + _fit_tables(summary) + _power_section(summary) + _onset_section(summary, clean)
    if any(summary[k]["n"] for k in summary):
        text += ["", f"![noise]({_plot(summary, out)})", "", f"![noise onset]({_plot_onset(summary, clean, out)})"]
    bad = sum(summary[k]["bad"] for k in summary)
    if bad:
        reasons = sorted({r.get("reason") or "invalid" for r in rows if r["status"] != "ok" or not r.get("valid")})
        text += [
            "",
            f"**{bad} realisation(s) failed or gave an invalid assessment**; reasons: " + "; ".join(reasons[:5]),
        ]
    return "\n".join(text)


STUDY = Study("noise", "Effect of measurement noise (Sec. 3.2.3, Fig. 13)", cases, analyse)
