"""The paper's Section 2, Steps 1-4 (Eqs. 1-30, 40, 41): mode shapes from passing vehicles and MAC."""

from . import methods
from .assessment import DEFAULT_THRESHOLD, Assessment
from .baseline import Baseline, learn_baseline, load_baseline, save_baseline, save_learned_baseline, sine_baseline
from .config import EstimatorConfig
from .decision import Decision, decide
from .pipeline import Estimator, Intermediates, assess_d, estimate
from .statistics import Summary, summarise
from .step4_mode_shapes import correlation_degree, mac, mac_matrix

__all__ = [
    "DEFAULT_THRESHOLD",
    "Assessment",
    "Baseline",
    "Decision",
    "Estimator",
    "EstimatorConfig",
    "Intermediates",
    "Summary",
    "assess_d",
    "correlation_degree",
    "decide",
    "estimate",
    "learn_baseline",
    "load_baseline",
    "mac",
    "mac_matrix",
    "methods",
    "save_baseline",
    "save_learned_baseline",
    "sine_baseline",
    "summarise",
]
