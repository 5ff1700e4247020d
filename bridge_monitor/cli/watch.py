"""``bridge-monitor watch``: live terminal view of a running graph's MAC and diagnostics."""

from __future__ import annotations

from bridge_monitor.cli.common import add_verify_key_argument, keyring_from_args
from bridge_monitor.errors import BridgeMonitorError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "watch",
        help="live view of a running graph's passes and dropped passes (/diagnostics) and assessment records",
        description="Print one line per pass (scenario, MAC per mode, mean, state) or per dropped pass "
        "(vehicle, reason) for the graph in NAMESPACE, and one 'record' line per assessment record with its "
        "verification (signed, unsigned, FORGED). Uses ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE.",
    )
    p.add_argument("--namespace", "-n", default="/", help="the graph's namespace (default /)")
    p.add_argument("--count", type=int, default=0, help="exit after this many passes (default 0: run until Ctrl-C)")
    p.add_argument("--timeout", type=float, default=0.0, help="exit with status 1 after this many seconds")
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    add_verify_key_argument(p, "the assessment records")
    p.set_defaults(func=_run)


def _run(args) -> int:
    if args.count < 0:
        raise BridgeMonitorError(f"--count must be >= 0, got {args.count}")
    if args.timeout < 0:
        raise BridgeMonitorError(f"--timeout must be >= 0, got {args.timeout}")
    ns = args.namespace.strip("/")
    if ns and not all(part.replace("_", "a").isalnum() and not part[0].isdigit() for part in ns.split("/")):
        raise BridgeMonitorError(f"--namespace {args.namespace!r} is not a valid ROS namespace")
    keyring = keyring_from_args(args)
    from bridge_monitor.ros.watch import run

    return run(args.namespace, args.count, args.timeout, args.json, keyring)
