"""The autopilot's controllers: one position-controller interface, two position controllers, one inner loop.

    50 Hz   PositionController (PidPositionController | MpcPositionController)
                EstimatedState + ReferenceHorizon → AttitudeThrustSetpoint   (both via ThrustVector, eq 17–18)
    250 Hz  AttitudeController   AttitudeThrustSetpoint → RateThrustSetpoint
            RateController       RateThrustSetpoint → TorqueThrustSetpoint
            ControlAllocator     TorqueThrustSetpoint → motor commands in [0, 1] (inverse of eq 10)

``CONFIG_CLASSES`` lists every config dataclass whose fields are MAVLink parameters (see docs/control.md).
"""

from autopilot.control.allocation import (
    AllocationConfig,
    AllocationResult,
    ControlAllocator,
    wrench_from_commands,
)
from autopilot.control.attitude import AttitudeConfig, AttitudeController
from autopilot.control.interface import PositionController
from autopilot.control.mpc_position import MpcConfig, MpcPlan, MpcPositionController
from autopilot.control.pid_position import POSITION_RATE_HZ, PidPositionConfig, PidPositionController
from autopilot.control.rate import RATE_LOOP_HZ, RateConfig, RateController
from autopilot.control.thrust_vector import AccelerationLimits, ThrustVector, ThrustVectorConfig

CONFIG_CLASSES: tuple[type, ...] = (
    ThrustVectorConfig,
    PidPositionConfig,
    MpcConfig,
    AttitudeConfig,
    RateConfig,
    AllocationConfig,
)

__all__ = [
    "CONFIG_CLASSES",
    "POSITION_RATE_HZ",
    "RATE_LOOP_HZ",
    "AccelerationLimits",
    "AllocationConfig",
    "AllocationResult",
    "AttitudeConfig",
    "AttitudeController",
    "ControlAllocator",
    "MpcConfig",
    "MpcPlan",
    "MpcPositionController",
    "PidPositionConfig",
    "PidPositionController",
    "PositionController",
    "RateConfig",
    "RateController",
    "ThrustVector",
    "ThrustVectorConfig",
    "wrench_from_commands",
]
