"""Ground contact at home: the ground is the plane z = 0 (NED, down positive).

The vehicle on the ground rests level with its yaw kept: no sinking, bouncing or sliding, and its
landing gear holds it against roll, pitch and yaw torques. It lifts off only once the rotors push it
up harder than weight (plus any downdraft drag) pulls it down. A touchdown zeroes the motion and
records the descent speed at impact.
"""

from __future__ import annotations

import math

from numba import njit

from flightkit.frames import Quat

GROUND_DOWN_M = 0.0
"""NED down coordinate of the ground plane (m)."""

HARD_LANDING_SPEED_MPS = 1.0
"""A touchdown faster than this (m/s, downwards) is a hard landing."""


@njit(cache=True)
def level_keeping_yaw(qw: float, qx: float, qy: float, qz: float) -> Quat:
    """The level attitude (roll = pitch = 0) with the yaw of the unit quaternion ``(w, x, y, z)``
    (compiled, as the rest of the physics step)."""
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))


@njit(cache=True)
def pressed_down(weight_n: float, thrust_n: float, downdraft_drag_n: float) -> bool:
    """True while the net vertical force on a level vehicle at rest points into the ground (N)."""
    return weight_n + downdraft_drag_n - thrust_n >= 0.0
