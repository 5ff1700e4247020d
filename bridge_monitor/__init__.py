"""bridge_monitor: drive-by bridge screening from a convoy of instrumented vehicles.

Implements the four-step mode-shape estimation of the paper *Damage assessment of a bridge based on mode
shapes estimated by responses of passing vehicles*.
"""

__version__ = "0.1.0"
