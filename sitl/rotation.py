"""Plain-float rotation for the 250 Hz path (the numpy forms live in :mod:`flightkit.frames`)."""

from __future__ import annotations

from flightkit.frames import Quat, Vec3


def ned_to_body(q: Quat, v_ned: Vec3) -> Vec3:
    """``R(q)ᵀ v``: an NED vector in body FRD for the unit quaternion ``q`` (w, x, y, z; body → NED)."""
    qw, qx, qy, qz = q
    vn, ve, vd = v_ned
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    wx, wy, wz = qw * qx, qw * qy, qw * qz
    # each body axis (a column of R) dotted with v
    return (
        (1.0 - 2.0 * (yy + zz)) * vn + 2.0 * (xy + wz) * ve + 2.0 * (xz - wy) * vd,
        2.0 * (xy - wz) * vn + (1.0 - 2.0 * (xx + zz)) * ve + 2.0 * (yz + wx) * vd,
        2.0 * (xz + wy) * vn + 2.0 * (yz - wx) * ve + (1.0 - 2.0 * (xx + yy)) * vd,
    )
