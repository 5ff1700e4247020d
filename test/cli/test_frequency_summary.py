"""`assess --passes N`'s summary line for passes the frequency decided (decision.decide_frequency)."""

from __future__ import annotations

import numpy as np

from bridge_monitor.cli.assess.shared import summary_line
from bridge_monitor.estimation.decision import decide, decide_frequency


def test_the_line_names_f1_and_the_frequency_effect():
    rng = np.random.default_rng(1)
    line = summary_line(decide_frequency(rng.normal(6.0, 0.3, 20), rng.normal(3.3, 0.4, 40)).to_dict())
    assert "mean f1 [Hz] 6.0" in line and "state deviates" in line
    assert "P(new farther out than healthy)" in line and "against 40 healthy passes" in line
    mac = summary_line(decide(rng.beta(20, 1.5, 10), rng.beta(20, 1.5, 40)).to_dict())
    assert "mean MAC" in mac and "P(new < healthy)" in mac
