"""``bridge-monitor assess BAG --route FILE``: any rosbag2 bag, every crossing of every bridge of a route.

No project metadata is needed: the route places the bridges, ``--topic-map`` names the recorded
topics and ``--vehicle-count`` the convoy size. Passes are cut by the sync node's core
(``route_passes.RouteAssembler``), so a bag gives the passes a live sync node with the same route
would have published. Results are grouped per bag, then per bridge; each names its bag, bridge and
crossing (the bridge's pass sequence in that bag, with its first and last stamp).
"""

from __future__ import annotations

from bridge_monitor.cli import route_bags
from bridge_monitor.cli.assess import shared as A
from bridge_monitor.cli.baseline import given_conditions
from bridge_monitor.cli.common import keyring_from_args, print_json
from bridge_monitor.cli.estimation_args import config as estimation_config
from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.route import Bridge, load_route

#: Options of the scenario/bag path that a route assessment refuses rather than ignores.
_NOT_WITH_ROUTE = (("simulate", "--simulate"), ("passes", "--passes"), ("baseline", "--baseline"),
                   ("save_baseline", "--save-baseline"), ("plot", "--plot"))


def add_arguments(p) -> None:
    route_bags.add_arguments(p, "route file (YAML: bridges with id, start, length, modes, baseline); assesses every "
                                "crossing of each bridge in BAGs recorded by any rosbag2 writer (no metadata needed)")


def check_args(args) -> None:
    """--vehicle-count and --topic-map belong to --route; --route refuses what it would not use."""
    route_bags.check_arguments(args)
    if not args.route:
        return
    for attr, flag in _NOT_WITH_ROUTE:
        if getattr(args, attr):
            raise BridgeMonitorError(f"{flag} is not used with --route (the route gives each bridge's baseline)"
                                     if attr == "baseline" else f"{flag} is not used with --route")
    if not args.bags:
        raise BridgeMonitorError("--route needs one or more BAG paths (a bag folder, a .mcap file or a folder of bags)")


class _BridgeSetup:
    """One bridge's baseline, threshold and where the threshold came from, as the options decide them."""

    def __init__(self, bridge: Bridge, args):
        from bridge_monitor.estimation.baseline import load_baseline

        self.bridge = bridge
        self.baseline = load_baseline(bridge.baseline) if bridge.baseline else None
        self.threshold, self.source = A.threshold(args, self.baseline)
        self.config = estimation_config(args, args.method, A.pairing(args, self.baseline), self.threshold)


def _assessor(route, est: dict, args, key):
    """The route's Assessor: each bridge's setup, the conditions given (--temperature, --truck-mass), the key."""
    from bridge_monitor.assessing.assessor import Assessor, BridgeSetup

    setups = {b.id: BridgeSetup(est[b.id].config, est[b.id].baseline, b.modes) for b in route.bridges}
    return Assessor(setups, route, key=key, given=given_conditions(args))


def _crossing(p, bag: str, assessor, e: _BridgeSetup) -> dict:
    """One crossing judged by the assessor (as the estimator node judges it): a baseline built for another
    bridge or method, or another mode count than the route's, gives an invalid assessment with the reason;
    the bag's other crossings still count."""
    from bridge_monitor.sync.passes import crossing_bounds_ns  # the estimator's cutting: not for --help

    judged = assessor.assess(p)
    first, last = crossing_bounds_ns(p)
    where = {"bag": bag, "bridge_id": e.bridge.id, "crossing": p.sequence,
             "crossing_start_ns": first, "crossing_end_ns": last}
    return {"assessment": judged.assessment, "record": judged.record,
            "entry": where | A.pass_dict(judged.assessment, e.baseline, e.source, judged.record)}


