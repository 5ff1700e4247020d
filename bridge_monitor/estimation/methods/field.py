"""The ``field`` method: robust plus each vehicle's distance scale estimated per pass (``estimation/field/``,
docs/field_estimator.md).

Its settings are ``estimation.field.<key>`` (``FieldConfig.from_config`` reads them); the former flat keys
``field_<key>`` are still taken, with a deprecation line.
"""

from bridge_monitor.config_schema import Key
from bridge_monitor.estimation.methods import Method
from bridge_monitor.estimation.step2_roughness_cancellation import DRIFT_MODELS

#: The position frames (``field.frame``).
FRAMES = ("convoy", "leader")

SETTINGS = (
    Key("scale_max", float, 0.03, "-", "largest |distance scale error| of one vehicle (count ratios 1 +- 2 "
        "scale_max are searched)", 0, 0.2, old_names=("field_scale_max",)),
    Key("max_shift", float, 0.1, "m", "largest count-start shift between two vehicles searched", 0, 10,
        old_names=("field_max_shift",)),
    Key("frame", str, "convoy", "-", "positions in the convoy-mean frame or vehicle 1's counts", choices=FRAMES,
        old_names=("field_frame",)),
    Key("drift_model", str, "leader_line", "-", "Step 2 drift removal (Eq. 7) of its final stage, in place of "
        "drift_model (leader_line: the tau column of vehicle_clocks fits position errors)", choices=DRIFT_MODELS,
        old_names=("field_drift_model",)),
    Key("quantum", float, None, "m", "count step of the fine fit's bound (automatic: 0.02 m)", 0, 1,
        high_exclusive=True, optional=True, none_as=0.0, old_names=("field_quantum",)),
)

METHOD = Method("field", "robust, with every vehicle's tire-count distance scale estimated in each pass from the "
                "road it measured (docs/field_estimator.md)",
                "bridge_monitor.estimation.field.method:FieldEstimator", SETTINGS)
