"""ament_python setup for gyro_platform (colcon build and pip install both use it)."""
from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'gyro_platform'

setup(
    name=package_name,
    version='0.1.0',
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
