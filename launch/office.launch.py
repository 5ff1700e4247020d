"""The office side: the web dashboard of every convoy's results on the office computer (docs/vehicles.md,
"The vehicle kit"). It subscribes to the results the vehicles' estimators publish (same ROS_DOMAIN_ID,
ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET on both sides) and shows the history database it is given.

    ros2 launch bridge_monitor office.launch.py history:=/srv/bridge_monitor/history.sqlite host:=0.0.0.0 \
        route:=/srv/bridge_monitor/route.yaml

There is no history writer node: the estimator writes the history where it runs (the vehicle); copy that file
to the office, or assess the recorded bags there (``bridge-monitor assess BAG --route FILE --history FILE``).
launch and launch_ros are not installable from PyPI here; the tests parse this file and start its node with
the same parameters (test/ros/test_launch_kit.py).
"""

from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description():
    return LaunchDescription(
        [
            DeclareLaunchArgument("history", default_value="", description="history database to show (read-only)"),
            DeclareLaunchArgument("route", default_value="", description="route file: the first page lists its "
                                  "bridges by name"),
            DeclareLaunchArgument("host", default_value="127.0.0.1", description="address of the web page"),
            DeclareLaunchArgument("port", default_value="8080", description="TCP port of the web page"),
            DeclareLaunchArgument("namespace", default_value="", description="namespace of the convoy's graph"),
            Node(
                package="bridge_monitor",
                executable="dashboard",
                name="dashboard",
                namespace=LaunchConfiguration("namespace"),
                parameters=[{"use_sim_time": False, "history": LaunchConfiguration("history"),
                             "route": LaunchConfiguration("route"),
                             "host": LaunchConfiguration("host"), "port": LaunchConfiguration("port")}],
                output="screen",
            ),
        ]
    )
