"""ROS 2 shells (the only rclpy code): simulator, sync and estimator nodes and their helpers."""
