"""Fixtures for the study tests: one `study all --quick` run shared by the module's tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from support.cli import run_cli


@pytest.fixture(scope="session")
def cli():
    """``cli(*argv) -> (exit code, stdout, stderr)`` of ``bridge-monitor`` run in this process."""
    return run_cli


@pytest.fixture(scope="session")
def quick_all(tmp_path_factory) -> tuple[Path, str, str]:
    """Output directory, stdout and stderr of `bridge-monitor study all --quick --jobs 2`."""
    out = tmp_path_factory.mktemp("study_all_quick")
    code, stdout, stderr = run_cli("study", "all", "--quick", "--jobs", "2", "--out", str(out))
    assert code == 0, stderr
    return out, stdout, stderr
