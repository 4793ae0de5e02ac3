<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gyro_platform</name>
  <version>0.1.0</version>
  <description>
    Simulator of inertial gyro platforms (gyropendulum systems) in Rodrigues-Hamilton parameters:
    Schuler pendulum, azimuth-free INS platform, gyroframe and instrument vertical,
    gyrohorizoncompass, Lagrange top. Base motion in, platform orientation and error out.
  </description>
  <maintainer email="dev@gyro-platform.invalid">gyro_platform developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- numba (the compiled path; optional: numpy fallback), mcap and mcap-ros2-support (bags)
       have no rosdep keys: `pip install -r requirements.txt` (README). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
