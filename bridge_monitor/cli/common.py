"""Arguments shared by subcommands: scenario selection and overrides, JSON output."""

from __future__ import annotations

import argparse
import json
import sys

from bridge_monitor.simulation.scenario import NAMED_SCENARIOS, Scenario, load_scenario


def key_value_action(flag: str, example: str) -> type[argparse.Action]:
    """A repeatable ``FLAG KEY=VALUE`` option; ``FLAG KEY VALUE`` is refused with one line naming the flag and
    the form, before argparse's "unrecognized arguments" (or VALUE taken for a positional)."""

    class KeyValue(argparse.Action):
        def __call__(self, parser, namespace, value, option_string=None):
            if "=" not in value:
                parser.exit(2, f"bridge-monitor: error: {flag} {value!r}: expected KEY=VALUE, e.g. {example}\n")
            getattr(namespace, self.dest).append(value)

    return KeyValue


_SetAction = key_value_action("--set", "--set convoy.speed=12")


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scenario", "-s", default="intact", metavar="S",
        help=f"a named scenario ({', '.join(NAMED_SCENARIOS)}) or a YAML file (default: intact)",
    )
    parser.add_argument(
        "--set", dest="overrides", action=_SetAction, default=[], metavar="KEY=VALUE",
        help="override a scenario key, e.g. --set convoy.speed=12 (repeatable; values are YAML)",
    )


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    return load_scenario(args.scenario, args.overrides)


def warn(msg: str) -> None:
    """One ``bridge-monitor: warning: ...`` line on stderr (the run goes on)."""
    print(f"bridge-monitor: warning: {msg}", file=sys.stderr)


def renamed_option(old: str, new: str) -> type[argparse.Action]:
    """The action of an option renamed from ``old`` to ``new``: both store the value, ``old`` with one deprecation
    warning (one name per setting: the option takes the node parameter's name)."""

    class Renamed(argparse.Action):
        def __call__(self, parser, namespace, value, option_string=None):
            if option_string == old:
                warn(f"{old} is deprecated: it is now {new} (same meaning; the old name will go)")
            setattr(namespace, self.dest, value)

    return Renamed


def print_json(obj) -> None:
    print(json.dumps(obj, indent=2, allow_nan=False))


def add_verify_key_argument(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--verify-key", metavar="FILE", action="append", default=[],
                        help=f"key file to verify {what} with (repeatable: keys are chosen by key id); with a key, "
                             "records that do not verify are shown as unsigned or FORGED (docs/security.md)")


def keyring_from_args(args):
    from bridge_monitor.records.signing import Keyring

    return Keyring.load(args.verify_key)
