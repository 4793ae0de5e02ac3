"""
gyro_platform: simulator of inertial gyro platforms in Rodrigues-Hamilton parameters.

The physics core (``gyro_platform.core``) knows nothing of ROS; ROS lives in
``gyro_platform.ros``, bags in ``gyro_platform.bag``.  The physics as implemented, with the
papers' equation numbers, is in docs/physics.md.
"""
# first, before the heavy imports: a Ctrl-C while a ROS executable starts is one line
from gyro_platform.ros import early_interrupt  # noqa: F401  (installs itself)
from gyro_platform.campaign_runner import run_campaign  # noqa: F401, I100
from gyro_platform.core.ensemble import EnsembleResult, simulate_ensemble  # noqa: F401
from gyro_platform.core.kernel_status import KinematicsError, NonFiniteStateError  # noqa: F401
from gyro_platform.core.parameters import CORE_PARAMETERS, ParameterError  # noqa: F401
from gyro_platform.core.simulator import (  # noqa: F401
    PlatformState, simulate, SimulationResult, Simulator,
)


def _version() -> str:
    """Return the installed distribution's version (setup.py takes it from package.xml)."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version('gyro_platform')
    except PackageNotFoundError:        # a source tree on sys.path: its package.xml
        import os
        import re
        path = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'package.xml')
        try:
            with open(path, encoding='utf-8') as f:
                return re.search(r'<version>([^<]+)</version>', f.read()).group(1).strip()
        except (OSError, AttributeError):
            return '0+unknown'


__version__ = _version()
