# gyro_platform_node parameters: gyroframe.
# Two-rotor pendulous gyroframe (C§7), Schuler-tuned: k = lm*R, a = 1 - I3/(lm R).
#
# Load with: gyro_platform_node --ros-args --params-file config/gyroframe.yaml
# The key is the node name; after remapping it (-r __node:=other) write that name or '/**'.
# Every parameter, its unit and range: the README. Omitted ones take their defaults.
gyro_platform_node:
  ros__parameters:
    system: gyroframe
    reference_trihedron: azimuth_free
    earth_radius: 6371000.0    # m
    gravity: 9.81              # m/s^2
    earth_rate: 7.292115e-5    # rad/s (0 = the papers' non-rotating sphere)
    initial_latitude: 45.0     # deg; give base_motion the same: its fixes set the position
    initial_longitude: 0.0     # deg
    # rad, rotation vector ideal -> actual at the first sample:
    # tilted 1 mrad (3.4 arcmin) about x0 (east)
    initial_error: [1.0e-3, 0.0, 0.0]
    initial_error_rate: [0.0, 0.0, 0.0]  # rad/s
    pendulosity: 1.0           # kg*m
    polar_inertia: 1000.0      # kg*m^2, I3 with the rotors
    spin_rate: 0.0             # rad/s, r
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
