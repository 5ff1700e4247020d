"""Methods are found one way, by entry points (group bridge_monitor.methods): the built-ins from setup.py, any
installed distribution's the same way; listing them imports no estimation code, and a class that does not keep
the contract is refused with one line."""

from __future__ import annotations

import subprocess
import sys

import pytest

from bridge_monitor.errors import InputError
from bridge_monitor.estimation import EstimatorConfig, methods


def test_built_ins_come_from_the_entry_points_paper_first():
    assert methods.names()[:4] == ("paper", "field", "frequency", "robust")  # paper, then by name
    assert methods.get("robust").target == "bridge_monitor.estimation.robust.method:RobustEstimator"
    from bridge_monitor.estimation.robust.method import RobustEstimator

    assert type(methods.create(EstimatorConfig(method="robust"))) is RobustEstimator
    assert isinstance(methods.create(), methods.EstimationMethod)


def test_listing_imports_no_method_code():
    code = ("import sys; from bridge_monitor.estimation import methods; print(methods.names()); "
            "print(any(m in sys.modules for m in ('bridge_monitor.estimation.robust.method', "
            "'bridge_monitor.estimation.field.method')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split("\n")[:2] == ["('paper', 'field', 'frequency', 'robust')", "False"]


@pytest.fixture
def installed(monkeypatch, tmp_path):
    """A folder on sys.path where a test installs distributions (a .dist-info with entry points)."""
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(methods, "_REGISTRY", {})

    def install(dist: str, entry: str, module: str = "", source: str = ""):
        info = tmp_path / f"{dist}-0.1.dist-info"
        info.mkdir()
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
        (info / "entry_points.txt").write_text(f"[{methods.GROUP}]\n{entry}\n")
        if module:
            (tmp_path / f"{module}.py").write_text(source)

    yield install
    for name in [m for m in sys.modules if m.startswith("zz_")]:
        del sys.modules[name]


def test_an_installed_distribution_adds_a_method(installed):
    installed("zz_extra_dist", "extra = zz_extra:METHOD", "zz_extra",
              "from bridge_monitor.estimation.methods import Method\n"
              "METHOD = Method('extra', 'the paper under another name', "
              "'bridge_monitor.estimation.pipeline:Estimator')\n")
    assert methods.names()[:5] == ("paper", "extra", "field", "frequency", "robust")
    assert methods.describe()["extra"] == "the paper under another name"
    assert EstimatorConfig(method="extra").method == "extra"


def test_an_entry_point_that_is_no_method_declaration_is_named(installed):
    installed("zz_broken_dist", "broken = zz_broken:X", "zz_broken", "X = 1\n")
    with pytest.raises(InputError, match=r"entry point broken = zz_broken:X .*must name a Method"):
        methods.names()


def test_a_class_that_breaks_the_contract_is_refused(installed):
    installed("zz_bad_dist", "bad = zz_bad:METHOD", "zz_bad",
              "from bridge_monitor.estimation.methods import Method\n"
              "class NoRun:\n    def __init__(self, config, baseline):\n        pass\n"
              "METHOD = Method('bad', 'lacks run', 'zz_bad:NoRun')\n")
    with pytest.raises(InputError, match=r"method bad: zz_bad:NoRun lacks prepare\(pass_data\) or run"):
        methods.create(EstimatorConfig(method="bad"))


def test_a_declaration_with_bad_settings_is_named(installed):
    installed("zz_keys_dist", "keyed = zz_keys:METHOD", "zz_keys",
              "from bridge_monitor.config_schema import Key\n"
              "from bridge_monitor.estimation.methods import Method\n"
              "K = Key('a.b', float, 1.0, '-', 'dotted name')\n"
              "METHOD = Method('keyed', 'x', 'bridge_monitor.estimation.pipeline:Estimator', (K,))\n")
    with pytest.raises(InputError, match=r"^entry point keyed = zz_keys:METHOD .*: its settings must be Keys with "
                                         r"distinct plain names"):
        methods.names()


def test_a_method_declares_its_settings_without_its_code():
    """Listing the settings (--help, the node's parameters) reads the declarations only."""
    code = ("import sys; from bridge_monitor.estimation import methods; k = methods.setting_keys(); "
            "print(k['robust.smoothing'].default, k['field.frame'].choices); "
            "print(any(m in sys.modules for m in ('bridge_monitor.estimation.robust.method', "
            "'bridge_monitor.estimation.field.method', 'scipy.signal')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split("\n")[:2] == ["0.003 ('convoy', 'leader')", "False"]
