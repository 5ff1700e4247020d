"""A third-party estimation method for the tests, built only against the method contract.

It is installed the way any distribution is (its ``.dist-info`` beside this file declares the entry point
``toy_unit_norm = toy_method:METHOD`` in the group ``bridge_monitor.methods``), so a process finds it once
this folder is on its path (``PYTHONPATH``): the CLI, the estimator node and ``estimate`` alike. It knows
only the contract (``cls(config, baseline)``, ``prepare``, ``run -> Assessment``) and the public
``estimate``: the paper's result with mode shapes of Euclidean norm ``norm``. The MAC is scale-invariant, so
its MACs equal the paper's while its shapes have that norm: a test can tell which method ran, and whether its
one setting, ``norm`` (``estimation.toy_unit_norm.norm``, default 1), reached it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from bridge_monitor.config_schema import Key
from bridge_monitor.estimation import estimate
from bridge_monitor.estimation.methods import Method


class UnitNormEstimator:
    def __init__(self, config, baseline=None):
        self.norm = config.settings_of("toy_unit_norm")["norm"]
        self.config = dataclasses.replace(config, method="paper")
        self.baseline = baseline

    def prepare(self, pass_data):
        return None

    def run(self, pass_data):
        a = estimate(pass_data, self.config, self.baseline)
        shapes = [list(np.asarray(s) * (self.norm / np.linalg.norm(s))) for s in a.mode_shapes]
        return dataclasses.replace(a, mode_shapes=shapes, method="toy_unit_norm")


METHOD = Method("toy_unit_norm", "paper Steps 1-3, unit-norm Step 4 shapes (test only)",
                "toy_method:UnitNormEstimator",
                (Key("norm", float, 1.0, "-", "Euclidean norm of each mode shape returned", 0, 1e6),))
