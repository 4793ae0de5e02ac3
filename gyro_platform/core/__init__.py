"""Physics core: plain numpy, no ROS, no mcap."""
