"""The order in which pytest-xdist hands out the tests: the longest indivisible work first.

``test/durations.json`` holds what tests took in a recorded run (``pytest -n 2 --dist loadgroup
--record-durations``, or ``python test/support/schedule.py --from-durations FILE`` from the text of
``--durations=N``): per test id its setup time and its total (setup + call + teardown) in seconds.

Under xdist (``--dist loadgroup``) every test is a work unit of its own unless it carries an ``xdist_group``
mark; the controller sends the units out in collection order, two ahead per worker. :func:`order` sorts the
tests so that the units that cannot be split and take longest start first (a group by its summed time, a
module by its slowest test, which carries the module fixtures' set-up), and the short tests fill the end,
so the two workers finish together. A module keeps its tests together and in file order (its module
fixtures are set up once per worker). :func:`groups` names the modules whose set-up dominates and which
run best whole on one worker (their module fixtures set up once, not once per worker).
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

DURATIONS = Path(__file__).resolve().parents[1] / "durations.json"
#: What a test not in the file is taken to take (s): most tests take less.
UNKNOWN_S = 0.3
#: A module is run whole on one worker when its tests' set-up (its module fixtures) takes at least SETUP_MIN_S and
#: this share of its total time: a second worker would repeat the set-up, and the suite keeps both workers busy,
#: so a repeated set-up is time lost. (The longest such module, test/cli/test_van_workflow.py, is a small part of
#: one worker's share; being long, it is handed out first.)
SETUP_SHARE = 0.15
SETUP_MIN_S = 5.0


def load(path: Path = DURATIONS) -> dict[str, tuple[float, float]]:
    """Test id -> (setup s, total s) from the durations file; empty when there is none."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return {k: (float(v[0]), float(v[1])) for k, v in doc.items()}


def module_of(nodeid: str) -> str:
    return nodeid.split("::", 1)[0]


def groups(durations: dict[str, tuple[float, float]]) -> dict[str, str]:
    """Module path -> xdist group name, for the modules best run whole on one worker (see the module doc)."""
    setup: dict[str, float] = {}
    total: dict[str, float] = {}
    for nodeid, (s, t) in durations.items():
        m = module_of(nodeid)
        setup[m] = setup.get(m, 0.0) + s
        total[m] = total.get(m, 0.0) + t
    return {m: f"module:{m}" for m in total if setup[m] >= max(SETUP_SHARE * total[m], SETUP_MIN_S)}


def order(nodeids: list[str], group_of: list[str | None], durations: dict[str, tuple[float, float]]) -> list[int]:
    """The indices of ``nodeids`` in the order to run them (see the module doc).

    ``group_of[i]`` is test i's xdist group (None: a unit of its own). Ties keep the collection order.
    """
    weight: dict[str, float] = {}
    first: dict[str, int] = {}
    blocks = []
    for i, (nodeid, group) in enumerate(zip(nodeids, group_of, strict=True)):
        block = f"group:{group}" if group else module_of(nodeid)
        seconds = durations.get(nodeid, (0.0, UNKNOWN_S))[1]
        weight[block] = weight.get(block, 0.0) + seconds if group else max(weight.get(block, 0.0), seconds)
        first.setdefault(block, i)
        blocks.append(block)
    return sorted(range(len(nodeids)), key=lambda i: (-weight[blocks[i]], first[blocks[i]], i))


_LINE = re.compile(r"^\s*([0-9.]+)s (setup|call|teardown)\s+(\S+)")


def from_durations_text(text: str) -> dict[str, tuple[float, float]]:
    """Test id -> (setup, total) from the lines pytest's ``--durations=N`` prints (``12.3s call  test/x.py::t``)."""
    parts: dict[str, dict[str, float]] = {}
    for line in text.splitlines():
        m = _LINE.match(line)
        if m:
            parts.setdefault(m.group(3), {})[m.group(2)] = float(m.group(1))
    return {k: (v.get("setup", 0.0), sum(v.values())) for k, v in parts.items()}


def write(durations: dict[str, tuple[float, float]], path: Path = DURATIONS, floor_s: float = 0.2) -> None:
    """Merge ``durations`` into the file (a run of some tests updates those); keep tests of at least ``floor_s``.

    The others are taken as :data:`UNKNOWN_S`; a test that got faster than ``floor_s`` leaves the file.
    """
    merged = load(path) | durations
    keep = {k: [round(s, 2), round(t, 2)] for k, (s, t) in sorted(merged.items()) if t >= floor_s}
    path.write_text(json.dumps(keep, indent=0) + "\n")


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] != "--from-durations":
        sys.exit("usage: schedule.py --from-durations FILE (the output of pytest --durations=N)")
    write(from_durations_text(Path(sys.argv[2]).read_text()))
