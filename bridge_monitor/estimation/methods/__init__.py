"""Estimation methods by name: the extension point for variants of Steps 1-4.

A method is a class with the interface of :class:`~bridge_monitor.estimation.pipeline.Estimator`:
``cls(config, baseline)``, ``.prepare(pass_data)`` and ``.run(pass_data) -> Assessment``. It is
selected by ``EstimatorConfig.method``; everything that estimates (``estimate``, ``assess``,
``baseline build``, the estimator node, the studies) creates it through :func:`create`.

Built-in methods are DISCOVERED: every module of this package (``paper.py``, ``robust.py``, ...)
declares one method as ``METHOD = Method(name, description, "module:Class")``. The modules are
tiny and name their class by import path, so listing the methods imports no estimation code;
the class is imported on first use. Adding a built-in method is one module here (plus its
implementation, its test file and its docs section); nothing else is edited. Other code adds a
method with :func:`register`::

    from bridge_monitor.estimation import methods
    methods.register("toy", ToyEstimator, "the paper with another Step 4 normalisation")

A process that cannot be edited (a node started by ``ros2 run``) loads extra methods from the
modules named in the environment variable ``BRIDGE_MONITOR_METHOD_PLUGINS`` (comma-separated
import names, each calling :func:`register` when imported). The environment belongs to whoever
starts the process, so this is not reachable from the ROS graph.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
from dataclasses import dataclass

from bridge_monitor.errors import InputError


@dataclass(frozen=True)
class Method:
    """A registered method: its name, a one-line description and the class (or ``module:attr`` path)."""

    name: str
    description: str
    target: object  # a class, or "module:attr" resolved on first use

    def load(self):
        if isinstance(self.target, str):
            module, attr = self.target.split(":")
            return getattr(importlib.import_module(module), attr)
        return self.target


#: The method listed first (and the default of ``EstimatorConfig.method``).
FIRST = "paper"
_REGISTRY: dict[str, Method] = {}
_discovered = False


def _discover() -> None:
    """The built-in methods: one ``METHOD`` per module of this package, ``paper`` first, then by module name."""
    global _discovered
    if _discovered:
        return
    _discovered = True
    found = []
    for info in pkgutil.iter_modules(__path__):
        module = importlib.import_module(f"{__name__}.{info.name}")
        method = getattr(module, "METHOD", None)
        if not isinstance(method, Method):
            raise InputError(f"{__name__}.{info.name}: a method module must declare METHOD = Method(...)")
        found.append(method)
    found.sort(key=lambda m: (m.name != FIRST, m.name))
    registered = dict(_REGISTRY)  # none: register() discovers first
    _REGISTRY.clear()
    _REGISTRY.update({m.name: m for m in found} | registered)


PLUGINS_ENV = "BRIDGE_MONITOR_METHOD_PLUGINS"
_plugins_loaded = False


def _load_plugins() -> None:
    global _plugins_loaded
    _discover()
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for module in filter(None, (m.strip() for m in os.environ.get(PLUGINS_ENV, "").split(","))):
        try:
            importlib.import_module(module)
        except Exception as exc:  # a broken plugin must name itself, not crash with a traceback
            raise InputError(f"{PLUGINS_ENV}: cannot import method plugin {module!r}: {exc}") from None


def register(name: str, cls, description: str = "") -> None:
    """Add (or replace) a method; ``name`` must be a plain identifier, as it is a CLI and node value."""
    if not name.isidentifier():
        raise ValueError(f"method name must be an identifier, got {name!r}")
    _discover()
    _REGISTRY[name] = Method(name, description, cls)


def names() -> tuple[str, ...]:
    """Registered method names: ``paper`` first, the other built-ins, then the registered ones."""
    _load_plugins()
    return tuple(_REGISTRY)


def describe() -> dict[str, str]:
    """Name -> one-line description, for ``--help`` texts and docs."""
    _load_plugins()
    return {m.name: m.description for m in _REGISTRY.values()}


def get(name: str) -> Method:
    _load_plugins()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise InputError(f"estimation config: method must be one of {', '.join(_REGISTRY)}, got {name!r}") from None


def create(config=None, baseline=None):
    """An estimator of the configured method (``paper`` when config is None)."""
    from ..config import EstimatorConfig

    config = config or EstimatorConfig()
    return get(config.method).load()(config, baseline)
