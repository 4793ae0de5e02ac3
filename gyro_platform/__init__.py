"""gyro_platform: simulator of inertial gyro platforms in Rodrigues-Hamilton parameters.

The physics core (``gyro_platform.core``) is plain numpy; ROS lives in ``gyro_platform.ros``,
bags in ``gyro_platform.bag``.
"""
from gyro_platform.core.parameters import CORE_PARAMETERS, ParameterError  # noqa: F401

try:  # the core modules land one by one; keep the package importable meanwhile
    from gyro_platform.core.simulator import PlatformState, SimulationResult, Simulator, simulate  # noqa: F401
except ImportError:  # pragma: no cover
    pass

__version__ = '0.1.0'
