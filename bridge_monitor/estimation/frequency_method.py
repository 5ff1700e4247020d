"""The ``frequency`` method (beyond the paper): the robust method's Steps 1-4, a pass judged by its f1.

The robust method (docs/robust.md) gives D (Eq. 22), the shapes and the MAC (Eq. 29) as before; every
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

from .assessment import Assessment
from .modal_frequency import judge
from .robust.method import RobustConfig, RobustEstimator


class FrequencyEstimator:
    """``frequency``: ``RobustEstimator`` whose Assessments carry the frequency verdict (the method contract).

    Parameters
    ----------
    config : EstimatorConfig, optional
        The robust stage takes robust's default levers, not the ``robust.*`` settings (those are robust's own).
    baseline : Baseline, optional
        A learned baseline with ``frequency`` set makes the frequency decide.
    """

    def __init__(self, config=None, baseline=None):
        self._robust = RobustEstimator(config, baseline, RobustConfig())  # robust's defaults: no settings of its own
        self.baseline = baseline

    def prepare(self, pass_data):
        """The robust method's preparation (noise-independent work)."""
        return self._robust.prepare(pass_data)

    def run(self, pass_data) -> Assessment:
        """Steps 1-4 (robust), then the frequency verdict; invalid passes stay invalid."""
        a = self._robust.run(pass_data)
        if not a.valid:
            return a
        reference = getattr(self.baseline, "frequency", None)
        return dataclasses.replace(a, frequency=judge(a.frequencies_hz, reference))
