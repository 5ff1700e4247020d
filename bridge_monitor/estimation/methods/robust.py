"""The ``robust`` method: band-passed Step 2, smooth regularised Step 3 (``estimation/robust/``, docs/robust.md)."""

from bridge_monitor.estimation.methods import Method

METHOD = Method("robust", "band-passed Step 2 and a smooth, regularised Step 3 (docs/robust.md)",
                "bridge_monitor.estimation.robust.method:RobustEstimator")
