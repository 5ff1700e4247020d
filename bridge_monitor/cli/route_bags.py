"""Passes of any rosbag2 bag along a route: the ``--route``/``--vehicle-count``/``--topic-map``/``--frame`` options
and the one reader that ``assess BAG --route`` and ``baseline build BAG --route`` share.

No project metadata is needed: the route places the bridges, ``--topic-map`` names the recorded topics,
``--frame`` the recorded frame ids and ``--vehicle-count`` the convoy size. The passes are cut by the sync
node's core (``sync.route_passes.RouteAssembler`` through ``rosbag_io.read_bag_passes``), so a bag gives
the passes a live sync node with the same route would have published.
"""

from __future__ import annotations

from bridge_monitor.cli.common import renamed_option, warn
from bridge_monitor.errors import BridgeMonitorError
from bridge_monitor.msgs.pass_message import MAX_VEHICLES


def add_arguments(p, route_help: str) -> None:
    """The four options; ``route_help`` says what the command does with the route."""
    p.add_argument("--route", metavar="FILE", help=route_help)
    p.add_argument("--vehicle-count", "--vehicles", dest="vehicles", type=int, metavar="N",
                   action=renamed_option("--vehicles", "--vehicle-count"),
                   help="with --route: vehicles in the convoy, as the sync node's vehicle_count (default: the largest "
                        "vehicle number of the topics; --vehicles: its former name)")
    p.add_argument("--topic-map", nargs="+", action="extend", default=[], metavar="vehicle_I/KIND=TOPIC",
                   help="with --route: the recorded topic of a channel, e.g. vehicle_1/imu=/van1/imu "
                        "(KIND imu, laser or odom; unmapped channels keep vehicle_I/KIND)")
    p.add_argument("--frame", nargs="+", action="extend", default=[], metavar="KIND=TEMPLATE",
                   help="with --route: the frame_id of vehicle {i}'s imu, laser or base (odometry child) frame, "
                        "e.g. imu={i}/imu_link (default vehicle_{i}/imu_link, ...; the odometry's is the route's)")


def check_arguments(args) -> None:
    """--vehicle-count, --topic-map and --frame belong to --route; --vehicle-count within the message's bounds."""
    if not args.route:
        if args.vehicles is not None or args.topic_map or args.frame:
            raise BridgeMonitorError("--vehicle-count, --topic-map and --frame need --route")
        return
    if args.vehicles is not None and not 1 <= args.vehicles <= MAX_VEHICLES:
        raise BridgeMonitorError(f"--vehicle-count must be in 1..{MAX_VEHICLES}, got {args.vehicles}")


def parse_frames(items) -> dict[str, str]:
    """``["imu={i}/imu_link", ...]`` -> PassAssembler frames (``base`` is the odometry child frame)."""
    keys = {"imu": "imu", "laser": "laser", "base": "child"}
    out = {}
    for item in items:
        kind, sep, template = item.partition("=")
        if not sep or kind not in keys or not template:
            raise BridgeMonitorError(f"--frame {item!r}: expected imu|laser|base=TEMPLATE, e.g. imu={{i}}/imu_link")
        out[keys[kind]] = template
    return out




class RouteBags:
    """How to read the bags of one command: the route, the topic map and frames, the estimator settings."""

    def __init__(self, args, route, estimator_config):
        from bridge_monitor.rosbag_io.reader import parse_topic_map

        self.route = route
        self.vehicles = args.vehicles
        self.topic_map = parse_topic_map(args.topic_map)
        self.frames = parse_frames(args.frame)
        self.config = estimator_config

    def read(self, path):
        """``rosbag_io.BagPasses`` of the bag at ``path``: every crossing of every bridge of the route.

        Storage damage is warned about (what was readable is used); a bag whose samples are all on
        unexpected frame ids, so that no pass could be placed, is warned about too."""
        from bridge_monitor.rosbag_io import read_bag_passes

        res = read_bag_passes(path, self.vehicles, route=self.route, topic_map=self.topic_map,
                              frames=self.frames, estimator_config=self.config)
        if res.stopped:
            warn(f"{path}: bag damaged, read what was readable: {res.stopped}")
        bad = sum(s.bad_frame for s in res.stats)
        if bad and not res.passes:
            warn(f"{path}: {bad} samples on unexpected frame ids (see --frame and the route's frame)")
        return res
