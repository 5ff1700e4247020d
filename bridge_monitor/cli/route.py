"""``bridge-monitor route``: write the route file of a scenario's road, or check a route file."""

from __future__ import annotations

from pathlib import Path

from bridge_monitor.cli.common import add_scenario_arguments, print_json, scenario_from_args
from bridge_monitor.errors import BridgeMonitorError


def register(sub) -> None:
    p = sub.add_parser("route", help="write the route file of a scenario's bridges, or check a route file")
    add_scenario_arguments(p)
    p.add_argument("--id", default="A", metavar="ID",
                   help="id of the scenario's own bridge (default %(default)s; road.bridges carry theirs)")
    p.add_argument("--name", metavar="TEXT", help="the route's name (default: the scenario's)")
    p.add_argument("--output", "-o", metavar="FILE", help="write the route here (default: print it)")
    p.add_argument("--check", metavar="FILE", help="read and check a route file and list its bridges instead")
    p.add_argument("--json", action="store_true", help="with --check: print the route as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from bridge_monitor.route import load_route, route_from_scenario, route_to_yaml

    if args.check:
        if args.output or args.overrides or args.scenario != "intact" or args.name:
            raise BridgeMonitorError("--check reads a route file; --scenario, --set, --name and --output do not apply")
        return _report(load_route(args.check), args.json)
    if args.json:
        raise BridgeMonitorError("--json applies to --check only (the route file itself is YAML)")
    text = route_to_yaml(route_from_scenario(scenario_from_args(args), args.id, args.name))
    if not args.output:
        print(text, end="")
        return 0
    from bridge_monitor.studies.runner import atomic_write_text

    atomic_write_text(Path(args.output), text)
    print(f"wrote {args.output}")
    return 0


def _report(route, as_json: bool) -> int:
    if as_json:
        print_json({"name": route.name, "frame": route.frame, "bridges": [
            {"id": b.id, "name": b.name, "start": b.start, "length": b.length, "modes": b.modes,
             "baseline": None if b.baseline is None else str(b.baseline)} for b in route.bridges]})
        return 0
    print(f"route {route.name!r}, frame {route.frame!r}: {len(route.bridges)} bridge(s)")
    for b in route.bridges:
        print(f"  {b.id}: {b.name}, [{b.start:g}, {b.end:g}] m, {b.modes} modes, "
              f"baseline {b.baseline if b.baseline else 'sine shapes'}")
    return 0
