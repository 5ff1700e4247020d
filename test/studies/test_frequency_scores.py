"""The studies score the ``frequency`` method by its own statistic (``detection.frequency_scores``)."""

import numpy as np
import pytest

from bridge_monitor.studies.detection import frequency_scores


def _rows(method, freqs):
    return [{"method": method, "frequencies_hz": [f]} for f in freqs]


def test_frequency_rows_are_scored_by_their_deviation_from_the_healthy_median():
    train = 4.0 + 0.1 * np.sin(np.arange(40))  # even half: median ~4.0; odd half: the held-out deviations
    by_role = {"train": _rows("frequency", train), "intact": _rows("frequency", [4.0, 4.05]),
               "support_fixed": _rows("frequency", [6.2, 3.0])}
    scores, threshold = frequency_scores(by_role, ("intact", "support_fixed"), 0.05)
    center = np.median(train[0::2])
    assert scores["support_fixed"] == pytest.approx([-(6.2 - center), -(center - 3.0)])
    assert threshold == pytest.approx(-np.max(np.abs(train[1::2] - center)))  # k = 1 of 20 held out
    assert np.all(scores["intact"] >= threshold) and np.all(scores["support_fixed"] < threshold)


def test_other_methods_and_passes_without_a_frequency_keep_the_mac():
    by_role = {"train": _rows("robust", [4.0] * 40), "intact": _rows("robust", [4.0])}
    assert frequency_scores(by_role, ("intact",), 0.05) is None
    by_role = {"train": _rows("frequency", [4.0] * 39) + [{"method": "frequency", "frequencies_hz": []}],
               "intact": _rows("frequency", [4.0])}
    assert frequency_scores(by_role, ("intact",), 0.05) is None
