"""bridge_monitor: drive-by bridge screening from a convoy of instrumented vehicles.

Implements the four-step mode-shape estimation of the paper in ``shared/paper.md``.
"""

__version__ = "0.1.0"
