"""
ROS 2 layer: the nodes (simulator, base motion, recorder) and their rclpy glue.

The only place rclpy is imported at module level.  Elsewhere rclpy's serialization is
imported on first use only: by :mod:`gyro_platform.wire.inputs` for payloads in another
CDR encapsulation, by :mod:`gyro_platform.bag.reader` and :mod:`gyro_platform.bag.writer`
for rclpy message objects, and by the report and the demo; the core imports no ROS.
"""
