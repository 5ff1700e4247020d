"""The ``frequency`` method (beyond the paper): the robust (or field) method's Steps 1-4, a pass judged by its f1.

The robust method (docs/robust.md; or the field method with ``frequency.stages: field``, which first estimates
every vehicle's tire-count scale) gives D (Eq. 22), the shapes and the MAC (Eq. 29) as before; every
Assessment carries f1 read from D's spectrum (``modal_frequency.pass_frequencies``). Against a learned baseline
that stores a healthy f1 distribution (``baseline.learn_frequency_reference``), the state is decided by the
frequency (``modal_frequency.judge``): ``deviates`` when f1 lies above the L-th largest healthy f1, L the
largest that keeps the baseline's false-alarm rate on that one baseline with 95 % confidence; ``undetermined``
when the baseline has too few healthy f1 for any L (59 at 5 %). Without one (the sine baseline, or a file
learned before frequencies were recorded) the MAC decides as in robust, and ``frequency.reason`` says so.
Several passes are decided by their energy shares above 4.5 Hz (``Assessment.band_share``) against the
baseline's healthy shares, or by f1 where a pass or the baseline has none (``decision.decide_against``).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from .assessment import Assessment
from .modal_frequency import judge
from .robust.method import RobustConfig, RobustEstimator

if TYPE_CHECKING:
    from .field.method import FieldEstimator


class FrequencyEstimator:
    """``frequency``: ``RobustEstimator`` (or ``FieldEstimator``) whose Assessments carry the frequency verdict
    (the method contract).

    Parameters
    ----------
    config : EstimatorConfig, optional
        ``frequency.stages`` chooses the stages: ``robust`` (default) or ``field``. Either takes its method's
        default levers, not the ``robust.*`` or ``field.*`` settings (those are the other methods' own).
    baseline : Baseline, optional
        A learned baseline with ``frequency`` set makes the frequency decide.
    """

    def __init__(self, config=None, baseline=None):
        stages = "robust" if config is None else config.settings_of("frequency")["stages"]
        self._stages: RobustEstimator | FieldEstimator
        if stages == "field":
            from .field.method import FieldConfig, FieldEstimator

            self._stages = FieldEstimator(config, baseline, RobustConfig(), FieldConfig())
        else:
            self._stages = RobustEstimator(config, baseline, RobustConfig())  # robust's defaults
        self.baseline = baseline

    def prepare(self, pass_data):
        """The stages' preparation (noise-independent work)."""
        return self._stages.prepare(pass_data)

    def run(self, pass_data) -> Assessment:
        """Steps 1-4 (robust's or field's), then the frequency verdict; invalid passes stay invalid."""
        a = self._stages.run(pass_data)
        if not a.valid:
            return a
        reference = getattr(self.baseline, "frequency", None)
        return dataclasses.replace(a, frequency=judge(a.frequencies_hz, reference))
