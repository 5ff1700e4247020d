"""Estimation methods by name: the contract a method implements, and the one way methods are found.

**The contract** (:class:`EstimationMethod`): a class built as ``cls(config, baseline)`` (an
``EstimatorConfig`` and a ``Baseline`` or None) whose instances have ``prepare(pass_data)`` (the work that
does not depend on the sensor noise, cached by the caller for passes with equal stamps; may do nothing)
and ``run(pass_data) -> Assessment``. ``run`` never raises for a bad pass: it returns
``Assessment.invalid(reason)``. The method is selected by ``EstimatorConfig.method``; everything that
estimates (``estimate``, ``assess``, ``baseline build``, the estimator node, the studies) creates it
through :func:`create`. Most methods subclass ``pipeline.Estimator`` and override only the stages they
change (docs/architecture.md, "Estimation stages"), but nothing requires it.

**Discovery** is by Python entry points in the group ``bridge_monitor.methods``, each naming a
:class:`Method` declaration (``name = module:METHOD``). This package declares its built-ins in
``setup.py`` (one tiny module each under ``estimation/methods/``, naming its class by import path, so
listing the methods imports no estimation code); a third-party distribution declares its own the same
way, and it is found by every process that has it installed (``ros2 run`` nodes included), with no
environment variable and nothing reachable from the ROS graph.

**Settings**: a declaration lists the method's own settings as ``config_schema.Key`` declarations
(``Method.settings``, each path a bare name such as ``smoothing``). Each is reachable as ``<method>.<key>``
wherever an estimator setting is (the scenario's ``estimation: {robust: {smoothing: ...}}``, the CLI's
``--estimation robust.smoothing=...``, the nodes' parameter ``robust.smoothing``); the values travel in
``EstimatorConfig.settings`` and a method reads its own with ``config.settings_of(name)``.
"""

from __future__ import annotations

import functools
import importlib
from dataclasses import dataclass, replace
from importlib.metadata import entry_points
from typing import TYPE_CHECKING, Protocol, runtime_checkable

from bridge_monitor.config_schema import Key
from bridge_monitor.errors import InputError

if TYPE_CHECKING:
    from bridge_monitor.estimation.assessment import Assessment

#: The entry-point group methods are declared in.
GROUP = "bridge_monitor.methods"


@runtime_checkable
class EstimationMethod(Protocol):
    """What :func:`create` returns: one pass in, one Assessment out (see the module docstring)."""

    def prepare(self, pass_data) -> object: ...

    def run(self, pass_data) -> Assessment: ...


@dataclass(frozen=True)
class Method:
    """A declared method: its name, a one-line description, its class as ``"module:Class"`` and its settings.

    ``settings`` are the method's own keys, each path a bare identifier (``smoothing``), reached as
    ``<name>.<path>`` (:func:`setting_keys`). ``increasing`` names pairs of them whose values must be strictly
    increasing (``("band_low_hz", "band_high_hz")``), checked with the others by ``EstimatorConfig``.
    """

    name: str
    description: str
    target: str  # "module:Class", imported on first use
    settings: tuple[Key, ...] = ()
    increasing: tuple[tuple[str, str], ...] = ()

    def load(self):
        module, _, attr = self.target.partition(":")
        try:
            return getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            raise InputError(f"method {self.name}: cannot load its class {self.target!r}: {exc}") from None


#: The method listed first (and the default of ``EstimatorConfig.method``).
FIRST = "paper"
_REGISTRY: dict[str, Method] = {}


def _discover() -> dict[str, Method]:
    """Every method declared in the entry-point group, ``paper`` first, then by name (once per process)."""
    if _REGISTRY:
        return _REGISTRY
    found: dict[str, Method] = {}
    for ep in entry_points(group=GROUP):
        where = f"entry point {ep.name} = {ep.value} ({GROUP})"
        try:
            method = ep.load()
        except Exception as exc:  # a broken third-party method must name itself, not crash with a traceback
            raise InputError(f"{where}: cannot import it: {exc}") from None
        if not isinstance(method, Method) or method.name != ep.name or not ep.name.isidentifier():
            raise InputError(f"{where}: must name a Method(...) declaration whose name is {ep.name!r}")
        names_ = [getattr(k, "path", repr(k)) for k in method.settings]
        bad = [n for k, n in zip(method.settings, names_, strict=True) if not (isinstance(k, Key) and n.isidentifier())]
        if bad or len(set(names_)) != len(names_) or \
                any(a not in names_ or b not in names_ for a, b in method.increasing):
            raise InputError(f"{where}: its settings must be Keys with distinct plain names "
                             f"(and increasing pairs of them), got {bad or names_}")
        if ep.name in found and found[ep.name] != method:
            raise InputError(f"{where}: method {ep.name!r} is declared twice")
        found[ep.name] = method
    if FIRST not in found:
        raise InputError(f"no method {FIRST!r} in the entry points ({GROUP}): is bridge_monitor installed "
                         "(pip install -e . or colcon build), and no stale bridge_monitor.egg-info in the current "
                         "directory shadowing it?")
    _REGISTRY.update(sorted(found.items(), key=lambda kv: (kv[0] != FIRST, kv[0])))
    return _REGISTRY


def names() -> tuple[str, ...]:
    """Declared method names: ``paper`` first, then by name."""
    return tuple(_discover())


def describe() -> dict[str, str]:
    """Name -> one-line description, for ``--help`` texts and docs."""
    return {m.name: m.description for m in _discover().values()}


def setting_keys() -> dict[str, Key]:
    """``"<method>.<key>"`` -> that setting's Key (its path the dotted name), every declared method's, in the
    order of :func:`names`."""
    return dict(_setting_keys(tuple(_discover().values())))


@functools.lru_cache(maxsize=4)
def _setting_keys(declared: tuple[Method, ...]) -> tuple[tuple[str, Key], ...]:
    return tuple((f"{m.name}.{k.path}", replace(k, path=f"{m.name}.{k.path}")) for m in declared for k in m.settings)


def get(name: str) -> Method:
    registry = _discover()
    try:
        return registry[name]
    except KeyError:
        raise InputError(f"estimation config: method must be one of {', '.join(registry)}, got {name!r}") from None


def create(config=None, baseline=None) -> EstimationMethod:
    """An estimator of the configured method (``paper`` when config is None), checked against the contract."""
    from ..config import EstimatorConfig

    config = config or EstimatorConfig()
    method = get(config.method)
    estimator = method.load()(config, baseline)
    if not isinstance(estimator, EstimationMethod):
        raise InputError(f"method {method.name}: {method.target} lacks prepare(pass_data) or run(pass_data)")
    return estimator