def _bag_group(path, route, est: dict, assessor, reader: route_bags.RouteBags, keyring) -> dict:
    res = reader.read(path)
    bag = str(path)
    bridges = []
    for b in route.bridges:
        done = [_crossing(p, bag, assessor, est[b.id]) for p in res.passes if p.bridge_id == b.id]
        for d, c in zip(done, A.check_recorded([path], [d["record"] for d in done], keyring), strict=True):
            d["checked"] = c
            d["entry"] = A.with_recorded(d["entry"], c)
        refused = [{"crossing": o.sequence, "reason": o.reason} for o in res.refused if o.bridge_id == b.id]
        for r in refused:
            route_bags.warn(f"{bag}: bridge {b.id} pass {r['crossing']} refused: {r['reason']}")
        bridges.append({"bridge": b, "done": done, "refused": refused})
    return {"bag": bag, "vehicles": res.passes[0].vehicle_count if res.passes else None, "bridges": bridges}


def _bridge_json(g: dict, e: _BridgeSetup) -> dict:
    b = g["bridge"]
    results = [d["assessment"] for d in g["done"]]
    return {"id": b.id, "name": b.name, "start": b.start, "length": b.length, "modes": b.modes,
            "baseline": str(b.baseline) if b.baseline else None,
            "assessments": [d["entry"] for d in g["done"]], "refused": g["refused"],
            "summary": A.summarise(results, e.baseline, e.threshold) if len(results) > 1 else None}


def _print_text(route, groups: list, est: dict) -> None:
    for grp in groups:
        print(f"bag {grp['bag']} (route {route.name}, {len(route.bridges)} bridges)")
        for g in grp["bridges"]:
            b, e = g["bridge"], est[g["bridge"].id]
            print(f"  bridge {b.id} ({b.name}, {b.start:g}..{b.end:g} m): "
                  f"{A.baseline_line(e.baseline, e.threshold, e.source)}")
            if not g["done"] and not g["refused"]:
                print("    no crossing")
            for d in g["done"]:
                print("    " + A.report(d["assessment"]).replace("\n", "\n    "))
                if d["checked"] is not None:
                    print(f"      {d['checked']['text']}")
            for r in g["refused"]:
                print(f"    pass {r['crossing']}: REFUSED: {r['reason']}")
            results = [d["assessment"] for d in g["done"]]
            if len(results) > 1:
                print("    " + A.summary_line(A.summarise(results, e.baseline, e.threshold)).replace("\n", "\n    "))


def run(args) -> int:
    from bridge_monitor.rosbag_io.reader import bag_paths

    check_args(args)
    route = load_route(args.route)
    reader = route_bags.RouteBags(args, route, estimation_config(args, args.method, "index"))
    paths = [p for b in args.bags for p in bag_paths(b)]
    key, keyring = A.signing_key(args), keyring_from_args(args)
    est = {b.id: _BridgeSetup(b, args) for b in route.bridges}
    assessor = _assessor(route, est, args, key)
    groups = [_bag_group(p, route, est, assessor, reader, keyring) for p in paths]
    done = [d for grp in groups for g in grp["bridges"] for d in g["done"]]
    if not done:
        raise BridgeMonitorError(f"no complete crossing of any bridge of route {route.name!r} in "
                                 f"{', '.join(map(str, paths))}")
    if args.store:
        A.store(args.store, [d["record"] for d in done], [e.baseline for e in est.values()], key)
    if args.json:
        print_json({"route": route.name, "route_file": route.source, "bags": [
            {"bag": grp["bag"], "vehicles": grp["vehicles"],
             "bridges": [_bridge_json(g, est[g["bridge"].id]) for g in grp["bridges"]]} for grp in groups]})
    else:
        _print_text(route, groups, est)
    invalid = [d["entry"] for d in done if not d["assessment"].valid]
    if invalid:
        if args.json:
            return 2
        i = invalid[0]
        raise BridgeMonitorError(f"{i['bag']}: bridge {i['bridge_id']} pass {i['crossing']}: {i['reason']}")
    return A.fail_on_recorded([d["checked"] for d in done], args.json)
