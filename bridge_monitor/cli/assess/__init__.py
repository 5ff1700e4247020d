"""``bridge-monitor assess``: Steps 1-4 and the MAC assessment of simulated passes or recorded bags.

``single`` judges some bags or simulated passes against one baseline, ``route`` each bridge of a route against
its own, ``fleet`` many bags at once; ``shared`` holds what they have in common.
"""

from __future__ import annotations

from bridge_monitor.cli.assess import fleet, route, single
from bridge_monitor.cli.baseline import add_condition_arguments
from bridge_monitor.cli.common import (
    add_scenario_arguments,
    add_verify_key_argument,
    renamed_option,
    scenario_from_args,
)
from bridge_monitor.cli.estimation_args import add_estimation_arguments, resolve
from bridge_monitor.estimation import methods
from bridge_monitor.estimation.assessment import DEFAULT_THRESHOLD
from bridge_monitor.records.record import DEFAULT_BRIDGE_ID

# The estimation code (scipy.optimize, scipy.stats) is imported where it is used, not to print --help.


def register(sub) -> None:
    p = sub.add_parser("assess", help="estimate mode shapes (Steps 1-4) and assess the bridge by MAC")
    p.add_argument("bags", nargs="*", metavar="BAG",
                   help="rosbag2 bag(s) with recorded passes (a bag folder, a .mcap file; with --route also a "
                        "folder of bags)")
    p.add_argument("--simulate", action="store_true", help="simulate one pass of the scenario and assess it")
    add_scenario_arguments(p)
    p.add_argument("--passes", type=int, metavar="N",
                   help="with --simulate: N passes with consecutive sensors.noise_seed, and the decision over them")
    p.add_argument("--baseline", metavar="FILE",
                   help="baseline JSON (from 'baseline build', --save-baseline or an assessment; default: sines)")
    p.add_argument("--save-baseline", metavar="FILE", help="store the (first valid) assessment as a baseline")
    p.add_argument("--pairing", choices=("index", "best"), default=None,
                   help="mode pairing with the baseline: index (the paper, default) or best (assignment); "
                        "a learned baseline's own pairing by default")
    p.add_argument("--method", choices=methods.names(), default=None,
                   help="estimation method (default: with --simulate the one for the scenario's sensors, paper for the "
                        "paper's and robust or field for real ones, README 'Which method'; paper for bags): "
                        + "; ".join(f"{k}: {v}" for k, v in methods.describe().items()))
    p.add_argument("--threshold", type=float, default=None,
                   help="mac_mean at or above this is 'consistent' (default: the learned baseline's threshold, "
                        f"else {DEFAULT_THRESHOLD})")
    p.add_argument("--json", action="store_true", help="print the assessment(s) as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="draw the estimated mode shapes against the baseline")
    p.add_argument("--bridge-id", default=DEFAULT_BRIDGE_ID, metavar="ID",
                   help=f"bridge id of passes that name none (default {DEFAULT_BRIDGE_ID!r})")
    p.add_argument("--history", "--store", dest="store", metavar="FILE|URL",
                   action=renamed_option("--store", "--history"),
                   help="add the assessment records to this history database: an SQLite file or a PostgreSQL URL "
                        "(postgresql://user@host:port/db; docs/history.md), as the nodes' history parameter "
                        "(--store: its former name)")
    p.add_argument("--signing-key", metavar="FILE", help="sign every record with this key file (HMAC-SHA256, "
                                                         "owner-only file; docs/security.md)")
    add_verify_key_argument(p, "the assessment records recorded in the bags")
    add_condition_arguments(p)
    add_estimation_arguments(p)
    route.add_arguments(p)
    fleet.add_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    route.check_args(args)
    resolve(args, scenario_from_args(args) if args.simulate else None)  # every estimator setting given
    if fleet.wanted(args):
        return fleet.run(args)
    if args.route:
        return route.run(args)
    return single.run(args)
