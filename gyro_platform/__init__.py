"""
gyro_platform: simulator of inertial gyro platforms in Rodrigues-Hamilton parameters.

The physics core (``gyro_platform.core``) knows nothing of ROS; the message interface (topics,
types, CDR) is ``gyro_platform.wire``, the MCAP container ``gyro_platform.bag``, the ROS
executables ``gyro_platform.ros``; the apps (``bag_replay``, ``bag_report`` and
``reporting``, ``campaign_runner``, ``track_import``, ``demo``) sit beside them and
``gyro_platform.commands`` holds the faces of ``gyro-platform``'s subcommands.  The physics as
implemented, with the papers' equation numbers, is in docs/physics.md.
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
from gyro_platform.version import __version__  # noqa: F401
