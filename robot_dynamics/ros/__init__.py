"""ROS glue shared by the nodes (this subpackage imports rclpy; the core never does)."""
