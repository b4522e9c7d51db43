"""Measurement models that are more than a selection of states: the tilt-compensated magnetic heading.

Heading: rotate the body field into NED with the estimated attitude (this is the tilt compensation,
followed by the estimated yaw) and compare its horizontal direction atan2(m_E, m_N) with the
declination. The innovation is measured yaw minus estimated yaw, and with R_true = Exp(δθ)·R it is

    y = δθ_D − (m_D / m_H²)·(m_N·δθ_N + m_E·δθ_E) + noise,   var = σ_m² / m_H²,

so the heading also carries the tilt error, scaled by tan(inclination) (about 2 here). The
Jacobian takes the model field's direction (declination, inclination), not the measured one: the
measured horizontal components carry the same noise as the innovation, and a Jacobian built from
them correlates with it and drags the tilt along (seen in the tests as a steady pitch drift).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightkit.frames import wrap_pi

MIN_HORIZONTAL_FRACTION = 0.05
"""A heading needs a horizontal field of at least this fraction of the total field."""


@dataclass(frozen=True)
class HeadingInnovation:
    """A magnetic heading innovation and its linearisation."""

    innovation_rad: float  # measured yaw minus estimated yaw, wrapped to [-π, π)
    h_att: np.ndarray  # ∂y/∂δθ (3,), NED attitude error
    var_rad2: float  # measurement noise variance


def heading_jacobian(declination_deg: float, inclination_deg: float) -> np.ndarray:
    """∂y/∂δθ (3,) of the heading innovation for the model field direction."""
    dec, tan_inc = math.radians(declination_deg), math.tan(math.radians(inclination_deg))
    return np.array([-tan_inc * math.cos(dec), -tan_inc * math.sin(dec), 1.0])


def heading_innovation(
    rot_frd_to_ned: np.ndarray,
    field_frd_gauss: np.ndarray,
    declination_deg: float,
    inclination_deg: float,
    noise_gauss: float,
) -> HeadingInnovation | None:
    """The heading innovation of one mag sample, or None if the field is (nearly) vertical or zero."""
    mn, me, md = (float(c) for c in rot_frd_to_ned @ field_frd_gauss)
    mh2 = mn * mn + me * me
    if mh2 <= (MIN_HORIZONTAL_FRACTION**2) * (mh2 + md * md) or mh2 == 0.0:
        return None
    innovation = wrap_pi(math.radians(declination_deg) - math.atan2(me, mn))
    h_att = heading_jacobian(declination_deg, inclination_deg)
    return HeadingInnovation(innovation, h_att, noise_gauss * noise_gauss / mh2)
