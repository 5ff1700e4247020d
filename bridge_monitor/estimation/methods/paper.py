"""The ``paper`` method: Steps 1-4 as published (``estimation/pipeline.py``, docs/estimation.md)."""

from bridge_monitor.estimation.methods import Method

METHOD = Method("paper", "the paper's Steps 1-4 as published (pointwise N(t_k)^-1, Eqs. 1-30)",
                "bridge_monitor.estimation.pipeline:Estimator")
