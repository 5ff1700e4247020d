"""The Assessment result of one pass, and its JSON form."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

#: Default state threshold on the averaged MAC; see docs/estimation.md for the choice.
DEFAULT_THRESHOLD = 0.985


def _clean(value):
    """JSON-safe: numpy scalars and arrays to Python, non-finite floats to None."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


@dataclass
class Assessment:
    """Steps 1-4 for one pass. When ``valid`` is False, ``reason`` says why and no MAC is given.

    Attributes
    ----------
    mac_mean : float
        Eq. 29, the MAC averaged over the modes, in [0, 1].
    mac : list of float, length n_modes
        Per baseline mode, against its paired estimated shape.
    positions_m : list of float, length n_fix
        The fixed points [m], bridge frame.
    mode_shapes : list of list of float, n_modes x n_fix
        Estimated shapes normalised by Eq. 25 (largest magnitude +1), in baseline mode order.
    singular_values : list of float
        Of D (Eq. 23) [m], decreasing.
    condition_number : dict
        ``max`` and ``median`` of kappa(N(t_k)) (Eq. 40) over the window.
    correlation_degree : float or None
        F of Eq. 41 (inf: singular covariance).
    window : dict
        The window on the leader clock (t_a, t_b [s], samples, tau [s], position fits, filled samples).

    conditions : dict or None
        The pass's conditions checked against the baseline's (``conditions.judge``; None: not checked). A
        valid pass outside them is ``undetermined``, and ``reason`` says which condition.
    frequencies_hz : list of float
        [f1] [Hz] read from D's spectrum (``modal_frequency.pass_frequencies``, beyond the paper); empty when
        D's instants are unknown.
    band_share : float or None
        The share of D's first modal history's 2-12 Hz energy above 4.5 Hz (``modal_frequency.pass_band_share``,
        beyond the paper): what several ``frequency``-method passes are decided by; None when D's instants are
        unknown.
    frequency : dict or None
        The ``frequency`` method's verdict (``modal_frequency.judge``): with ``used`` True it decides the
        state instead of the MAC; None for the other methods.

    The other fields (valid, reason, baseline, threshold, pairing, sequence, vehicles, method) are as commented.
    """

    valid: bool
    reason: str | None = None
    mac_mean: float | None = None
    mac: list[float] = field(default_factory=list)
    positions_m: list[float] = field(default_factory=list)
    mode_shapes: list[list[float]] = field(default_factory=list)  # one list per mode
    singular_values: list[float] = field(default_factory=list)
    condition_number: dict = field(default_factory=dict)  # {"max": .., "median": ..}
    baseline: str = "sine"
    threshold: float = DEFAULT_THRESHOLD
    correlation_degree: float | None = None
    pairing: list[int] = field(default_factory=list)  # estimated column paired with baseline mode l
    window: dict = field(default_factory=dict)
    sequence: int = 0
    vehicles: int = 0
    method: str = "paper"  # estimation method (EstimatorConfig.method)
    conditions: dict | None = None  # conditions.check's result; None: not checked
    frequencies_hz: list[float] = field(default_factory=list)
    frequency: dict | None = None  # the frequency method's verdict; None: the MAC decides
    band_share: float | None = None  # energy share above modal_frequency.SHARE_SPLIT_HZ; None: not read

    @property
    def outside_conditions(self) -> bool:
        """Whether the pass was driven outside the conditions its baseline was learned under."""
        return bool(self.conditions and self.conditions.get("outside"))

    @property
    def state(self) -> str:
        """``invalid``; ``undetermined`` outside the baseline's conditions; with a used frequency verdict its
        ``deviates`` (``undetermined`` when the verdict says so); else ``consistent`` when mac_mean >= threshold,
        else ``deviates``."""
        if not self.valid:
            return "invalid"
        if self.outside_conditions:
            return "undetermined"
        if self.frequency and self.frequency.get("used"):
            if self.frequency.get("undetermined"):  # too few healthy f1 for a single-pass threshold
                return "undetermined"
            return "deviates" if self.frequency["deviates"] else "consistent"
        assert self.mac_mean is not None, "a valid Assessment has a MAC"
        return "consistent" if self.mac_mean >= self.threshold else "deviates"

    @classmethod
    def invalid(cls, reason: str, **kwargs) -> Assessment:
        """An invalid Assessment with ``reason`` (one line naming vehicle and sample) and no MAC."""
        return cls(valid=False, reason=reason, **kwargs)

    def to_dict(self) -> dict:
        """The JSON form: plain Python values, non-finite floats as None, and ``state``."""
        extra: dict[str, object] = {} if self.conditions is None else {"conditions": self.conditions}  # as before
        if self.frequency is not None:
            extra["frequency"] = self.frequency
        if self.band_share is not None:
            extra["band_share"] = self.band_share
        return _clean(
            {
                "valid": self.valid,
                "reason": self.reason,
                "state": self.state,
                "mac_mean": self.mac_mean,
                "mac": self.mac,
                "positions_m": self.positions_m,
                "mode_shapes": self.mode_shapes,
                "singular_values": self.singular_values,
                "condition_number": self.condition_number,
                "baseline": self.baseline,
                "threshold": self.threshold,
                "correlation_degree": self.correlation_degree,
                "pairing": self.pairing,
                "window": self.window,
                "sequence": self.sequence,
                "vehicles": self.vehicles,
                "method": self.method,
                "frequencies_hz": self.frequencies_hz,
            }
            | extra
        )

    def to_json(self, indent: int | None = 2) -> str:
        """``to_dict`` as JSON text."""
        return json.dumps(self.to_dict(), indent=indent)
