# gyro_platform_node parameters: gyrohorizoncompass.
# Spatial gyrohorizoncompass (C§2, Zhbanov): two rotors of angular momentum H each.
# angular_momentum 0 means 2H = lm*v at the first sample (rotor axes parallel).
# Needs a moving base (Darboux trihedron).
#
# Load with: gyro_platform_node --ros-args --params-file config/gyrohorizoncompass.yaml
# The key is the node name; after remapping it (-r __node:=other) write that name or '/**'.
# Every parameter, its unit and range: the README. Omitted ones take their defaults.
gyro_platform_node:
  ros__parameters:
    system: gyrohorizoncompass
    reference_trihedron: azimuth_free
    earth_radius: 6371000.0    # m
    gravity: 9.81              # m/s^2
    earth_rate: 7.292115e-5    # rad/s (0 = the papers' non-rotating sphere)
    initial_latitude: 45.0     # deg; give base_motion the same: its fixes set the position
    initial_longitude: 0.0     # deg
    # rad, rotation vector ideal -> actual at the first sample:
    # tilted 1 mrad (3.4 arcmin) about x0
    initial_error: [1.0e-3, 0.0, 0.0]
    initial_error_rate: [0.0, 0.0, 0.0]  # rad/s
    pendulosity: 1.0           # kg*m
    angular_momentum: 0.0      # kg*m^2/s, H of each rotor
    max_step: 0.01             # s
    # --- the node (the README) ---
    frame_id: enu
    max_speed: 1000.0          # m/s, faster velocity samples are rejected
    max_acceleration: 200.0    # m/s^2, larger acceleration samples are rejected
    max_gap: 1.0               # s, longer steps are bridged and warned about
    reset_threshold: 1.0       # s, a stamp going back further resets the simulation
    diagnostics_period: 1.0    # s of wall time
    record: false
    bag_path: ''               # '' = bags/gyro_platform_<YYYYmmdd-HHMMSS> in the cwd
