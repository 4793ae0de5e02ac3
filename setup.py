"""ament_python setup for gyro_platform (colcon build and pip install both use it)."""
from glob import glob
import os
import re

from setuptools import find_packages, setup

package_name = 'gyro_platform'
# The one version of the package: package.xml's (ROS reads it there; pip and --version here)
with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), 'package.xml'),
          encoding='utf-8') as f:
    version = re.search(r'<version>([^<]+)</version>', f.read()).group(1).strip()

setup(
    name=package_name,
    version=version,
    packages=find_packages(exclude=['test', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        (os.path.join('share', package_name), ['package.xml']),
        (os.path.join('share', package_name, 'config'), glob('config/*.yaml')),
        (os.path.join('share', package_name, 'config', 'errors'), glob('config/errors/*.yaml')),
        (os.path.join('share', package_name, 'launch'), glob('launch/*.launch.py')),
        (os.path.join('share', package_name, 'foxglove'), glob('foxglove/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='gyro_platform developers',
    maintainer_email='dev@gyro-platform.invalid',
    description='Simulator of inertial gyro platforms in Rodrigues-Hamilton parameters.',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [
            'gyro_platform_node = gyro_platform.ros.node:main',
            'base_motion = gyro_platform.ros.base_motion:main',
            'recorder = gyro_platform.ros.recorder:main',
            'gyro-platform = gyro_platform.cli:main',
        ],
    },
)
