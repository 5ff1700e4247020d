"""Which baseline a pass is judged against: the estimator's one baseline, or its bridge's on a route (core).

Without a route every pass is compared with one baseline (sines or a file). With a route each pass is
compared with the baseline of the bridge it names (``PassData.bridge_id``); a pass of a bridge the
route does not have, or one that gives another number of modes than the route expects, is refused
with a reason rather than compared with the wrong shapes. ``assess`` applies these checks and a
baseline's own (``Baseline.incompatibility``) the same way for the estimator node, the fleet and
``assess --route``: a refused pass is an invalid assessment, the other passes of its bag still count.
"""

from __future__ import annotations

from dataclasses import dataclass

from bridge_monitor.errors import InputError
from bridge_monitor.estimation import Assessment, conditions, load_baseline
from bridge_monitor.estimation.baseline import Baseline
from bridge_monitor.estimation.conditions import Conditions
from bridge_monitor.route import Route, load_route


def baseline_file(path: str, method: str):
    """The baseline of ``path`` (``"sine"``: None, the sine shapes); one built with another method is refused."""
    b = None if path == "sine" else load_baseline(path)
    if b is not None and b.method is not None and b.method != method:
        raise InputError(f"baseline {path} was built with estimator method {b.method!r}, this node runs {method!r}")
    return b


@dataclass(frozen=True)
class Judge:
    """A bridge's baseline (None: sines) and the number of modes its passes must give (None: any)."""

    baseline: Baseline | None
    modes: int | None = None


class BridgeBaselines:
    """The judge of each pass: ``judge(bridge_id)`` -> (Judge, None) or (None, reason)."""

    def __init__(self, method: str, baseline: str = "sine", route: str = ""):
        self.route: Route | None = None
        self.judges: dict[str | None, Judge]
        if route:
            if baseline != "sine":
                raise InputError("give either a route (each bridge's baseline) or baseline, not both")
            self.route = load_route(route)
            self.judges = {b.id: Judge(baseline_file(str(b.baseline), method) if b.baseline else None, b.modes)
                           for b in self.route.bridges}
        else:
            self.judges = {None: Judge(baseline_file(baseline, method))}

    @property
    def baselines(self) -> list:
        """Every distinct baseline (None for the sines), in route order."""
        out: list[Baseline | None] = []
        for j in self.judges.values():
            if all(j.baseline is not b for b in out):
                out.append(j.baseline)
        return out

    @classmethod
    def of(cls, judges: dict, route: Route | None = None) -> BridgeBaselines:
        """Judges already built: ``{bridge id: Judge}`` on ``route``, or ``{None: Judge}`` without one."""
        self = cls.__new__(cls)
        self.route, self.judges = route, dict(judges)
        return self

    def judge(self, bridge_id: str) -> tuple[Judge | None, str | None]:
        if self.route is None:
            return self.judges[None], None
        j = self.judges.get(bridge_id)
        if j is None:
            return None, (f"pass of bridge {bridge_id!r}, which route {self.route.name!r} does not have "
                          f"(bridges: {', '.join(str(b) for b in self.judges)})")
        return j, None

    @staticmethod
    def modes_problem(judge: Judge, bridge_id: str, mode_count: int) -> str | None:
        if judge.modes is None or mode_count == judge.modes:
            return None
        return (f"bridge {bridge_id}: the route expects {judge.modes} modes, the pass gives {mode_count} "
                "(the convoy's fixed points or the baseline decide it)")

    def assess(self, p, bridge_id: str, method: str, threshold: float, run,
               given: Conditions | None = None) -> tuple[Judge | None, Assessment]:
        """Pass ``p`` (PassData) of ``bridge_id`` judged: ``run(p, judge)`` -> Assessment, unless the route
        lacks the bridge or the baseline was built for another bridge length or method; then, or when the
        estimate gives another mode count than the route's, an invalid assessment with the reason. A valid
        assessment has its conditions checked (``conditions.judge``: the measured speed, and ``given``'s
        temperature and truck mass when known)."""
        judge, why = self.judge(bridge_id)
        if judge is not None and judge.baseline is not None:
            why = judge.baseline.incompatibility(p.bridge_length, method)
        a: Assessment | None = run(p, judge) if judge is not None and not why else None
        if judge is not None and a is not None and a.valid:
            why = self.modes_problem(judge, bridge_id, len(a.mac))
        if why or a is None:
            a = Assessment.invalid(why or "", sequence=p.sequence, vehicles=p.vehicle_count, threshold=threshold,
                                   method=method)
        elif judge is not None:
            g = given or Conditions()
            a = conditions.judge(a, judge.baseline, conditions.pass_conditions(p, g.temperature, g.truck_mass))
        return judge, a
