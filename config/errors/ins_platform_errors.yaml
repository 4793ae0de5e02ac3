# gyro_platform_node parameters: an ins_platform with gyro errors, for an error budget.
# 0.01 deg/h of constant drift on each axis and 0.002 deg/sqrt(h) of angle random walk, at 45 deg N.
#
#   gyro-platform budget --params config/errors/ins_platform_errors.yaml --scenario ship --duration 14400
#   gyro_platform_node --ros-args --params-file config/errors/ins_platform_errors.yaml
#
# 1 deg/h = 4.848137e-6 rad/s; 1 deg/sqrt(h) = 2.908882e-4 rad/sqrt(s).
gyro_platform_node:
  ros__parameters:
    system: ins_platform
    initial_latitude: 45.0     # deg
    max_step: 0.01             # s
    drift_rate: [4.848137e-8, 4.848137e-8, 4.848137e-8]   # rad/s: 0.01 deg/h per axis
    drift_noise_density: 5.817764e-7                       # rad/sqrt(s): 0.002 deg/sqrt(h)
    noise_seed: 1
