"""``bridge-monitor bag repair BAG``: rewrite a damaged bag (a killed recorder's) as a complete one."""

from __future__ import annotations

from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("bag", help="bag tools: repair a bag left by a killed recorder")
    sub = p.add_subparsers(dest="bag_command", required=True, metavar="ACTION")
    r = sub.add_parser(
        "repair",
        help="rewrite what is readable of a damaged bag as a complete bag, and say what was lost",
        description="Read every complete chunk of BAG (a recorder killed mid-pass leaves its open file without "
        "index or footer, and no metadata.yaml) and write it to OUT as a complete MCAP bag with metadata.yaml "
        "and CRCs. The bridge geometry comes from the bag's metadata.yaml or the recorder's custom_data.yaml.",
    )
    r.add_argument("bag", metavar="BAG", help="the damaged bag directory or .mcap file")
    r.add_argument("--out", "-o", metavar="OUT", help="the new bag directory (default: BAG-repaired)")
    r.set_defaults(func=_repair)


def _repair(args) -> int:
    from bridge_monitor.rosbag_io.repair import repair_bag

    src = Path(args.bag)
    out = Path(args.out) if args.out else src.with_name(f"{src.name.removesuffix('.mcap')}-repaired")
    report = repair_bag(src, out)
    print(f"repaired {report.summary()}")
    if report.custom_from == "none":
        print("bridge-monitor: warning: no bridge geometry in the bag: assess needs --scenario for it")
    return 0
