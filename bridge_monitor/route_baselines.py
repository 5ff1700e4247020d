"""Which baseline a pass is judged against: the estimator's one baseline, or its bridge's on a route (core).

Without a route every pass is compared with one baseline (sines or a file). With a route each pass is
compared with the baseline of the bridge it names (``PassData.bridge_id``); a pass of a bridge the
route does not have, or one that gives another number of modes than the route expects, is refused
with a reason rather than compared with the wrong shapes.
"""

from __future__ import annotations

from dataclasses import dataclass

from bridge_monitor.errors import InputError
from bridge_monitor.estimation import load_baseline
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

    baseline: object
    modes: int | None = None


class BridgeBaselines:
    """The judge of each pass: ``judge(bridge_id)`` -> (Judge, None) or (None, reason)."""

    def __init__(self, method: str, baseline: str = "sine", route: str = ""):
        self.route: Route | None = None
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
        out = []
        for j in self.judges.values():
            if all(j.baseline is not b for b in out):
                out.append(j.baseline)
        return out

    def judge(self, bridge_id: str) -> tuple[Judge | None, str | None]:
        if self.route is None:
            return self.judges[None], None
        j = self.judges.get(bridge_id)
        if j is None:
            return None, (f"pass of bridge {bridge_id!r}, which route {self.route.name!r} does not have "
                          f"(bridges: {', '.join(self.judges)})")
        return j, None

    @staticmethod
    def modes_problem(judge: Judge, bridge_id: str, mode_count: int) -> str | None:
        if judge.modes is None or mode_count == judge.modes:
            return None
        return (f"bridge {bridge_id}: the route expects {judge.modes} modes, the pass gives {mode_count} "
                "(the convoy's fixed points or the baseline decide it)")
