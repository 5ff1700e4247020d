"""The ``frequency`` method: robust's (or field's) Steps 1-4, judged by the first natural frequency read from D
(``estimation/frequency_method.py``, docs/field_estimator.md, "The frequency statistic").

Its one setting, ``estimation.frequency.stages``, chooses whose Steps 1-4 give D: ``robust`` (the default), or
``field``, which estimates every vehicle's tire-count scale in each pass first (tires not calibrated to 5e-4).
"""

from bridge_monitor.config_schema import Key
from bridge_monitor.estimation.methods import Method

#: Whose Steps 1-4 (``frequency.stages``).
STAGES = ("robust", "field")

SETTINGS = (
    Key("stages", str, "robust", "-", "whose Steps 1-4 give D: robust, or field (each vehicle's tire scale "
        "estimated per pass, for tires not calibrated to 5e-4)", choices=STAGES),
)

METHOD = Method("frequency", "robust's (or field's) Steps 1-4, a pass judged by its first natural frequency against "
                "the learned baseline's healthy ones (docs/field_estimator.md)",
                "bridge_monitor.estimation.frequency_method:FrequencyEstimator", SETTINGS)
