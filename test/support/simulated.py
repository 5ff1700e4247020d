"""The one cache of simulated passes in a test session: each scenario simulated (and assessed) once per worker."""

from __future__ import annotations


class Simulated:
    """``simulate()`` once per distinct (scenario, overrides), ``estimate()`` once per simulated pass.

    Call it as ``sim(name, *overrides)`` for the :class:`SimulationResult`; ``assessed(name, overrides)`` gives
    ``(PassData, Assessment)`` of that pass under the default estimator. ``name`` is a scenario name or a YAML
    path, ``overrides`` ``--set`` style strings.
    """

    def __init__(self):
        self._results: dict[tuple, object] = {}
        self._assessed: dict[tuple, tuple] = {}

    def __call__(self, name: str = "intact", *overrides: str):
        key = (name, overrides)
        if key not in self._results:
            from bridge_monitor.simulation import simulate
            from bridge_monitor.simulation.scenario import load_scenario

            self._results[key] = simulate(load_scenario(name, overrides=list(overrides)))
        return self._results[key]

    def assessed(self, name: str = "intact", overrides=()):
        key = (name, tuple(overrides))
        if key not in self._assessed:
            from bridge_monitor.estimation import estimate

            pd = self(name, *key[1]).pass_data
            self._assessed[key] = (pd, estimate(pd))
        return self._assessed[key]
