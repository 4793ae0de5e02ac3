"""rosbag2-compatible MCAP bags: the only place that imports mcap."""
