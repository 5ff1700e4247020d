"""Start the bridge_monitor node graph: simulator, sync, estimator and the web dashboard (127.0.0.1:8080,
docs/dashboard.md), with config/bridge_monitor.yaml, and config/estimation.yaml (the estimator's settings) given to
both the sync and the estimator node, so that the sync node cuts the windows where the estimator crops.

    ros2 launch bridge_monitor bridge_monitor.launch.py namespace:=bridge_a scenario:=support_fixed

(launch and launch_ros are not installable from PyPI here; the tests parse this file and check
that it names only executables and parameters that exist.)
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description():
    share = get_package_share_directory("bridge_monitor")
    params = os.path.join(share, "config", "bridge_monitor.yaml")
    estimation = os.path.join(share, "config", "estimation.yaml")  # one block, the same for sync and estimator
    namespace = LaunchConfiguration("namespace")
    scenario = LaunchConfiguration("scenario")
    rate_factor = LaunchConfiguration("rate_factor")
    passes = LaunchConfiguration("passes")
    return LaunchDescription(
        [
            DeclareLaunchArgument("namespace", default_value="", description="namespace of the whole graph"),
            DeclareLaunchArgument("scenario", default_value="intact", description="scenario name(s), comma-separated"),
            DeclareLaunchArgument("rate_factor", default_value="1.0", description="1 = real time, 0 = fast"),
            DeclareLaunchArgument("passes", default_value="1", description="passes to publish (0 = forever)"),
            Node(
                package="bridge_monitor",
                executable="sync",
                name="sync",
                namespace=namespace,
                parameters=[params, estimation],
                output="screen",
            ),
            Node(
                package="bridge_monitor",
                executable="estimator",
                name="estimator",
                namespace=namespace,
                parameters=[params, estimation],
                output="screen",
            ),
            Node(
                package="bridge_monitor",
                executable="dashboard",
                name="dashboard",
                namespace=namespace,
                parameters=[params],
                output="screen",
            ),
            Node(
                package="bridge_monitor",
                executable="simulator",
                name="simulator",
                namespace=namespace,
                parameters=[
                    params,
                    {"scenario": scenario, "rate_factor": rate_factor, "passes": passes, "min_subscribers": 1},
                ],
                output="screen",
            ),
        ]
    )
