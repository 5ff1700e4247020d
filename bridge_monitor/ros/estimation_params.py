"""The estimator settings as node parameters, generated from their schema (``estimation/config.py``).

Every :class:`~bridge_monitor.estimation.EstimatorConfig` field is one parameter of the same name, and every
method's own setting one namespaced parameter ``<method>.<key>`` (``robust.smoothing``: in a parameters file a
nested map ``robust: {smoothing: ...}``)
(an optional field's "automatic" is its ``none_as``, e.g. ``fixed_point_count`` 0; a former name,
``Key.old_names``, is still taken at start-up with a warning) with the field's default, its range as
the descriptor's Integer/FloatingPointRange and its choices in the description. The estimator
node and the sync node declare the same parameters, so one shared block (``config/estimation.yaml``)
gives both the same values: the sync node uses the fields that decide where the estimator crops and
which exit tail it fits (:data:`CROP_FIELDS`), and refuses at start-up what the estimator refuses.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from bridge_monitor.config_schema import Key, Refused, coerce
from bridge_monitor.errors import InputError
from bridge_monitor.estimation.config import EstimatorConfig, all_keys, from_parameters
from bridge_monitor.ros import params as P

#: The fields that decide the sync node's window tail (crop_bounds, needs_exit_extension).
CROP_FIELDS = ("integration_margin_m", "knot_spacing_s", "position_method", "position_tail_s")


def _bounds(key: Key) -> tuple[Any, Any]:
    if key.kind is bool or key.kind is str:
        return None, None
    low = key.none_as if key.optional else key.low
    return low, key.high  # inf (accel_range: off) is a valid range end for rclpy


def _check(key: Key):
    def check(value) -> str | None:
        if key.optional and value == key.none_as:
            return None
        try:
            coerce(key, value)
        except Refused as exc:
            return f"{key.param_name} {exc}"
        return None

    return check


def _description(key: Key, used: bool) -> str:
    unit = "" if key.unit == "-" else f" [{key.unit}]"
    meaning = "automatic" if key.null_means == "auto" else key.null_means
    extra = f"; {key.none_as} = {meaning}" if key.optional else ""
    accepts = key.range_text().replace(f", null: {key.null_means}", "")
    note = "" if used else " (the estimator's; the sync node checks it)"
    return f"{key.doc}{unit}: {accepts}{extra}{note}"


def specs(runtime: Iterable[str] = (), used: Iterable[str] | None = None) -> list[P.Spec]:
    """One Spec per field. ``runtime``: parameter names that may change at run time (the others are read-only);
    ``used``: the names this node acts on (None: all), the others are described as the estimator's."""
    runtime, used = set(runtime), None if used is None else set(used)
    out = []
    for key in all_keys().values():
        low, high = _bounds(key)
        default = key.none_as if key.default is None else key.default
        out.append(P.Spec(key.param_name, default, _description(key, used is None or key.param_name in used),
                          low, high, choices=key.choice_list(),
                          read_only=key.param_name not in runtime, check=_check(key), old_names=key.old_names))
    return out


def names() -> tuple[str, ...]:
    return tuple(k.param_name for k in all_keys().values())


def config(values: dict, **changes) -> EstimatorConfig:
    """The EstimatorConfig of a node's parameter values (other parameters ignored), with ``changes`` on top; a
    setting of a method other than the ``method`` parameter's, away from its default, is an InputError (it would
    change nothing: a mistake in the parameters file)."""
    config = EstimatorConfig.from_mapping(from_parameters({n: values[n] for n in names() if n in values}) | changes)
    foreign = config.foreign_settings()
    if foreign:
        raise InputError(f"parameter {foreign}")
    return config
