"""Packaging: package.xml, console scripts, the venv set-up, and a real `colcon build` found the `ros2 run` way."""

from __future__ import annotations

import importlib.metadata
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "bridge_monitor"

#: The executables the issues ask for, and their entry points.
EXECUTABLES = {
    "bridge-monitor": "bridge_monitor.cli:main",
    "simulator": "bridge_monitor.ros.simulator_node:main",
    "sync": "bridge_monitor.ros.sync_node:main",
    "estimator": "bridge_monitor.ros.estimator_node:main",
    "bag_replay": "bridge_monitor.ros.bag_replay_node:main",
    "recorder": "bridge_monitor.ros.recorder_node:main",
    "dashboard": "bridge_monitor.ros.dashboard_node:main",
}
EXEC_DEPENDS = {
    "rclpy", "std_msgs", "sensor_msgs", "nav_msgs", "diagnostic_msgs", "rosgraph_msgs", "std_srvs",
    "python3-numpy", "python3-scipy", "python3-ruamel.yaml",
}
HELP_TIMEOUT_S = 60

# --- package.xml and setup.py ------------------------------------------------------------------------------------


def test_package_xml_is_format3_ament_python_with_the_required_dependencies():
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == PACKAGE
    assert root.findtext("export/build_type") == "ament_python"
    assert root.findtext("license") == "Apache-2.0"
    assert root.find("maintainer") is not None and root.find("maintainer").get("email")
    exec_depends = {e.text for e in root.findall("exec_depend")}
    assert EXEC_DEPENDS <= exec_depends, f"missing exec_depend: {sorted(EXEC_DEPENDS - exec_depends)}"
    assert "python3-pytest" in {e.text for e in root.findall("test_depend")}


def test_package_xml_passes_catkin_pkg_validation():
    # catkin_pkg is the parser colcon-ros and rosdep use; parse_package validates the format-3 schema rules.
    from catkin_pkg.package import parse_package

    pkg = parse_package(str(REPO / "package.xml"))
    assert pkg.package_format == 3 and pkg.name == PACKAGE
    assert pkg.version == importlib.metadata.version(PACKAGE), "package.xml and setup.py versions differ"
    assert EXEC_DEPENDS <= {d.name for d in pkg.exec_depends}


def test_console_scripts_match_the_executables():
    eps = importlib.metadata.distribution(PACKAGE).entry_points.select(group="console_scripts")
    assert {ep.name: ep.value for ep in eps} == EXECUTABLES


def test_console_scripts_are_runnable_by_name_from_the_venv():
    bindir = Path(sys.executable).parent
    missing = [name for name in EXECUTABLES if shutil.which(name, path=str(bindir)) is None]
    assert not missing, f"not in {bindir}: {missing} (run `make venv`)"


def test_setup_cfg_puts_scripts_where_ros2_run_looks():
    text = (REPO / "setup.cfg").read_text()
    assert re.search(r"^\[develop\]\s*\nscript_dir\s*=\s*\$base/lib/bridge_monitor\s*$", text, re.M)
    assert re.search(r"^\[install\]\s*\ninstall_scripts\s*=\s*\$base/lib/bridge_monitor\s*$", text, re.M)


# --- the venv and its lock ----------------------------------------------------------------------------------------


def _lock(here_only: bool = False) -> dict[str, str]:
    """Pins by normalised name; ``here_only``: without those whose environment marker is false here."""
    from packaging.markers import Marker

    pins = {}
    for n, line in enumerate((REPO / "requirements" / "lock.txt").read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        m = re.fullmatch(r"([A-Za-z0-9._-]+)==([A-Za-z0-9.+!-]+)(?:\s*;\s*(.+))?", line)
        assert m, f"lock.txt line {n} is not an exact pin: {line!r}"
        if not (here_only and m[3] and not Marker(m[3]).evaluate()):
            pins[re.sub(r"[-_.]+", "-", m[1]).lower()] = m[2]
    return pins


def test_lock_pins_every_top_level_requirement():
    pins = _lock()
    for name in ("base.txt", "dev.txt"):
        for line in (REPO / "requirements" / name).read_text().splitlines():
            line = line.split("#")[0].strip()
            if not line or line.startswith("-r"):
                continue
            top = re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9._-]+", line)[0]).lower()
            assert top in pins, f"{name}: {top} is not pinned in lock.txt"


def test_venv_matches_the_lock():
    if Path(sys.prefix).resolve() != (REPO / ".venv").resolve():
        pytest.skip(f"not running from the project's .venv ({sys.prefix})")
    wrong = {}
    for name, version in _lock(here_only=True).items():
        try:
            got = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            got = None
        if got != version:
            wrong[name] = (version, got)
    assert not wrong, f"installed versions differ from lock.txt (pin, installed): {wrong}; run `make venv`"


