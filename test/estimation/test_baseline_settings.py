"""A learned baseline is used only with the method settings it was built with (``Baseline.settings_problem``):
a ``frequency`` baseline of the robust stages judging passes of the field stages would compare two different
statistics' distributions, silently."""

import numpy as np
import pytest

from bridge_monitor.estimation import Assessment, EstimatorConfig, load_baseline
from bridge_monitor.estimation.baseline import learn_baseline, save_learned_baseline


def _baseline(tmp_path, config: EstimatorConfig, name="b.json"):
    """A learned baseline of ``config``'s method with ``config`` recorded as ``baseline build`` records it."""
    rng = np.random.default_rng(5)
    passes = [Assessment(valid=True, mac_mean=0.99, positions_m=[7.5, 15.0, 22.5], sequence=k,
                         mode_shapes=[[1.0, 0.7, 0.0], [0.0, 1.0, 0.3]], frequencies_hz=[f])
              for k, f in enumerate(rng.normal(3.3, 0.3, 40))]
    info = {"estimator_config": {"method": config.method, "settings": dict(config.settings)}}
    base = learn_baseline(passes, 30.0, method=config.method, info=info)
    save_learned_baseline(base, tmp_path / name)
    return load_baseline(tmp_path / name)


def test_other_stages_are_refused_naming_both_values(tmp_path):
    robust = EstimatorConfig(method="frequency")
    field = robust.with_settings({"frequency.stages": "field"})
    base = _baseline(tmp_path, robust)  # recorded: no setting given, the default stages
    assert base.settings_problem(robust) is None
    why = base.settings_problem(field)
    assert why is not None and "frequency.stages='robust'" in why and "frequency.stages='field'" in why
    assert "\n" not in why
    # the default written out is the same setting as the default left out
    explicit = robust.with_settings({"frequency.stages": "robust"})
    assert base.settings_problem(explicit) is None
    # and the other way round: a field-stage baseline refuses the default
    assert "frequency.stages='field'" in _baseline(tmp_path, field, "f.json").settings_problem(robust)


def test_other_methods_settings_and_unrecorded_baselines_are_not_compared(tmp_path):
    robust_cfg = EstimatorConfig(method="robust")
    base = _baseline(tmp_path, robust_cfg.with_settings({"frequency.stages": "field"}))
    assert base.settings_problem(robust_cfg) is None  # frequency.* is not robust's own
    assert base.settings_problem(robust_cfg.with_settings({"robust.smoothing": 1e-2})) is not None
    old = _baseline(tmp_path, robust_cfg, "old.json")
    old.info.pop("estimator_config")  # a file written before the configuration was recorded
    assert old.settings_problem(robust_cfg.with_settings({"robust.smoothing": 1e-2})) is None


def test_assess_refuses_it_in_one_line(tmp_path):
    """``bridge-monitor assess`` with such a baseline: exit 2 and the reason, before any pass is estimated."""
    from support.cli import run_cli

    path = tmp_path / "b.json"
    _baseline(tmp_path, EstimatorConfig(method="frequency"))
    code, out, err = run_cli("assess", "--simulate", "--method", "frequency", "--estimation",
                             "frequency.stages=field", "--baseline", path)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1, (code, err)
    assert "frequency.stages='robust', but the passes are estimated with frequency.stages='field'" in err
    code, _, err = run_cli("assess", "--simulate", "--method", "frequency", "--baseline", path)
    assert "frequency.stages=" not in err, err


def test_the_assessor_refuses_it_at_construction(tmp_path):
    """The estimator node and the fleet build their Assessor at start-up: they stop there with the reason."""
    from bridge_monitor.assessing.assessor import Assessor
    from bridge_monitor.errors import InputError

    base = _baseline(tmp_path, EstimatorConfig(method="frequency"))
    field = EstimatorConfig(method="frequency").with_settings({"frequency.stages": "field"})
    with pytest.raises(InputError, match=r"frequency\.stages='robust', but the passes are estimated with"):
        Assessor.one(field, base)
    assert Assessor.one(EstimatorConfig(method="frequency"), base).bridges[None].baseline is base
