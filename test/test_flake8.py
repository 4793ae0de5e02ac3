"""
ament_flake8, as in every ament_python package.

ROS 2 style: line length 99, Google import order, single quotes, docstrings.
"""
import os

from ament_flake8.main import main_with_errors
import pytest

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    paths = [os.path.join(ROOT, p) for p in ('gyro_platform', 'test', 'bench', 'setup.py')]
    rc, errors = main_with_errors(argv=paths)
    assert rc == 0, f'Found {len(errors)} code style errors / warnings:\n' + '\n'.join(errors)
