"""ROS 2 nodes of hydrofdi_ros (thin layers over the numpy core)."""
