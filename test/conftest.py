"""Root test configuration: an isolated ROS 2 domain for this pytest session, and the markers.

The environment is set when this file is imported, i.e. before any test module imports rclpy, so that
rclpy in this process and every subprocess (nodes started by tests) use the same private domain.

Under pytest-xdist (``make test`` runs ``-n 3``) every worker is a process of its own that imports this
file and claims a domain of its own, so that the workers' graphs never see each other. A worker inherits
the controller's environment, ROS_DOMAIN_ID included, so it never takes that value as given.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from bridge_monitor.ros import demo

#: Recorded test durations: the order xdist hands the tests out in (support/schedule.py).
_DURATIONS = Path(__file__).with_name("durations.json")
#: The xdist worker id (gw0, gw1, ...); unset in a serial session and in the xdist controller.
WORKER = os.environ.get("PYTEST_XDIST_WORKER")


def _claim_domain_id() -> int | None:
    """Honour ROS_DOMAIN_ID if set (None if it is no valid ID); else claim a free one (``demo.claim_free_domain``).

    The lock (held until the session ends) keeps concurrent pytest sessions on this machine, e.g. several
    developers' runs, the xdist workers of one run, and a ``make demo``, off each other's domains. An xdist
    worker always claims its own: one preset ID shared by two workers would join their graphs.
    """
    preset = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if preset and WORKER is None:
        return int(preset) if preset.isdigit() and int(preset) <= 232 else None
    # a worker never takes the ID it inherited: the controller (or the user's graph) holds it without a lock
    domain = demo.claim_free_domain(exclude={int(preset)} if preset.isdigit() else set())
    if domain is None:
        raise pytest.UsageError(f"all ROS domain IDs {demo.DOMAINS.start}..{demo.DOMAINS.stop - 1} are in use")
    return domain


ROS_DOMAIN_ID = _claim_domain_id()
if ROS_DOMAIN_ID is not None:
    os.environ["ROS_DOMAIN_ID"] = str(ROS_DOMAIN_ID)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)  # peers outside this machine would defeat LOCALHOST


def pytest_configure(config: pytest.Config) -> None:
    if ROS_DOMAIN_ID is None:
        raise pytest.UsageError(f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']!r} is not an integer in 0..232")
    config.addinivalue_line("markers", "ros: uses rclpy and DDS (real processes on localhost)")
    config.addinivalue_line("markers", "slow: takes more than a few seconds (colcon build, full simulations)")
    config.addinivalue_line("markers", "browser: drives a real browser (chromium); make check deselects it")
    if getattr(config.option, "dist", "no") == "loadgroup" and _DURATIONS.exists():
        config.option.loadscopereorder = False  # the order is test/durations.json's (pytest_collection_modifyitems)


def pytest_report_header(config: pytest.Config) -> str:
    workers = " (controller; each xdist worker claims its own)" if getattr(config.option, "numprocesses", None) else ""
    return f"ROS_DOMAIN_ID={ROS_DOMAIN_ID}{workers} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST"


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    """The domain ID this session's nodes and subprocesses use."""
    return ROS_DOMAIN_ID


@pytest.fixture(scope="session")
def sim():
    """``sim(name, *overrides)`` -> SimulationResult, made once per session (support/simulated.py)."""
    from support.simulated import Simulated

    return Simulated()


@pytest.fixture(scope="session")
def passes(sim):
    """``passes(name)`` -> (PassData, Assessment) of one simulated pass of the named scenario, made once."""
    return sim.assessed


@pytest.fixture(scope="session")
def postgres():
    """A private PostgreSQL server (support/postgres.py), started once per session (per xdist worker)."""
    from support.postgres import server

    yield from server()


@pytest.fixture
def pg_url(postgres) -> str:
    """The URL of a new, empty database on the session's server."""
    return postgres.database()


# --- the order of the tests under xdist (support/schedule.py) -----------------------------------------------------
def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--record-durations", action="store_true",
                     help="write every test's duration to test/durations.json (the order xdist workers get them)")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under xdist: the modules whose set-up dominates run whole on one worker, and the longest work goes first.

    Every worker sorts its collection the same way (from the same file), so the controller sees one order.
    A serial run keeps the file order.
    """
    if WORKER is None:
        return
    from support import schedule

    durations = schedule.load(_DURATIONS)
    if not durations:  # xdist's own order: groups first, by their number of tests
        return
    whole = schedule.groups(durations)
    for item in items:
        if item.get_closest_marker("xdist_group") is None and schedule.module_of(item.nodeid) in whole:
            item.add_marker(pytest.mark.xdist_group(whole[schedule.module_of(item.nodeid)]))
    group_of = []
    for item in items:
        marks = sorted(str(m.args[0] if m.args else m.kwargs.get("name", "default"))
                       for m in item.iter_markers("xdist_group"))
        group_of.append("_".join(marks) or None)
    items[:] = [items[i] for i in schedule.order([i.nodeid for i in items], group_of, durations)]


_recorded: dict[str, dict[str, float]] = {}


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if WORKER is None:  # the controller (or a serial run) sees every worker's reports
        _recorded.setdefault(report.nodeid, {})[report.when] = report.duration


def pytest_sessionfinish(session: pytest.Session) -> None:
    if WORKER is None and session.config.getoption("record_durations") and _recorded:
        from support import schedule

        schedule.write({k: (v.get("setup", 0.0), sum(v.values())) for k, v in _recorded.items()}, _DURATIONS)
