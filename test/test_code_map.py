"""
The code as a map: the boundaries the layout draws hold in every import statement.

Read from the source tree (``tools/import_graph.py``, with :mod:`ast`: nothing is imported),
module-level and function-local imports alike:

* no import circle;
* no two modules share a file name (``commands/<command>.py`` is a command's face, the logic
  has a name of its own);
* ``gyro_platform/bag/`` (the MCAP container) imports nothing of the core or the message
  interface (``wire/``);
* the core imports neither rclpy nor a ROS message package;
* no module outside ``gyro_platform/core/kernel/`` imports a slot name of the kernel's layout.

Each test names every offender in one message.
"""
import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(__file__)), 'tools'))
import import_graph  # noqa: E402,I100,I202  (tools/ is not a package)

PACKAGE = import_graph.PACKAGE_DIR
ROS_PACKAGES = (r'^(rclpy|rosidl_\w+|builtin_interfaces|std_msgs|geometry_msgs|sensor_msgs|'
                r'nav_msgs|diagnostic_msgs|tf2_msgs|rcl_interfaces|ament_index_python)(\.|$)')
SLOT_NAMES = r'^((C|M|O|Y)_[A-Z]|OUT_SIZE$|CFG_SIZE$|KIN_SIZE$|MEM_SIZE$)'


def _fail_with(found, what):
    if found:
        pytest.fail(f'{len(found)} {what}:\n  ' + '\n  '.join(found))


def test_no_import_circle():
    cycles = import_graph.import_cycles(PACKAGE)
    _fail_with([' -> '.join(c) for c in cycles], 'import circles (function-local imports too)')


def test_no_two_modules_share_a_basename():
    shared = import_graph.shared_basenames(PACKAGE)
    _fail_with([f"{name}: {', '.join(found)}" for name, found in shared.items()],
               'file names used by more than one module')


def test_the_bag_container_knows_no_core_and_no_message_interface():
    found = import_graph.offenders(PACKAGE, 'gyro_platform.bag',
                                   r'^gyro_platform\.(core|wire)(\.|$)')
    _fail_with(found, 'imports of gyro_platform.core or gyro_platform.wire in gyro_platform.bag')


def test_the_core_imports_no_ros():
    found = import_graph.offenders(PACKAGE, 'gyro_platform.core', ROS_PACKAGES)
    _fail_with(found, 'imports of rclpy or ROS messages in gyro_platform.core')


def test_no_kernel_slot_outside_the_kernel():
    found = [line for line in import_graph.offenders(PACKAGE, 'gyro_platform', '.', SLOT_NAMES)
             if not line.startswith('gyro_platform.core.kernel.')]
    _fail_with(found, 'kernel slot names imported outside gyro_platform.core.kernel')
