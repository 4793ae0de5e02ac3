"""
gyro_platform: simulator of inertial gyro platforms in Rodrigues-Hamilton parameters.

The physics core (``gyro_platform.core``) is plain numpy; ROS lives in ``gyro_platform.ros``,
bags in ``gyro_platform.bag``.
"""
from gyro_platform.core.parameters import CORE_PARAMETERS, ParameterError  # noqa: F401

from gyro_platform.core.simulator import (  # noqa: F401
    PlatformState, simulate, SimulationResult, Simulator,
)


def __getattr__(name: str):
    # Ensembles need numba; importing them lazily keeps `import gyro_platform` working without.
    if name in ('simulate_ensemble', 'EnsembleResult'):
        from gyro_platform.core import ensemble
        return getattr(ensemble, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


__version__ = '0.1.0'