def test_make_venv_is_up_to_date_so_a_second_make_test_installs_nothing():
    if Path(sys.prefix).resolve() != (REPO / ".venv").resolve() or shutil.which("make") is None:
        pytest.skip("needs make and the project's .venv")
    out = subprocess.run(["make", "-n", "venv"], cwd=REPO, capture_output=True, text=True, check=True).stdout
    assert "pip " not in out and "-m venv" not in out, f"make would reinstall:\n{out}"


def test_ci_runs_make_test_only():
    commands = [
        line.strip() for line in (REPO / ".ci" / "run").read_text().splitlines()
        if line.strip() and not line.lstrip().startswith("#")
    ]
    assert commands[0] == "set -euo pipefail"
    rest = [c for c in commands[1:] if not c.startswith("cd ")]
    assert rest[-1] == "exec make test </dev/null"
    # before it, only Debian's packages for the browser test (chromium), the Foxglove client test (nodejs, npm) and
    # the PostgreSQL tests (postgresql),
    # each when missing, installed non-interactively in one apt-get call
    block = rest[:-1]
    assert block[:4] == ['missing=""', '[ -x /usr/bin/chromium ] || missing="$missing chromium"',
                         '{ command -v node && command -v npm; } >/dev/null || missing="$missing nodejs npm"',
                         'compgen -G "/usr/lib/postgresql/*/bin/pg_ctl" >/dev/null || missing="$missing postgresql"']
    assert block[4] == 'if [ -n "$missing" ]; then' and block[-1] == "fi", block
    installs = [c for c in block if "apt-get install" in c]
    assert all("DEBIAN_FRONTEND=noninteractive" in c and " -y " in c and c.endswith("$missing >/dev/null")
               for c in installs) and len(installs) == 1, installs


