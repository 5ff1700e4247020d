"""The ``robust`` method: band-passed Step 2, smooth regularised Step 3 (``estimation/robust/``, docs/robust.md).

Its levers are its settings, ``estimation.robust.<key>`` (``RobustConfig.from_settings`` builds them into the
estimator); the defaults are ``RobustConfig``'s.
"""

from bridge_monitor.config_schema import Key
from bridge_monitor.estimation.methods import Method

#: Step 3 conversions (``robust.conversion``) and windows of the sweep fit (``robust.window``).
CONVERSIONS = ("smooth", "pointwise", "sweep")
WINDOWS = ("bridge", "paper")

SETTINGS = (
    Key("bandpass", bool, True, "-", "band-pass the Step 2 differences (lever 1; false: the ablation)"),
    Key("band_low_hz", float, 2.0, "Hz", "band-pass lower edge", 0, 1000, low_inclusive=True, high_exclusive=True),
    Key("band_high_hz", float, 60.0, "Hz", "band-pass upper edge (> band_low_hz)", 0, 1000),
    Key("filter_order", int, 4, "-", "Butterworth order of the band-pass", 1, 16, low_inclusive=True),
    Key("pad_s", float, 1.0, "s", "zeros on each side before filtering (the true dy off the bridge)", 0, 60,
        low_inclusive=True),
    Key("conversion", str, "smooth", "-", "Step 3: smooth (penalised sine fit per instant, lever 2), pointwise "
        "(the paper's N(t_k)^-1, Eq. 21) or sweep (global reduced-rank fit)", choices=CONVERSIONS),
    Key("sine_terms", int, None, "-", "smooth conversion: sine terms B (automatic: n_fix + 1)", 1, 1000,
        low_inclusive=True, optional=True, none_as=0),
    Key("smoothing", float, 3e-3, "-", "smooth conversion: curvature penalty lambda", 0, 1e6, low_inclusive=True),
    Key("rank", int, None, "-", "sweep fit: shapes fitted (automatic: min(n_mov - 1, n_fix))", 1, 63,
        low_inclusive=True, optional=True, none_as=0),
    Key("basis_count", int, 6, "-", "sweep fit: sine terms", 1, 1000, low_inclusive=True),
    Key("curvature_penalty", float, 0.0, "-", "sweep fit: curvature penalty", 0, 1e6, low_inclusive=True),
    Key("window", str, "bridge", "-", "Step 3 samples: bridge (every moving point on [0, L]) or the paper's "
        "window t_a..t_b", choices=WINDOWS),
    Key("decimate_hz", float, 250.0, "Hz", "Step 3 on band-passed samples thinned to about this rate (null, 0 as "
        "a node parameter: no thinning)", 0, 1e6, optional=True, none_as=0.0,
        null_means="no thinning"),
    Key("align", bool, True, "-", "road-profile alignment of the followers before Step 2 (docs/robust_alignment.md)"),
)

METHOD = Method("robust", "band-passed Step 2 and a smooth, regularised Step 3 (docs/robust.md)",
                "bridge_monitor.estimation.robust.method:RobustEstimator", SETTINGS,
                increasing=(("band_low_hz", "band_high_hz"),))
