# gyro_platform_node parameters: physical_pendulum.
# An untuned physical pendulum (period about 0.9 s): it swings on every
# acceleration of the pivot. max_step is small to resolve the swing.
#
# Load with: gyro_platform_node --ros-args --params-file config/physical_pendulum.yaml
# The key is the node name; after remapping it (-r __node:=other) write that name or '/**'.
# Every parameter, its unit and range: the README. Omitted ones take their defaults.
gyro_platform_node:
  ros__parameters:
    system: physical_pendulum
    reference_trihedron: azimuth_free
    earth_radius: 6371000.0    # m
    gravity: 9.81              # m/s^2
    earth_rate: 7.292115e-5    # rad/s (0 = the papers' non-rotating sphere)
    initial_latitude: 45.0     # deg; give base_motion the same: its fixes set the position
    initial_longitude: 0.0     # deg
    # rad, rotation vector ideal -> actual at the first sample:
    # tilted 0.05 rad (2.9 deg) about x0 (east): a 0.9 s swing
    initial_error: [0.05, 0.0, 0.0]
    initial_error_rate: [0.0, 0.0, 0.0]  # rad/s
    pendulosity: 1.0           # kg*m: 10 kg with its centre of mass 0.1 m below the pivot
    equatorial_inertia: 0.2    # kg*m^2, I1 = I2 about the pivot
    polar_inertia: 0.1         # kg*m^2, I3
    spin_rate: 0.0             # rad/s
    max_step: 0.001            # s
    # --- the node (the README) ---
    frame_id: enu
    max_speed: 1000.0          # m/s, faster velocity samples are rejected
    max_acceleration: 200.0    # m/s^2, larger acceleration samples are rejected
    max_gap: 1.0               # s, longer steps are bridged and warned about
    reset_threshold: 1.0       # s, a stamp going back further resets the simulation
    diagnostics_period: 1.0    # s of wall time
    record: false
    bag_path: ''               # '' = bags/gyro_platform_<YYYYmmdd-HHMMSS> in the cwd
