"""The ``frequency`` method: robust's Steps 1-4, judged by the first natural frequency read from D
(``estimation/frequency_method.py``, docs/field_estimator.md, "The frequency statistic")."""

from bridge_monitor.estimation.methods import Method

METHOD = Method("frequency", "robust's Steps 1-4, a pass judged by its first natural frequency against the learned "
                "baseline's healthy ones (docs/field_estimator.md)",
                "bridge_monitor.estimation.frequency_method:FrequencyEstimator")
