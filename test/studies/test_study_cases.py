"""The ground-truth side of the studies: Eq. 11's modal differences on a synthetic truth."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from bridge_monitor.studies.cases import modal_difference, sine_shapes


def test_modal_difference_is_q_now_minus_q_when_the_follower_arrives():
    v, d = 13.0, 1.0  # spacing / (v dt) is not a whole number: tau falls between samples
    t = np.arange(0.0, 4.0, 1e-3)
    omega = np.array([25.0, 80.0])
    q = np.sin(np.outer(t, omega))
    truth = SimpleNamespace(times=t, modal=q, position=np.vstack([20 + v * t, 20 + v * t - d]))
    dq = modal_difference(truth, 1.0, 2.0, 2)
    tk = t[(t >= 1.0) & (t <= 2.0)]
    expected = (np.sin(np.outer(tk, omega)) - np.sin(np.outer(tk + d / v, omega))).T
    assert dq.shape == (2, tk.size)
    np.testing.assert_allclose(dq, expected, atol=2e-3)  # linear interpolation of q between 1 ms samples


def test_sine_baseline_at_the_quarter_points():
    s = sine_shapes(np.array([7.5, 15.0, 22.5]), 30.0, 3)
    r = np.sqrt(0.5)
    np.testing.assert_allclose(s, [[r, 1, r], [1, 0, -1], [r, -1, r]], atol=1e-12)
