"""The assessor: one pass plus its bridge's setup becomes one judged, signed AssessmentRecord (core).

``Assessor`` is the single place where a PassData is estimated (Steps 1-4 of the paper, with the
configured method's estimator, built once per bridge), judged (``route_baselines.BridgeBaselines``:
the route's bridge, the baseline's compatibility, the expected mode count, then the conditions
check of ``estimation.conditions``) and made a record (``records.record.build_record``, signed with
the key when one is given). The estimator node, the fleet's workers and ``assess --route`` call it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from bridge_monitor.assessing.route_baselines import BridgeBaselines, Judge
from bridge_monitor.errors import InputError
from bridge_monitor.estimation import Assessment, EstimatorConfig, methods
from bridge_monitor.estimation.baseline import Baseline
from bridge_monitor.estimation.conditions import Conditions
from bridge_monitor.pass_data import PassData
from bridge_monitor.records.record import DEFAULT_BRIDGE_ID, AssessmentRecord, build_record, crossing
from bridge_monitor.records.signing import Key, sign
from bridge_monitor.route import Route


@dataclass(frozen=True)
class BridgeSetup:
    """How the passes of one bridge are estimated and judged.

    Attributes
    ----------
    config : EstimatorConfig
        The estimator's settings (method, pairing, threshold, ...); the threshold is the one the
        verdict uses (a learned baseline's, when the caller chose it).
    baseline : Baseline or None
        The baseline mode shapes; None: sines at the fixed points.
    modes : int or None
        The number of modes a pass must give (a route's ``modes``); None: any.
    """

    config: EstimatorConfig
    baseline: Baseline | None = None
    modes: int | None = None


@dataclass(frozen=True)
class Judged:
    """One pass assessed: the bridge it was judged for, the Assessment, its record and the baseline used.

    Attributes
    ----------
    bridge_id : str
        The pass's bridge (its own ``bridge_id``, else the assessor's default).
    assessment : Assessment
        Judged: invalid with a reason when refused, ``undetermined`` when outside the conditions.
    record : AssessmentRecord
        The assessment's record, signed when the assessor has a key.
    baseline : Baseline or None
        The baseline the pass was compared with (None: sines, or a bridge the route lacks).
    """

    bridge_id: str
    assessment: Assessment
    record: AssessmentRecord
    baseline: Baseline | None


class Assessor:
    """Turns each PassData into its judged, signed AssessmentRecord.

    Parameters
    ----------
    bridges : mapping of str or None to BridgeSetup
        Without a route: ``{None: setup}``, every pass judged by that one setup. With a route: one
        setup per bridge id of the route.
    route : Route, optional
        The route whose bridges the passes name (``PassData.bridge_id``); a pass of another bridge
        is refused (an invalid assessment with the reason).
    key : Key, optional
        The signing key of every record; None: records unsigned.
    default_bridge_id : str
        The bridge id of passes that name none.
    given : Conditions, optional
        Conditions the sensors do not measure (temperature [degC], truck mass [kg]); the speed is
        measured from each pass. None: unknown (not checked).
    fallback : EstimatorConfig, optional
        The settings an assessment of a bridge the route lacks is labelled with (method, threshold);
        default: the first setup's.

    Raises
    ------
    InputError
        When the bridges do not match the route (or there is more than one setup without one), or a learned
        baseline was built with other settings of its method's own than its setup's configuration.
    """

    def __init__(self, bridges: Mapping[str | None, BridgeSetup], route: Route | None = None, *,
                 key: Key | None = None, default_bridge_id: str = DEFAULT_BRIDGE_ID,
                 given: Conditions | None = None, fallback: EstimatorConfig | None = None):
        want = {b.id for b in route.bridges} if route is not None else {None}
        if set(bridges) != want or not bridges:
            raise InputError(f"assessor: bridge setups {sorted(map(str, bridges))} do not match "
                             f"{'route ' + repr(route.name) if route is not None else 'one bridge (key None)'}")
        for bridge_id, setup in bridges.items():  # a baseline of other method settings (Baseline.settings_problem)
            why = setup.baseline.settings_problem(setup.config) if setup.baseline is not None else None
            if why:
                raise InputError(why if bridge_id is None else f"bridge {bridge_id}: {why}")
        self.bridges = dict(bridges)
        self.route = route
        self.key = key
        self.default_bridge_id = default_bridge_id
        self.given = given
        self.fallback = fallback or next(iter(self.bridges.values())).config
        self.judges = BridgeBaselines.of({k: Judge(s.baseline, s.modes) for k, s in self.bridges.items()}, route)
        self.estimators = {k: methods.create(s.config, s.baseline) for k, s in self.bridges.items()}

    @classmethod
    def one(cls, config: EstimatorConfig, baseline: Baseline | None = None, **kwargs) -> Assessor:
        """An assessor of one bridge (no route): every pass against ``baseline``; ``kwargs`` as for the class."""
        return cls({None: BridgeSetup(config, baseline)}, **kwargs)

    def setup(self, bridge_id: str) -> BridgeSetup | None:
        """The setup that judges passes of ``bridge_id`` (None: the route lacks it)."""
        return self.bridges.get(bridge_id if self.route is not None else None)

    def assess(self, pass_data: PassData, given: Conditions | None = None) -> Judged:
        """One pass estimated, judged and made a (signed) record.

        Parameters
        ----------
        pass_data : PassData
        given : Conditions, optional
            This pass's known conditions in place of the assessor's ``given``.

        Returns
        -------
        Judged
        """
        where = crossing(pass_data, self.default_bridge_id)
        setup = self.setup(where.bridge_id)
        config = setup.config if setup is not None else self.fallback
        key = where.bridge_id if self.route is not None else None
        # run only for a bridge the route has (BridgeBaselines.assess), so its estimator exists
        _, a = self.judges.assess(pass_data, where.bridge_id, config.method, config.threshold,
                                  lambda p, _: self.estimators[key].run(p), given or self.given)
        baseline = setup.baseline if setup is not None else None
        return Judged(where.bridge_id, a, sign(build_record(a, where, baseline), self.key), baseline)
