"""``--estimation KEY=VALUE`` and ``--estimation-file FILE``: every estimator setting on the command line.

The settings are the fields of :class:`~bridge_monitor.estimation.EstimatorConfig` (its schema,
``estimation/config.py``) and each method's own (``robust.smoothing``, declared with the method). Sources,
later ones winning: a simulated scenario's ``estimation:`` section (without a ``method`` there, the method
for its sensors, ``Scenario.method_for_sensors``), ``--estimation-file``, each ``--estimation``, then
``--method``/``--pairing``/``--threshold`` (which must not contradict an ``--estimation`` of the same key). A
setting of a method other than the one chosen is refused in one line (it would change nothing).
:func:`resolve` puts the result on ``args``: ``args.method``, ``args.pairing`` and ``args.threshold`` (None:
not given, so a learned baseline's own pairing and threshold apply) and ``args.estimation_values`` (the other
settings given, by name).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from bridge_monitor.cli.common import key_value_action, warn
from bridge_monitor.config_schema import Refused, coerce, suggestion, typed_inf
from bridge_monitor.errors import BridgeMonitorError, InputError
from bridge_monitor.estimation.config import KEYS, EstimatorConfig, all_keys, flatten, from_parameters

#: Settings with their own flags.
FLAGGED = ("method", "pairing", "threshold")
EXAMPLE = "--estimation knot_spacing_s=0.2 --estimation robust.smoothing=3e-3"


_EstimationAction = key_value_action("--estimation", EXAMPLE)


def add_estimation_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--estimation", dest="estimation", action=_EstimationAction, default=[], metavar="KEY=VALUE",
        help=f"an estimator setting, e.g. {EXAMPLE} (repeatable; values are YAML 1.2; KEY may be written "
             "estimation.KEY); keys: " + ", ".join(KEYS) + "; a method's own: METHOD.KEY, "
             + ", ".join(k for k in all_keys() if k not in KEYS) + " (docs/estimation.md, 'Configuration')")
    parser.add_argument(
        "--estimation-file", metavar="FILE.yaml",
        help="estimator settings from a YAML file: its 'estimation:' mapping (a scenario file's section "
             "works), or a ROS parameters file such as config/estimation.yaml; --estimation wins over it")


def _parse(text: str) -> tuple[str, object]:
    from bridge_monitor.simulation.scenario import yaml_load

    name, raw = (part.strip() for part in text.split("=", 1))
    name, known = name.removeprefix("estimation."), all_keys()
    if name not in known and not any(name in k.old_names for k in known.values()):
        hint = suggestion(name, known) or (" (scenario keys go to --set)" if "." in name else "")
        raise InputError(f"--estimation {text!r}: unknown estimator setting {name!r}{hint} "
                         f"(known: {', '.join(known)})")
    name = next(iter(flatten({name: None}, warn=lambda line: warn(f"--estimation: {line}"))))  # a former name
    value = typed_inf(known[name], yaml_load(raw, f"--estimation {name}") if raw else "")
    try:
        return name, coerce(known[name], value)
    except Refused as exc:
        raise InputError(f"--estimation {name}: {exc}") from None


def load_file(path: str | Path) -> dict:
    """The settings of an estimation file: its ``estimation:`` mapping, or a ROS parameters file's one section."""
    from bridge_monitor.simulation.scenario import read_text_file, yaml_load

    where = f"--estimation-file {str(path)!r}"
    doc = yaml_load(read_text_file(Path(path), "--estimation-file"), where)
    if not isinstance(doc, dict):
        raise InputError(f"{where}: expected a mapping with an 'estimation:' section")
    if "estimation" in doc:
        section = doc["estimation"] or {}
        if not isinstance(section, dict):
            raise InputError(f"{where}: 'estimation' must be a mapping of settings, got {section!r}"[:200])
        try:
            return flatten(section, warn=lambda line: warn(f"{where}: {line}"))
        except InputError as exc:
            raise InputError(f"{where}: estimation: {exc}") from None
    ros = [v for v in doc.values() if isinstance(v, dict) and "ros__parameters" in v]
    if len(doc) == 1 and len(ros) == 1 and isinstance(ros[0]["ros__parameters"], dict):
        params = {k: v for k, v in ros[0]["ros__parameters"].items() if k != "use_sim_time"}
        try:
            return from_parameters(params, warn=lambda line: warn(f"{where}: {line}"))
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
    raise InputError(f"{where}: no 'estimation:' section (or one ROS parameters section)")


def resolve(args, scenario=None) -> dict:
    """All the estimator settings given (see the module docstring), checked; sets them on ``args``."""
    values = dict(scenario.estimator_config().changed()) if scenario is not None else {}
    if getattr(args, "estimation_file", None):
        values |= load_file(args.estimation_file)
    given = dict(_parse(text) for text in getattr(args, "estimation", []))
    values |= given
    for name in FLAGGED:
        flag = getattr(args, name, None)
        if flag is None:
            continue
        if name in given and given[name] != flag:
            raise BridgeMonitorError(f"--{name} {flag} and --estimation {name}={given[name]} disagree: give one")
        values[name] = flag
    if scenario is not None and "method" not in values:  # nobody chose another: the one for its sensors
        values["method"] = scenario.method_for_sensors()[0]
    foreign = EstimatorConfig.from_mapping(values).foreign_settings()  # one line naming the key for a bad value
    if foreign:
        raise InputError(f"estimation config: {foreign}")
    args.method = values.get("method", KEYS["method"].default)
    args.pairing = values.get("pairing")
    args.threshold = values.get("threshold")
    args.estimation_values = {k: v for k, v in values.items() if k not in FLAGGED}
    return values


def config(args, method: str, pairing: str, threshold: float | None = None) -> EstimatorConfig:
    """The EstimatorConfig of the resolved ``args`` with this method, pairing and threshold."""
    extra: dict[str, Any] = {} if threshold is None else {"threshold": threshold}
    return EstimatorConfig.from_mapping(getattr(args, "estimation_values", {}) | {"method": method, "pairing": pairing}
                                        | extra)
