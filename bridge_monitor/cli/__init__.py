"""The ``bridge-monitor`` command. Each subcommand is a module with ``register(subparsers)``."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings

from bridge_monitor.errors import BridgeMonitorError

#: Subcommand modules, in the order ``--help`` lists them.
SUBCOMMANDS = ("modes", "simulate", "assess", "baseline", "design", "route", "study", "watch", "history", "bag")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bridge-monitor",
        description="Drive-by bridge screening: simulate convoys, estimate mode shapes, assess by MAC.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"bridge_monitor.cli.{name}").register(sub)
    return parser


def _one_line(message, category, *_args, **_kwargs) -> None:
    """A core module's FutureWarning (a former scenario key, scenario.py) as one ``bridge-monitor: warning:`` line."""
    print(f"bridge-monitor: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    try:
        with warnings.catch_warnings():  # restores the warning display on the way out
            warnings.simplefilter("default", FutureWarning)
            warnings.showwarning = _one_line
            args = build_parser().parse_args(argv)  # building it may load method plugins (InputError)
            return int(args.func(args) or 0)
    except BridgeMonitorError as exc:
        print(f"bridge-monitor: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bridge-monitor: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `bridge-monitor assess ... | head`: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
