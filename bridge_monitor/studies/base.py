"""What every study module provides, and the case definitions they share."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from bridge_monitor.studies.cases import pass_case
from bridge_monitor.studies.runner import Case

#: The paper's default pass (Sec. 3.2.1): GD1, 10 m/s, four monitoring vehicles, 10 t trucks.
DEFAULT_PROFILE = "GD1"
DEFAULT_SPEED = 10
DEFAULT_VEHICLES = 4
DEFAULT_TRUCK_MASS = 10000

#: Scenario names of the paper's three states; "damage 1" and "damage 2" in the paper.
STATES = ("intact", "support_fixed", "stiffness_loss")
STATE_LABELS = {
    "intact": "intact",
    "support_fixed": "damage 1 (support fixed)",
    "stiffness_loss": "damage 2 (EI -40 %)",
}
STATE_COLOURS = {"intact": "tab:blue", "support_fixed": "tab:red", "stiffness_loss": "tab:green"}

PROFILES = ("EG1", "EG2", "EG3", "GD1", "GD2", "GD3", "ST1", "ST2", "ST3")


@dataclass(frozen=True)
class Study:
    """``cases(quick)`` lists the work; ``analyse(rows, out_dir, quick)`` writes PNGs and returns markdown."""

    name: str
    title: str
    cases: Callable[[bool], list[Case]]
    analyse: Callable[[list[dict], Path, bool], str]
    #: The report's file name and heading when the study runs alone; ``all`` writes report.md.
    report: str = "report.md"
    heading: str = "Parametric studies of the paper's Section 3.2"


def overrides(
    profile: str = DEFAULT_PROFILE,
    speed: float = DEFAULT_SPEED,
    vehicles: int = DEFAULT_VEHICLES,
    truck_mass: float = DEFAULT_TRUCK_MASS,
) -> list[str]:
    """Scenario overrides for one pass; every study axis is always stated, so the CSV is explicit."""
    return [
        f"road.profile={profile}",
        f"convoy.speed={speed}",
        f"convoy.monitoring.count={vehicles}",
        f"convoy.trucks.mass={truck_mass}",
        "sensors.noise=0",
    ]


def pass_definition(study: str, state: str, **axes) -> Case:
    """A noise-free pass case for ``state`` with the given axes (see ``overrides``)."""
    labels = {
        "state": state,
        "profile": axes.get("profile", DEFAULT_PROFILE),
        "speed": axes.get("speed", DEFAULT_SPEED),
        "vehicles": axes.get("vehicles", DEFAULT_VEHICLES),
        "truck_mass": axes.get("truck_mass", DEFAULT_TRUCK_MASS),
    }
    name = f"{state}/" + "/".join(f"{k}={v}" for k, v in labels.items() if k != "state")
    return Case(study, name, pass_case, {"scenario": state, "overrides": overrides(**axes)}, labels)
