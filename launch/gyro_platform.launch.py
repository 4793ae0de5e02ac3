"""
Start gyro_platform_node with config/<system>.yaml; optionally base_motion and recording.

For a full ROS 2 Jazzy install (the launch and launch_ros packages are not on PyPI, so the
wheel-based .venv cannot run this; ``make demo`` starts the same processes itself):

    ros2 launch gyro_platform gyro_platform.launch.py system:=ins_platform \
        with_base_motion:=true scenario:=ship record:=true

Arguments: ``system`` (which share/gyro_platform/config/<system>.yaml the node loads),
``with_base_motion`` (also start base_motion, default false), ``scenario`` (its base motion),
``record`` and ``bag_path`` (the node's own recording: inputs, outputs and /diagnostics),
``use_sim_time`` (the node follows /clock; base_motion then publishes it).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

SYSTEMS = ('schuler_pendulum', 'physical_pendulum', 'ins_platform', 'gyroframe',
           'instrument_vertical', 'gyrohorizoncompass', 'lagrange_top', 'general')
SCENARIOS = ('stationary', 'circle', 'schuler_circulation', 'ship', 'aircraft')


def generate_launch_description():
    """Declare the arguments, the node and the optional base_motion."""
    system = LaunchConfiguration('system')
    with_base_motion = LaunchConfiguration('with_base_motion')
    scenario = LaunchConfiguration('scenario')
    record = LaunchConfiguration('record')
    bag_path = LaunchConfiguration('bag_path')
    use_sim_time = LaunchConfiguration('use_sim_time')
    config = PathJoinSubstitution([FindPackageShare('gyro_platform'), 'config',
                                   [system, '.yaml']])
    return LaunchDescription([
        DeclareLaunchArgument('system', default_value='schuler_pendulum', choices=SYSTEMS,
                              description='gyro platform system: config/<system>.yaml'),
        DeclareLaunchArgument('with_base_motion', default_value='false',
                              choices=('true', 'false'),
                              description='also start base_motion (a built-in scenario)'),
        DeclareLaunchArgument('scenario', default_value='aircraft', choices=SCENARIOS,
                              description="base_motion's scenario"),
        DeclareLaunchArgument('record', default_value='false', choices=('true', 'false'),
                              description='the node records inputs, outputs and /diagnostics'),
        DeclareLaunchArgument('bag_path', default_value='',
                              description="bag folder to create; '' = "
                                          'bags/gyro_platform_<YYYYmmdd-HHMMSS>'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              choices=('true', 'false'),
                              description='the node runs on /clock (base_motion publishes it)'),
        Node(package='gyro_platform', executable='gyro_platform_node',
             name='gyro_platform_node', output='screen',
             parameters=[config, {
                 'record': ParameterValue(record, value_type=bool),
                 # a string even when empty ('' would otherwise parse as YAML null)
                 'bag_path': ParameterValue(bag_path, value_type=str),
                 'use_sim_time': ParameterValue(use_sim_time, value_type=bool),
             }]),
        Node(package='gyro_platform', executable='base_motion', name='base_motion',
             output='screen', condition=IfCondition(with_base_motion),
             parameters=[{
                 'scenario': scenario,
                 'publish_clock': ParameterValue(use_sim_time, value_type=bool),
                 # start once the node listens: its inputs are best effort
                 'wait_for_subscribers': 1,
             }]),
    ])
