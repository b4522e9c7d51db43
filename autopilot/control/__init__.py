"""The autopilot's controllers, in two levels, and the registry that builds each named controller.

    50 Hz   PositionController (PidPositionController | Fallback(MpcPositionController, PID))
                EstimatedState + ReferenceHorizon → AttitudeThrustSetpoint   (both via ThrustVector, eq 17–18)
    250 Hz  InnerLoop: a VehicleController (AttitudeRateCascade: AttitudeController → RateController,
                or one that replaces it) AttitudeThrustSetpoint → TorqueThrustSetpoint,
            then ControlAllocator TorqueThrustSetpoint → motor commands in [0, 1] (inverse of eq 10)

:mod:`autopilot.control.registry` builds each controller of :mod:`flightkit.controllers` and lists the
config classes whose fields are MAVLink parameters (``CONTROL_CONFIGS``, see docs/control.md).
"""

from autopilot.control.allocation import (
    AllocationConfig,
    AllocationResult,
    ControlAllocator,
    wrench_from_commands,
)
from autopilot.control.attitude import AttitudeConfig, AttitudeController
from autopilot.control.fallback import Fallback
from autopilot.control.inner_loop import AttitudeRateCascade, InnerLoop, InnerLoopOutput, Motors
from autopilot.control.interface import (
    ControllerDiagnostics,
    PositionController,
    ReferenceShape,
    Solver,
    SolverStats,
    VehicleController,
)
from autopilot.control.mpc_position import MpcConfig, MpcPlan, MpcPositionController
from autopilot.control.pid_position import POSITION_RATE_HZ, PidPositionConfig, PidPositionController
from autopilot.control.rate import RATE_LOOP_HZ, RateConfig, RateController
from autopilot.control.thrust_vector import AccelerationLimits, ThrustVector, ThrustVectorConfig

__all__ = [
    "POSITION_RATE_HZ",
    "RATE_LOOP_HZ",
    "AccelerationLimits",
    "AllocationConfig",
    "AllocationResult",
    "AttitudeConfig",
    "AttitudeController",
    "AttitudeRateCascade",
    "ControlAllocator",
    "ControllerDiagnostics",
    "Fallback",
    "InnerLoop",
    "InnerLoopOutput",
    "Motors",
    "MpcConfig",
    "MpcPlan",
    "MpcPositionController",
    "PidPositionConfig",
    "PidPositionController",
    "PositionController",
    "RateConfig",
    "RateController",
    "ReferenceShape",
    "Solver",
    "SolverStats",
    "ThrustVector",
    "ThrustVectorConfig",
    "VehicleController",
    "wrench_from_commands",
]
