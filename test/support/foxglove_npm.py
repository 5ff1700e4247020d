"""Foxglove's published client library, ``@foxglove/ws-protocol`` (pinned), from the npm registry, for tests.

``client_dir()`` installs it (and ``ws``, the WebSocket for node 20, which has none built in) once into a
cache directory (``$XDG_CACHE_HOME`` or ``~/.cache``, ``bridge_monitor/npm-ws-protocol-<version>``) and
returns it (run the client with ``NODE_PATH`` set to its ``node_modules``); a test is skipped with one
line only when ``node`` or ``npm`` is missing. ``CLIENT_JS`` is
the client script the tests run with ``node`` in that directory.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

WS_PROTOCOL = "0.8.0"
WS = "8.18.3"
CLIENT_JS = Path(__file__).with_name("foxglove_client.cjs")


def client_dir() -> Path:
    """The directory with ``node_modules/@foxglove/ws-protocol`` at :data:`WS_PROTOCOL` (installed when missing)."""
    for tool in ("node", "npm"):
        if shutil.which(tool) is None:
            pytest.skip(f"no {tool} on this machine (Debian: apt-get install nodejs npm): the Foxglove client "
                        "library test needs it")
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    target = cache / "bridge_monitor" / f"npm-ws-protocol-{WS_PROTOCOL}-ws-{WS}"
    if (target / "node_modules" / "@foxglove" / "ws-protocol" / "package.json").exists():
        return target
    part = target.with_name(target.name + f".part{os.getpid()}")
    shutil.rmtree(part, ignore_errors=True)
    part.mkdir(parents=True)
    (part / "package.json").write_text('{"private": true}\n')
    done = subprocess.run(["npm", "install", "--no-audit", "--no-fund", "--ignore-scripts", "--save-exact",
                           f"@foxglove/ws-protocol@{WS_PROTOCOL}", f"ws@{WS}"],
                          cwd=part, capture_output=True, text=True, timeout=300)
    if done.returncode != 0:
        raise AssertionError(f"npm install @foxglove/ws-protocol@{WS_PROTOCOL} failed:\n{done.stderr[-2000:]}")
    try:
        part.rename(target)
    except OSError:  # another session installed it meanwhile
        shutil.rmtree(part, ignore_errors=True)
    return target


def start_client(url: str, topic: str, count: int = 1) -> subprocess.Popen:
    """The client script against ``url``, subscribing to ``topic`` until ``count`` messages came (its output:
    one JSON line per event, read with :func:`line`)."""
    where = client_dir()
    return subprocess.Popen(["node", str(CLIENT_JS), url, topic, str(count)], text=True,
                            env=os.environ | {"NODE_PATH": str(where / "node_modules")},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def line(proc: subprocess.Popen) -> dict:
    """The client's next JSON line (AssertionError with its stderr when it ended)."""
    import json

    assert proc.stdout is not None and proc.stderr is not None
    text = proc.stdout.readline()
    assert text, f"the Foxglove client ended: {proc.stderr.read()}"
    return json.loads(text)
