"""A toy estimation method for the registry tests: the paper's stages, Step 4 with unit-norm shapes.

Imported by the tests directly and, in subprocesses, through BRIDGE_MONITOR_METHOD_PLUGINS. A method is
the paper's ``Estimator`` with the stages it changes overridden (docs/architecture.md, "Estimation
stages"): here only Step 4. The MAC is scale-invariant, so the toy's MACs equal the paper's while its
shapes have unit norm: a test can tell which method ran, and that the rest is unchanged.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from bridge_monitor.estimation import methods
from bridge_monitor.estimation.pipeline import Estimator


class UnitNormEstimator(Estimator):
    def step4(self, responses, prepared, pass_data, filled):
        a = super().step4(responses, prepared, pass_data, filled)  # the paper's Step 4, Eq. 25 normalisation
        shapes = [list(np.asarray(s) / np.linalg.norm(s)) for s in a.mode_shapes]  # then unit norm instead
        return dataclasses.replace(a, mode_shapes=shapes)


methods.register("toy_unit_norm", UnitNormEstimator, "paper Steps 1-3, unit-norm Step 4 shapes (test only)")
