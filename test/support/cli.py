"""Running ``bridge-monitor`` from a test: in this process, or as a new interpreter."""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys

#: ``bridge-monitor`` as a command line of this interpreter.
CLI = (sys.executable, "-m", "bridge_monitor.cli")


def run_cli(*argv: object) -> tuple[int, str, str]:
    """``bridge-monitor ARGV`` in this process: (exit code, stdout, stderr).

    Arguments are turned into strings (paths may be passed as they are); argparse's ``SystemExit``
    (``--help``, a usage error) is returned as its exit code.
    """
    from bridge_monitor.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
    return code, out.getvalue(), err.getvalue()


def run_cli_process(*argv: object, timeout: float = 300.0, **kw) -> subprocess.CompletedProcess:
    """``python -m bridge_monitor.cli ARGV`` as a new process, its output captured as text."""
    return subprocess.run([*CLI, *map(str, argv)], capture_output=True, text=True, timeout=timeout, **kw)
