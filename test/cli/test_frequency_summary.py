"""`assess --passes N`'s summary line for passes the frequency decided (decision.decide_frequency)."""

from __future__ import annotations

import re

import numpy as np

from bridge_monitor.cli.assess.shared import summary_line
from bridge_monitor.estimation.decision import decide, decide_frequency, decide_share


def test_the_line_names_f1_and_the_frequency_effect():
    rng = np.random.default_rng(1)
    line = summary_line(decide_frequency(rng.normal(6.0, 0.3, 20), rng.normal(3.3, 0.4, 40)).to_dict())
    assert "mean f1 [Hz] 6.0" in line and "state deviates" in line
    assert "P(new farther out than healthy)" in line and "against 40 healthy passes" in line
    mac = summary_line(decide(rng.beta(20, 1.5, 10), rng.beta(20, 1.5, 40)).to_dict())
    assert "mean MAC" in mac and "P(new < healthy)" in mac


def test_the_line_names_the_energy_share_and_its_effect():
    rng = np.random.default_rng(2)
    line = summary_line(decide_share(rng.uniform(0.7, 0.9, 20), rng.uniform(0.2, 0.6, 40)).to_dict())
    mean = re.search(r"mean energy share (0\.[0-9]+)", line)
    assert mean and abs(float(mean.group(1)) - 0.8) < 0.03 and "state deviates" in line
    assert "P(new share > healthy)" in line and "against 40 healthy passes" in line and "energy share above" in line