def test_rclpy_starts_in_a_subprocess_on_this_sessions_private_domain(ros_domain_id):
    code = (
        "import os, rclpy\n"
        "rclpy.init()\n"
        "node = rclpy.create_node('packaging_probe')\n"
        "print(os.environ['ROS_DOMAIN_ID'], os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'], node.get_name())\n"
        "node.destroy_node()\n"
        "rclpy.shutdown()\n"
        "import ament_index_python\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == [str(ros_domain_id), "LOCALHOST", "packaging_probe"]


# --- colcon build, then find and start each executable as `ros2 run` does -----------------------------------------


def _source_files(dest: Path) -> None:
    """Copy the repository's files (tracked and not ignored; everything but build products without git)."""
    try:
        listed = subprocess.run(
            ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
            cwd=REPO, capture_output=True, text=True, check=True,
        ).stdout.split("\0")
    except (OSError, subprocess.CalledProcessError):
        ignore = shutil.ignore_patterns(".git", ".venv", "build", "install", "log", "out", "__pycache__", "*.egg-info")
        shutil.copytree(REPO, dest, ignore=ignore)
        return
    for rel in filter(None, listed):
        src = REPO / rel
        if src.is_file():  # a tracked file deleted in the work tree is skipped
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


@pytest.fixture(scope="module")
def colcon_ws(tmp_path_factory) -> Path:
    """A workspace with this package in src/, built by the venv's colcon."""
    colcon = Path(sys.executable).parent / "colcon"
    if not colcon.exists():
        pytest.fail(f"{colcon} missing: colcon-common-extensions is in requirements/dev.txt (run `make venv`)")
    ws = tmp_path_factory.mktemp("ws")
    _source_files(ws / "src" / PACKAGE)
    env = {k: v for k, v in os.environ.items() if k not in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH")}
    env["COLCON_HOME"] = str(ws / ".colcon")  # no user defaults or mixins
    env["PATH"] = f"{colcon.parent}{os.pathsep}{env.get('PATH', '')}"
    build = subprocess.run(
        [str(colcon), "build", "--event-handlers", "console_cohesion+"],
        cwd=ws, env=env, capture_output=True, text=True, timeout=300,
    )
    assert build.returncode == 0, f"colcon build failed:\n{build.stdout}\n{build.stderr}"
    return ws


def _sourced_env(ws: Path) -> dict[str, str]:
    """The environment after `source install/setup.bash`, as a ROS user has it."""
    base = {k: v for k, v in os.environ.items() if k not in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH")}
    out = subprocess.run(
        ["bash", "-c", 'source install/setup.bash && env -0'], cwd=ws, env=base, capture_output=True, check=True,
    ).stdout.decode()
    return dict(item.split("=", 1) for item in out.split("\0") if "=" in item)


@pytest.mark.slow  # a colcon build
def test_colcon_installs_the_ament_marker_package_xml_and_data(colcon_ws):
    prefix = colcon_ws / "install" / PACKAGE
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    assert (prefix / "share" / PACKAGE / "package.xml").read_bytes() == (REPO / "package.xml").read_bytes()
    for folder, pattern in (("config", "*.yaml"), ("launch", "*.launch.py")):
        for src in sorted((REPO / folder).glob(pattern)):
            assert (prefix / "share" / PACKAGE / folder / src.name).is_file(), f"{folder}/{src.name} not installed"
    site = next(prefix.glob("lib/python3*/site-packages"))
    for src in sorted((REPO / PACKAGE / "scenarios").glob("*.yaml")):
        assert (site / PACKAGE / "scenarios" / src.name).is_file(), f"scenario {src.name} not installed"


@pytest.mark.slow  # a colcon build
def test_colcon_installs_every_executable_in_lib_with_the_venv_python(colcon_ws):
    libdir = colcon_ws / "install" / PACKAGE / "lib" / PACKAGE
    for name in EXECUTABLES:
        exe = libdir / name
        assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing or not executable"
        shebang = exe.read_text().splitlines()[0]
        assert shebang == f"#!{sys.executable}", f"{name}: {shebang!r} is not the venv's interpreter"


@pytest.mark.slow  # a colcon build
def test_sourced_workspace_imports_the_installed_package(colcon_ws):
    env = _sourced_env(colcon_ws)
    run = subprocess.run(
        [sys.executable, "-c", "import bridge_monitor; print(bridge_monitor.__file__)"],
        cwd=colcon_ws, env=env, capture_output=True, text=True, check=True,
    )
    assert Path(run.stdout.strip()).is_relative_to(colcon_ws / "install" / PACKAGE)


@pytest.mark.slow  # a colcon build
@pytest.mark.parametrize("name", sorted(EXECUTABLES))
def test_ros2_run_finds_and_starts_executable(colcon_ws, name, monkeypatch):
    module = EXECUTABLES[name].split(":")[0]
    try:
        spec = importlib.util.find_spec(module)
    except ModuleNotFoundError:
        spec = None
    if spec is None:
        pytest.skip(f"{module} is not written yet: the test becomes strict once it exists")
    from ament_index_python.packages import get_package_prefix

    env = _sourced_env(colcon_ws)
    monkeypatch.setenv("AMENT_PREFIX_PATH", env["AMENT_PREFIX_PATH"])
    prefix = Path(get_package_prefix(PACKAGE))  # what `ros2 run` does, then lib/<package>/<executable>
    assert prefix == colcon_ws / "install" / PACKAGE
    exe = prefix / "lib" / PACKAGE / name
    try:
        run = subprocess.run(
            [str(exe), "--help"], cwd=colcon_ws, env=env, capture_output=True, text=True, timeout=HELP_TIMEOUT_S
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"`{name} --help` did not exit within {HELP_TIMEOUT_S} s")
    assert run.returncode == 0, f"`{name} --help` exited {run.returncode}:\n{run.stderr}"


# --- the install on a van with ROS 2 Jazzy (docs/vehicles.md): colcon run by the venv's own Python ------------------


def _bare_venv(path: Path, sees: Path | None = None) -> Path:
    """A venv without pip; with ``sees``, a .pth makes that folder's packages importable, as
    ``--system-site-packages`` makes apt's visible to a venv on Ubuntu."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(path)], check=True, timeout=120)
    if sees is not None:
        site = next(path.glob("lib/python3*/site-packages"))
        (site / "system_site.pth").write_text(f"{sees}\n")
    return path / "bin" / "python"


@pytest.mark.slow  # a colcon build
def test_colcon_run_by_a_venv_python_writes_that_python(tmp_path):
    """`<venv>/bin/python -m colcon build` (the documented van install) writes the venv's interpreter into
    every script, and the scripts start; run by an interpreter that cannot see the dependencies, the same
    script fails on an import, which is what a colcon from another venv gives."""
    import sysconfig

    van = _bare_venv(tmp_path / "van", sees=Path(sysconfig.get_paths()["purelib"]))
    ws = tmp_path / "ws"
    _source_files(ws / "src" / PACKAGE)
    env = {k: v for k, v in os.environ.items() if k not in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH")}
    env["COLCON_HOME"] = str(ws / ".colcon")
    build = subprocess.run([str(van), "-m", "colcon", "build"], cwd=ws, env=env, capture_output=True, text=True,
                           timeout=300)
    assert build.returncode == 0, f"colcon build failed:\n{build.stdout}\n{build.stderr}"
    libdir = ws / "install" / PACKAGE / "lib" / PACKAGE
    for name in EXECUTABLES:
        assert (libdir / name).read_text().splitlines()[0] == f"#!{van}", name
    sourced = _sourced_env(ws)
    run = subprocess.run([str(libdir / "sync"), "--help"], cwd=ws, env=sourced, capture_output=True, text=True,
                         timeout=HELP_TIMEOUT_S)
    assert run.returncode == 0 and "vehicle_count" in run.stdout, run.stderr
    other = _bare_venv(tmp_path / "other")  # sees neither the venv's packages nor a system's
    run = subprocess.run([str(other), str(libdir / "sync"), "--help"], cwd=ws, env=sourced, capture_output=True,
                         text=True, timeout=HELP_TIMEOUT_S)
    assert run.returncode != 0 and "ModuleNotFoundError: No module named" in run.stderr, run.stderr
