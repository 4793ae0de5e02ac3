"""ament_pep257 docstring conventions, as in every ament_python package."""
import os

from ament_pep257.main import main
import pytest

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=[os.path.join(ROOT, p) for p in ('gyro_platform', 'test', 'bench')])
    assert rc == 0, 'Found code style errors / warnings'
