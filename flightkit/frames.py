"""Frames, rotations and geodetic conversion: the one place that owns conventions.

Conventions used everywhere in the project:

- World frame: local NED (x north, y east, z down), origin at home, metres.
- Body frame: FRD (x forward, y right, z down).
- Quaternions are Hamilton, scalar first ``(w, x, y, z)``, and rotate body FRD vectors into NED:
  ``v_ned = R(q) @ v_frd``.
- Euler angles are the aerospace Z-Y-X sequence (yaw, then pitch, then roll), radians.
- Geodetic positions: latitude / longitude in degrees, altitude in metres AMSL.
"""

from __future__ import annotations

import math

import numpy as np

GRAVITY_MPS2 = 9.80665
"""Standard gravity (m/s²)."""

EARTH_RADIUS_M = 6_378_137.0
"""WGS-84 equatorial radius (m), used by the flat-earth conversion."""

Vec3 = tuple[float, float, float]
"""A 3-vector as plain floats (the frame and unit are in the name that holds it)."""

Quat = tuple[float, float, float, float]
"""A unit quaternion (w, x, y, z) as plain floats, body FRD → NED."""


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Return ``q`` scaled to unit norm (identity if ``q`` is zero)."""
    n = math.sqrt(float(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]))
    if n == 0.0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.asarray(q, dtype=float) / n


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p ⊗ q`` (both scalar first)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ]
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_to_rotmat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix R (3×3) with ``v_ned = R @ v_frd`` for the unit quaternion ``q``."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_from_rotmat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w ≥ 0) of the rotation matrix ``r`` (body FRD → NED)."""
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    out = quat_normalize(np.array(q))
    return out if out[0] >= 0.0 else -out


def quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """Quaternion of Z-Y-X Euler angles (radians)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def euler_from_quat(q: np.ndarray) -> tuple[float, float, float]:
    """Z-Y-X Euler angles ``(roll, pitch, yaw)`` in radians of the unit quaternion ``q``."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def quat_from_rotvec(rotvec_rad: np.ndarray) -> np.ndarray:
    """Quaternion of a rotation vector (axis × angle, radians)."""
    angle = math.sqrt(float(rotvec_rad @ rotvec_rad))
    if angle < 1e-12:
        return quat_normalize(np.array([1.0, *(0.5 * np.asarray(rotvec_rad))]))
    axis = np.asarray(rotvec_rad) / angle
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * axis)])


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix: ``skew(a) @ b == a × b``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-π, π)."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


def geodetic_to_ned(
    lat_deg: float, lon_deg: float, alt_m: float, home_lat_deg: float, home_lon_deg: float, home_alt_m: float
) -> np.ndarray:
    """Flat-earth conversion (the paper's eq 2) of a geodetic point to NED metres around home."""
    north_m = math.radians(lat_deg - home_lat_deg) * EARTH_RADIUS_M
    east_m = math.radians(lon_deg - home_lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(home_lat_deg))
    return np.array([north_m, east_m, -(alt_m - home_alt_m)])


def ned_to_geodetic(
    pos_ned_m: np.ndarray, home_lat_deg: float, home_lon_deg: float, home_alt_m: float
) -> tuple[float, float, float]:
    """Inverse of :func:`geodetic_to_ned`: NED metres around home to (lat°, lon°, alt m AMSL)."""
    lat_deg = home_lat_deg + math.degrees(pos_ned_m[0] / EARTH_RADIUS_M)
    lon_deg = home_lon_deg + math.degrees(
        pos_ned_m[1] / (EARTH_RADIUS_M * math.cos(math.radians(home_lat_deg)))
    )
    return lat_deg, lon_deg, home_alt_m - float(pos_ned_m[2])
