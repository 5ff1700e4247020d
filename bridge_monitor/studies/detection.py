"""Study `detection` (beyond the paper): can a damaged bridge be told from an intact one, per pass?

For each estimation method, sensor grade and convoy geometry: single-pass averaged MACs of intact,
``support_fixed`` and ``stiffness_loss`` passes against a baseline learned from *separate* intact
passes (their mean mode shapes), the ROC curve of "MAC below a threshold" for each damage against
intact, its area (AUC), the detection rate at the threshold learned for a 5 % false alarm, and the
passes per state a two-sample t-test needs (alpha 0.05, power 0.8).

Sensor grades are the ``realistic`` scenario's datasheet values scaled by 0.3, 1, 3 and 10 (noise
density, bias, bias drift, laser noise, wheel-circumference error; the count step, laser dropout and
resolution are kept), the ideal sensors of the paper's default scenario, and the paper's own
relative noise model (Sec. 3.2.3) at 1 % and 3 % for its Fig. 13. The grid runs at a constant speed
(a varying speed needs the set-membership position fit per pass, 0.3 s each); the ``realistic``
scenario as shipped (speed +-2 %) is one extra geometry at the paper's convoy.

World rows (:data:`WORLD_ROWS`, full run only, every discovered method): the ``field`` scenarios as shipped
(``field`` for the training and intact passes, ``field_support_fixed``, and the field world on
``stiffness_loss``), and the paper's convoy with datasheet sensors and 1 cm of lateral offset per monitoring
vehicle on an isotropic 2-D road. Every pass seed draws its own world there.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bridge_monitor.errors import InputError
from bridge_monitor.estimation import Assessment, methods
from bridge_monitor.estimation.baseline import held_out_macs, learn_baseline
from bridge_monitor.figures import new_figure, save_figure
from bridge_monitor.studies import power
from bridge_monitor.studies.base import Study
from bridge_monitor.studies.cases import detection_case
from bridge_monitor.studies.output import fmt, md_table
from bridge_monitor.studies.runner import Case, StudyError

DAMAGES = ("support_fixed", "stiffness_loss")
STATES = ("intact", *DAMAGES)
FALSE_ALARM = 0.05
#: Methods compared: every built-in one that exists.
BUILTIN_METHODS = ("paper", "robust", "field")

#: realistic-scenario keys scaled by a grade's factor, and keys a grade keeps at the realistic value.
SCALED_KEYS = (
    "sensors.accelerometer.noise_density",
    "sensors.accelerometer.bias",
    "sensors.accelerometer.bias_drift",
    "sensors.laser.noise",
    "sensors.odometry.wheel_circumference_error",
)
KEPT_KEYS = ("sensors.laser.dropout", "sensors.laser.resolution", "sensors.odometry_resolution",
             "sensors.accelerometer.range")


@dataclass(frozen=True)
class Geometry:
    name: str
    vehicles: int = 4
    spacing: float = 1.0
    speed: float = 10.0
    speed_variation: float = 0.0

    def approach(self, base: float = 20.0) -> float:
        """The approach that gives the leading vehicle the distance from the start marker to the bridge it
        has in the paper's convoy with ``base`` (20 m there): it grows with the convoy's length."""
        return base - 3.0 + (self.vehicles - 1) * self.spacing

    def convoy_overrides(self) -> list[str]:
        return [f"convoy.monitoring.count={self.vehicles}", f"convoy.monitoring.spacing={self.spacing}",
                f"convoy.speed={self.speed}"]

    def overrides(self) -> list[str]:
        """The convoy, GD1, trucks on, the approach of ``approach()``, the speed variation."""
        return self.convoy_overrides() + [f"convoy.speed_variation.amplitude={self.speed_variation}",
                                          "convoy.trucks.enabled=true", "road.profile=GD1",
                                          f"road.approach_length={self.approach()}"]


PAPER = Geometry("paper (4 x 1 m, 10 m/s)")
GEOMETRIES = (
    PAPER,
    Geometry("spacing 2 m", spacing=2.0),
    Geometry("spacing 3 m", spacing=3.0),
    Geometry("spacing 5 m", spacing=5.0),
    Geometry("5 m/s", speed=5.0),
    Geometry("6 vehicles", vehicles=6),
)
VARYING = Geometry("paper, speed +-2 %", speed_variation=0.02)
QUICK_GEOMETRIES = (PAPER,)
GRADE_FACTORS = {"ideal": 0.0, "0.3x": 0.3, "realistic": 1.0, "3x": 3.0, "10x": 10.0}
PAPER_GRADES = {"paper 1 %": 0.01, "paper 3 %": 0.03}
QUICK_GRADES = ("ideal", "realistic", "10x")
QUICK_PAPER_GRADES = ("paper 1 %",)
#: (training intact passes, test passes per state), full and quick; VARYING uses fewer (slow fits). A learned
#: baseline takes its shapes from half of the training passes and its MAC distribution from the other half;
#: a 5 % threshold needs 19 in the second half (order statistic k = floor(0.05 (19 + 1)) = 1); a few more
#: passes than 38 leave room for refused ones (laser dropout gaps).
PASSES = {False: (44, 50), True: (42, 20)}
VARYING_PASSES = (42, 40)
CHUNK = 50
SEED_BASE = {"train": 1_000_000, "intact": 2_000_000, "support_fixed": 3_000_000, "stiffness_loss": 4_000_000}
#: The paper's Sec. 3.2.3 (Fig. 13): mean MAC at 1 % noise and the passes it needs at each level.
#: Geometry labels of the world rows (world_rows): the field scenario as shipped, and the lateral-offset row.
FIELD_GEOMETRY, LATERAL_GEOMETRY = "field scenario (as shipped)", "paper, lateral offset 1 cm"
PAPER_FIG13: dict[str, dict[str, float]] = {"paper 1 %": {"intact": 0.83, "support_fixed": 0.70, "passes": 16},
                                             "paper 3 %": {"passes": 287}}


def available_methods() -> tuple[str, ...]:
    return tuple(m for m in BUILTIN_METHODS if m in methods.names())


def scenario_overrides(name: str) -> list[str]:
    """``--set`` overrides that make the intact default scenario the named one (its damage aside), e.g. ``field``."""
    from bridge_monitor.simulation.scenario import SCHEMA, load_scenario

    named, default = load_scenario(name), load_scenario("intact")
    return [f"{k.path}={named[k.path]!r}" for k in SCHEMA if named[k.path] != default[k.path]]


def world_rows() -> list[tuple[str, str, list[str], dict[str, str]]]:
    """(geometry label, sensor label, overrides, scenario of each state) of the world rows (module docstring).

    The field row runs the shipped ``field`` and ``field_support_fixed``; its stiffness_loss passes are
    ``stiffness_loss`` with ``scenario_overrides("field")``, the field world's keys (a no-op on the two field
    scenarios, which already have them).
    """
    lateral = [*PAPER.overrides(), *grade_overrides("realistic"), "road.surface.coherence=isotropic",
               "convoy.monitoring.lateral.offset=0.01"]
    field = {"intact": "field", "support_fixed": "field_support_fixed", "stiffness_loss": "stiffness_loss"}
    return [(FIELD_GEOMETRY, "field", scenario_overrides("field"), field),
            (LATERAL_GEOMETRY, "realistic", lateral, {s: s for s in STATES})]


def grade_overrides(grade: str) -> list[str]:
    """--set overrides of a sensor grade (see the module docstring)."""
    if grade in PAPER_GRADES:
        return [f"sensors.noise={PAPER_GRADES[grade]}"]
    factor = GRADE_FACTORS[grade]
    if factor == 0.0:
        return []
    from bridge_monitor.simulation.scenario import load_scenario

    real = load_scenario("realistic")
    return [f"{k}={real[k] * factor!r}" for k in SCALED_KEYS] + [f"{k}={real[k]!r}" for k in KEPT_KEYS]


def _plan(quick: bool) -> list[tuple[Geometry, str, tuple[int, int]]]:
    geoms = QUICK_GEOMETRIES if quick else GEOMETRIES
    grades = QUICK_GRADES if quick else tuple(GRADE_FACTORS)
    plan = [(g, grade, PASSES[quick]) for g in geoms for grade in grades]
    plan += [(PAPER, grade, PASSES[quick]) for grade in (QUICK_PAPER_GRADES if quick else PAPER_GRADES)]
    if not quick:
        plan.append((VARYING, "realistic", VARYING_PASSES))
    return plan


def _group_cases(method: str, geometry: str, grade: str, over: list[str], n_train: int, n_test: int,
                 scenarios: dict[str, str] | None = None) -> list[Case]:
    """The cases of one (method, geometry, grade) group: training intact passes, then each state's test passes
    (state -> scenario name in ``scenarios``; the state's own name by default)."""
    out = []
    named = scenarios or {}
    roles = [("train", "intact", n_train)] + [(s, s, n_test) for s in STATES]
    for role, state, n in roles:
        for start in range(0, n, CHUNK):
            labels = {"method": method, "geometry": geometry, "grade": grade, "state": state, "role": role}
            params = {"scenario": named.get(state, state), "overrides": over, "method": method,
                      "seed0": SEED_BASE[role] + start, "count": min(CHUNK, n - start)}
            out.append(Case("detection", f"{method}/{geometry}/{grade}/{role}/from={start}", detection_case,
                            params, labels, share=_share(params)))
    return out


def _share(params: dict) -> str:
    """``Case.share`` of a detection case: its passes (scenario, overrides, seeds) whatever the method, so the
    methods' cases of one pass run as one task and simulate and fit its positions once."""
    return "detection_case " + json.dumps({k: v for k, v in params.items() if k != "method"}, sort_keys=True)


def cases(quick: bool) -> list[Case]:
    out = []
    for method in available_methods():
        for geom, grade, (n_train, n_test) in _plan(quick):
            if grade == "ideal":  # deterministic: one pass per role says everything
                n_train, n_test = 1, 1
            out += _group_cases(method, geom.name, grade, geom.overrides() + grade_overrides(grade), n_train, n_test)
    if not quick:  # after the grid, so that its cases (and CSV rows) are what they were without the world rows
        for method in methods.names():
            for geometry, grade, over, scenarios in world_rows():
                out += _group_cases(method, geometry, grade, over, *PASSES[quick], scenarios)
    return out


# -- analysis ------------------------------------------------------------------------------------------
def roc_curve(negatives: np.ndarray, positives: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(false-alarm rate, detection rate) of "MAC <= threshold" over every threshold, from (0,0) to (1,1)."""
    thresholds = np.unique(np.concatenate([negatives, positives]))
    fa = np.array([0.0] + [np.mean(negatives <= t) for t in thresholds])
    det = np.array([0.0] + [np.mean(positives <= t) for t in thresholds])
    return fa, det


def auc(negatives: np.ndarray, positives: np.ndarray) -> float:
    """P(a damaged pass has the lower MAC) + half the ties (Mann-Whitney): 0.5 is chance, 1 perfect."""
    neg, pos = np.asarray(negatives)[:, None], np.asarray(positives)[None, :]
    return float(np.mean(pos < neg) + 0.5 * np.mean(pos == neg))


def roc_detection(negatives: np.ndarray, positives: np.ndarray, false_alarm: float) -> float:
    """Detection rate where the ROC crosses ``false_alarm``: damaged MACs below the false-alarm quantile of
    the intact ones. What a well-learned threshold gives, free of one small baseline's sampling luck."""
    return float(np.mean(np.asarray(positives) < np.quantile(np.asarray(negatives), false_alarm)))


def passes_needed(intact: np.ndarray, damaged: np.ndarray) -> int | str:
    """Passes per state for a two-sample t-test (alpha 0.05, power 0.8); 'inverted' when damaged >= intact."""
    delta = float(np.mean(intact) - np.mean(damaged))
    if delta <= 0:
        return "inverted"
    sigma = float(np.sqrt(0.5 * (np.var(intact, ddof=1) + np.var(damaged, ddof=1)))) if len(intact) > 1 else 0.0
    if sigma == 0.0:
        return 1
    return power.samples_per_group(delta, sigma)


def _as_assessments(rows: list[dict]) -> list[Assessment]:
    return [Assessment(valid=True, mac_mean=r["mac_mean"], positions_m=r["positions_m"], mode_shapes=r["mode_shapes"],
                       sequence=r["seed"], frequencies_hz=list(r.get("frequencies_hz") or [])) for r in rows]


def frequency_scores(by_role: dict[str, list[dict]], states, false_alarm: float):
    """The ``frequency`` method's scores: -|f1 - healthy median| per state (lower is worse, as a MAC) and the
    threshold -threshold_hz, from the training rows as ``learn_baseline`` learns them; None for other methods,
    or when a training pass has no f1 or too few are held out (then the MACs are scored)."""
    from bridge_monitor.estimation.baseline import learn_frequency_reference

    def f1(rows):
        return np.array([(r.get("frequencies_hz") or [np.nan])[0] for r in rows], dtype=float)

    if any(r.get("method") != "frequency" for rows in by_role.values() for r in rows):
        return None
    ref = learn_frequency_reference(f1(by_role["train"]), false_alarm)
    if ref is None or any(np.isnan(f1(by_role[s])).any() for s in states):
        return None
    return {s: -np.abs(f1(by_role[s]) - ref.center_hz) for s in states}, -ref.threshold_hz


def evaluate(rows: list[dict], damages: tuple[str, ...] = DAMAGES, false_alarm: float = FALSE_ALARM) -> dict | None:
    """Scores of one (method, geometry, grade) group at a learned ``false_alarm`` threshold; None when a role
    has no valid pass.

    The baseline is learned from the training passes exactly as ``bridge-monitor baseline build`` does
    (``learn_baseline``: mean shapes of one half, threshold from the other half's MACs). For the ``frequency``
    method the scores are ``frequency_scores`` (its verdict's statistic); the means stay the MACs'.
    """
    states = ("intact", *damages)
    by_role = {role: [r for r in rows if r["role"] == role and r.get("status") == "ok" and r.get("valid")]
               for role in ("train", *states)}
    if any(not v for v in by_role.values()):
        return None
    train = by_role["train"]
    length = float(train[0]["bridge_length"])
    if len(train) > 1:
        try:
            base = learn_baseline(_as_assessments(train), length, false_alarm)
        except InputError:  # too few valid training passes: reported as a gap, not a crash
            return None
        threshold = base.threshold
    else:  # ideal sensors: one deterministic pass is its own baseline; any lower MAC is a change
        base = learn_baseline(_as_assessments(train * 2), length, 0.5)
        threshold = 1.0 - 1e-9
    mac_values_ = {s: held_out_macs(np.array([np.asarray(r["mode_shapes"], dtype=float).T for r in by_role[s]]),
                                    base.shapes) for s in states}
    macs, threshold = frequency_scores(by_role, states, false_alarm) or (mac_values_, threshold)
    out: dict[str, Any] = {"threshold": threshold, "macs": macs,
                           "false_alarm": float(np.mean(macs["intact"] < threshold)),
                           "invalid": sum(1 for r in rows if r.get("status") != "ok" or not r.get("valid"))}
    for dmg in damages:
        out[dmg] = {"auc": auc(macs["intact"], macs[dmg]), "detection": float(np.mean(macs[dmg] < threshold)),
                    "roc_detection": roc_detection(macs["intact"], macs[dmg], false_alarm),
                    "passes": passes_needed(macs["intact"], macs[dmg]), "mean": float(np.mean(mac_values_[dmg]))}
    out["intact_mean"] = float(np.mean(mac_values_["intact"]))
    out["sine_means"] = {st: float(np.mean([r["mac_mean"] for r in by_role[st]])) for st in states}
    out["condition_max"] = float(np.max([r["condition_max"] for r in by_role["intact"]]))
    return out


def group_scores(rows: list[dict]) -> dict[tuple[str, str, str], dict]:
    keys = sorted({(r["method"], r["geometry"], r["grade"]) for r in rows})
    out = {}
    for k in keys:
        ev = evaluate([r for r in rows if (r["method"], r["geometry"], r["grade"]) == k])
        if ev is not None:
            out[k] = ev
    return out


def _plot_roc(groups: dict, out: Path, methods_: tuple[str, ...], grades: tuple[str, ...]) -> str:
    fig = new_figure(5.5 * len(methods_), 5)
    axes = np.atleast_1d(fig.subplots(1, len(methods_)))
    cmap = [f"C{i}" for i in range(10)]
    for ax, method in zip(axes, methods_, strict=True):
        for i, grade in enumerate(grades):
            ev = groups.get((method, PAPER.name, grade))
            if ev is None:
                continue
            for dmg, style in zip(DAMAGES, ("-", "--"), strict=True):
                fa, det = roc_curve(ev["macs"]["intact"], ev["macs"][dmg])
                ax.plot(fa, det, style, color=cmap[i % 10], drawstyle="steps-post",
                        label=f"{grade}, {dmg}: AUC {ev[dmg]['auc']:.2f}")
        ax.plot([0, 1], [0, 1], ":", color="grey", lw=1)
        ax.axvline(FALSE_ALARM, color="grey", lw=0.8)
        ax.set(xlabel="false-alarm rate (intact passes flagged)", ylabel="detection rate",
               title=f"method {method}: {PAPER.name}", xlim=(0, 1), ylim=(0, 1.02))
        ax.legend(fontsize=6, loc="lower right")
    fig.suptitle("Single-pass ROC curves against a baseline learned from separate intact passes", fontsize=10)
    return save_figure(fig, out / "detection_roc.png")


def _plot_map(groups: dict, out: Path, methods_: tuple[str, ...], grades: tuple[str, ...],
              geoms: tuple[Geometry, ...]) -> str:
    fig = new_figure(4.0 + 1.5 * len(geoms), 1.6 + (0.9 + 0.45 * len(grades)) * len(methods_))
    axes = np.atleast_1d(fig.subplots(len(methods_), 1))
    for ax, method in zip(axes, methods_, strict=True):
        grid = np.full((len(grades), len(geoms)), np.nan)
        for i, grade in enumerate(grades):
            for j, g in enumerate(geoms):
                ev = groups.get((method, g.name, grade))
                if ev is not None:
                    grid[i, j] = ev["support_fixed"]["roc_detection"]
        im = ax.imshow(grid, vmin=0, vmax=1, cmap="RdYlGn", aspect="auto")
        for (i, j), v in np.ndenumerate(grid):
            ax.text(j, i, "-" if np.isnan(v) else f"{v:.2f}", ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(geoms)), [g.name for g in geoms], rotation=30, ha="right", fontsize=7)
        ax.set_yticks(range(len(grades)), grades, fontsize=7)
        ax.set_title(f"method {method}", fontsize=9)
    fig.colorbar(im, ax=list(axes), label=f"support_fixed detected at {FALSE_ALARM:.0%} false alarm\n"
                                          "(ROC point: the intact test passes' quantile)")
    fig.suptitle("Detection map: sensor grade x convoy geometry (single pass)", fontsize=10)
    return save_figure(fig, out / "detection_map.png")


def table(groups: dict) -> str:
    rows = []
    for (method, geom, grade), ev in groups.items():
        sf, sl = ev["support_fixed"], ev["stiffness_loss"]
        rows.append([method, geom, grade, fmt(ev["intact_mean"]), fmt(sf["mean"]), fmt(sf["auc"], 3),
                     fmt(sf["detection"], 2), fmt(ev["false_alarm"], 2), fmt(sf["roc_detection"], 2), sf["passes"],
                     fmt(sl["auc"], 3), fmt(sl["detection"], 2), sl["passes"]])
    header = ["method", "geometry", "sensors", "MAC intact", "MAC sf", "AUC sf", "det. sf", "FA", "det. sf (ROC)",
              "passes sf", "AUC sl", "det. sl", "passes sl"]
    return md_table(header, rows)


def _paper_comparison(groups: dict, methods_: tuple[str, ...]) -> str:
    rows = []
    for grade, paper in PAPER_FIG13.items():
        for method in methods_:
            ev = groups.get((method, PAPER.name, grade))
            if ev is None:
                continue
            sine = ev["sine_means"]
            rows.append([grade, method, f"{sine['intact']:.3f} / {sine['support_fixed']:.3f}",
                         f"{paper.get('intact', '-')} / {paper.get('support_fixed', '-')}",
                         f"{ev['intact_mean']:.3f} / {ev['support_fixed']['mean']:.3f}",
                         ev["support_fixed"]["passes"], paper["passes"]])
    header = ["noise (Sec. 3.2.3)", "method", "MAC vs sines, intact / sf", "paper's (Fig. 13)",
              "MAC vs learned, intact / sf", "passes sf", "paper's passes"]
    return md_table(header, rows)


def analyse(rows: list[dict], out: Path, quick: bool) -> str:
    groups = group_scores(rows)
    if not groups:
        raise StudyError("study detection: no group has valid passes in every role (see detection.csv)")
    methods_ = tuple(m for m in available_methods() if any(k[0] == m for k in groups))
    plan = _plan(quick)
    grades = tuple(dict.fromkeys(g for _, g, _ in plan if g not in PAPER_GRADES))
    geoms = QUICK_GEOMETRIES if quick else GEOMETRIES
    n_train, n_test = PASSES[quick]
    text = [
        f"Per pass: averaged MAC (Eq. 29) against a baseline learned from {n_train} separate intact passes as "
        "`bridge-monitor baseline build` learns it (mean shapes of every other pass; the threshold is an order "
        f"statistic of the remaining passes' MACs for a {FALSE_ALARM:.0%} false alarm). {n_test} test passes "
        "per state. AUC: probability that a damaged pass has the lower MAC (0.5 = chance). det.: damaged passes "
        "below the threshold; FA: intact test passes below it (the achieved false alarm); det. (ROC): damaged "
        "passes below the 5 % quantile of the intact test passes (what a well-learned threshold gives, free of "
        "one small baseline's luck: its threshold is the lowest of "
        f"{n_train // 2} held-out MACs; the detection map shows this column). passes: per state for "
        "a two-sample t-test at alpha 0.05, power 0.8 ('inverted': damaged MACs are not lower). sf = "
        "support_fixed, sl = stiffness_loss. GD1 road, trucks on, constant speed unless said. With ideal "
        "sensors every pass of a state is the same, so any change of the shapes is detected (AUC 1) and the "
        "table says only whether the estimate moves at all; 'MAC intact' there is against the learned shapes.",
        "",
        table(groups),
        "",
        "The paper's Fig. 13 (relative noise on both signals, Sec. 3.2.3) beside ours, paper geometry:",
        "",
        _paper_comparison(groups, methods_),
        "",
        f"![ROC]({_plot_roc(groups, out, methods_, grades)})",
        "",
        f"![detection map]({_plot_map(groups, out, methods_, grades, geoms)})",
    ]
    return "\n".join(text)


STUDY = Study("detection", "Detection of damage per pass: sensor grades, convoys, methods (beyond the paper)",
              cases, analyse, report="detection_report.md", heading="Detection study (beyond the paper)")
