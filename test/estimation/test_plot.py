"""`bridge-monitor assess --plot`: a real PNG of the estimated shapes against the baseline."""

import subprocess
import sys

import matplotlib.image as mpimg
import numpy as np


def test_assess_plot_writes_a_real_png(tmp_path):
    out = tmp_path / "shapes.png"
    proc = subprocess.run([sys.executable, "-m", "bridge_monitor.cli", "assess", "--simulate", "--plot", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(out)
    assert img.shape[1] > 2 * img.shape[0] > 400  # three panels side by side
    assert np.std(img[..., :3]) > 0.05  # not blank
    red = (img[..., 0] > 0.7) & (img[..., 1] < 0.3) & (img[..., 2] < 0.3)
    assert red.sum() > 200  # the estimated shapes are drawn


def test_assess_plot_of_an_invalid_pass_is_refused(tmp_path):
    out = tmp_path / "x.png"
    cmd = [sys.executable, "-m", "bridge_monitor.cli", "assess", "--simulate", "--set", "convoy.monitoring.count=2",
           "--plot", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert not out.exists()
