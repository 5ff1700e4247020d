"""ament_python package set-up for bridge_monitor (colcon in a ROS workspace, or pip in a venv)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "bridge_monitor"

#: Console scripts. The ROS executables are found by `ros2 run bridge_monitor <name>` after `colcon build`.
CONSOLE_SCRIPTS = [
    "bridge-monitor = bridge_monitor.cli:main",
    "simulator = bridge_monitor.ros.simulator_node:main",
    "sync = bridge_monitor.ros.sync_node:main",
    "estimator = bridge_monitor.ros.estimator_node:main",
    "bag_replay = bridge_monitor.ros.bag_replay_node:main",
    "recorder = bridge_monitor.ros.recorder_node:main",
    "dashboard = bridge_monitor.ros.dashboard_node:main",
]

#: Estimation methods (bridge_monitor.estimation.methods): name = the module declaring its METHOD.
METHODS = [f"{name} = bridge_monitor.estimation.methods.{name}:METHOD"
           for name in ("paper", "robust", "field", "frequency")]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "fuzz", "fuzz.*"]),
    package_data={PACKAGE: ["simulation/scenarios/*.yaml", "dashboard/static/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml") + glob("config/*.json"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
    ],
    # ROS dependencies come from package.xml (rosdep) or, in the venv, from requirements/lock.txt.
    install_requires=["setuptools"],
    python_requires=">=3.10",
    zip_safe=True,
    maintainer="bridge_monitor maintainers",
    maintainer_email="bridge-monitor@example.com",
    description="Drive-by bridge screening from a convoy of instrumented vehicles (ROS 2 Jazzy).",
    license="Apache-2.0",
    entry_points={"console_scripts": CONSOLE_SCRIPTS, "bridge_monitor.methods": METHODS},
)
