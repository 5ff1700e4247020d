"""``assess BAG...`` / ``assess --simulate``: the passes of some bags, or simulated ones, against one baseline."""


from __future__ import annotations

import dataclasses

# The estimation code (scipy.optimize, scipy.stats) is imported where it is used, not to print --help.
from bridge_monitor.cli.assess import shared as S
from bridge_monitor.cli.baseline import (
    bag_passes,
    check_pass_count,
    given_conditions,
    progress,
    simulated_passes,
)
from bridge_monitor.cli.common import (
    keyring_from_args,
    scenario_from_args,
)
from bridge_monitor.cli.estimation_args import config as estimation_config
from bridge_monitor.errors import BridgeMonitorError


def check_fresh(sc, n: int, baseline) -> None:
    """Warn when simulated passes reuse the noise seeds a simulated baseline was learned from."""
    from bridge_monitor.estimation.baseline import json_numbers

    info = getattr(baseline, "info", None) or {}
    seeds = info.get("noise_seeds")
    if info.get("source") != "simulated" or not isinstance(seeds, list) or len(seeds) != 2:
        return
    mine, theirs = json_numbers(sc.to_dict()), info.get("scenario")
    if not isinstance(theirs, dict):
        return
    seed = mine["sensors"].pop("noise_seed")
    theirs = {**theirs, "sensors": {k: v for k, v in dict(theirs.get("sensors", {})).items() if k != "noise_seed"}}
    if mine == theirs and seed <= seeds[1] and seed + n - 1 >= seeds[0]:
        S.warn(f"noise seeds {seed}..{seed + n - 1} overlap the baseline's {seeds[0]}..{seeds[1]}: these are not "
              "fresh healthy passes (set sensors.noise_seed)")


def gather_passes(args, baseline, config=None, conditions: list | None = None):
    """(passes iterable, count); each pass's Conditions are appended to ``conditions`` as it is yielded."""
    if args.simulate and args.bags:
        raise BridgeMonitorError("give either --simulate or BAG paths, not both")
    if args.passes is not None and not args.simulate:
        raise BridgeMonitorError("--passes needs --simulate (bags give their recorded passes)")
    if args.simulate:
        from bridge_monitor.simulation import simulate

        n = 1 if args.passes is None else check_pass_count(args.passes)
        sc = scenario_from_args(args)
        check_fresh(sc, n, baseline)
        return numbered(simulated_passes(simulate(sc), n, conditions)), n
    if not args.bags:
        raise BridgeMonitorError("nothing to assess: give --simulate or one or more BAG paths")
    passes = bag_passes(args.bags, config, conditions)
    return passes, len(passes)


def numbered(passes):
    for k, p in enumerate(passes):
        yield dataclasses.replace(p, sequence=k)


def checked_passes(passes, baseline, method, lengths: list):
    """The passes, refusing (one line) a learned baseline for another bridge or estimator method (one built
    with other settings of the method's own is refused by the Assessor, ``Baseline.settings_problem``).

    Appends each pass's bridge length to ``lengths``."""
    for p in passes:
        lengths.append(p.bridge_length)
        why = baseline.incompatibility(p.bridge_length, method) if baseline is not None else None
        if why:
            raise BridgeMonitorError(why)
        yield p


def run(args) -> int:
    """``assess BAG...`` or ``assess --simulate``: every pass against one baseline."""
    from bridge_monitor.estimation.baseline import load_baseline, save_baseline

    baseline = load_baseline(args.baseline) if args.baseline else None
    key, keyring = S.signing_key(args), keyring_from_args(args)
    threshold, source = S.threshold(args, baseline)
    config = estimation_config(args, args.method, S.pairing(args, baseline), threshold)
    from bridge_monitor.assessing.assessor import Assessor

    conditions: list = []
    passes, n = gather_passes(args, baseline, config, conditions)
    lengths: list[float] = []
    checked = checked_passes(passes, baseline, config.method, lengths)
    assessor = Assessor.one(config, baseline, key=key, default_bridge_id=args.bridge_id)
    # each pass's conditions are known once it is yielded (gather_passes appends them)
    judged = [assessor.assess(p, given_conditions(args, conditions[k]))
              for k, p in enumerate(progress(checked, n, "estimating"))]
    results, records = [j.assessment for j in judged], [j.record for j in judged]
    checks = S.check_recorded(args.bags, records, keyring)
    refused = next((a for a in results if not a.valid and (a.reason or "").startswith("baseline ")), None)
    if refused is not None:  # the baseline does not fit the pass (fixed points, mode count)
        raise BridgeMonitorError(refused.reason)
    if args.save_baseline:
        first = next((a for a in results if a.valid), None)
        if first is None:
            raise BridgeMonitorError(f"no valid assessment to save as a baseline: {results[0].reason}")
        save_baseline(first, args.save_baseline)
    if args.plot:
        from bridge_monitor.estimation.plot import plot_mode_shapes

        plot_mode_shapes(results, args.plot, baseline, lengths[0] if lengths else None, S.source_name(args))
    if args.store:
        S.store(args.store, records, baseline, key)
    S.output(args, results, baseline, threshold, source, records, checks)
    invalid = [a for a in results if not a.valid]
    if invalid:
        if args.json:
            return 2
        raise BridgeMonitorError(f"pass {invalid[0].sequence}: {invalid[0].reason}")
    return S.fail_on_recorded(checks, args.json)
