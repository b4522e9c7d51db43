"""One-dimensional jerk-limited motion: constant-jerk phases, the profile they form, and two planners.

A :class:`Profile1D` starts at path coordinate s = 0 with speed ``v0`` and acceleration ``a0`` and is
a list of ``(duration_s, jerk_mps3)`` phases; position, speed and acceleration are exact piecewise
polynomials (cubic, quadratic, linear), so they are continuous by construction. The planners give
time-optimal phase lists under |v| <= v_max, |a| <= a_max, |j| <= j_max (the classic 7-phase
"S-curve"):

- :func:`velocity_change` takes (v0, a0) to (v1, 0): accelerate with +j, hold a_max, release with -j.
- :func:`rest_to_rest` moves a distance from rest to rest: a velocity change up to the peak speed,
  a cruise, and the mirror-image velocity change down to zero.
"""

from __future__ import annotations

import math
from bisect import bisect_right

Phase = tuple[float, float]
"""One constant-jerk phase: (duration s, jerk m/s³)."""

_EPS = 1e-12


class Profile1D:
    """Motion along a path coordinate from (s=0, v0, a0) through constant-jerk phases.

    After the last phase the motion continues with the final speed and zero acceleration (a rest
    when the profile ends at zero speed, a steady crawl otherwise).
    """

    __slots__ = ("duration_s", "end_s_m", "end_v_mps", "_t", "_s", "_v", "_a", "_j")

    def __init__(self, phases: list[Phase], v0_mps: float = 0.0, a0_mps2: float = 0.0) -> None:
        t, s, v, a = 0.0, 0.0, v0_mps, a0_mps2
        self._t: list[float] = []
        self._s: list[float] = []
        self._v: list[float] = []
        self._a: list[float] = []
        self._j: list[float] = []
        for dur, jerk in phases:
            if dur <= _EPS:
                continue
            self._t.append(t)
            self._s.append(s)
            self._v.append(v)
            self._a.append(a)
            self._j.append(jerk)
            s += v * dur + a * dur * dur / 2.0 + jerk * dur**3 / 6.0
            v += a * dur + jerk * dur * dur / 2.0
            a += jerk * dur
            t += dur
        self.duration_s = t
        self.end_s_m = s
        self.end_v_mps = v
        if not self._t:  # no phase: constant speed from the start
            self._t.append(0.0)
            self._s.append(0.0)
            self._v.append(v0_mps)
            self._a.append(0.0)
            self._j.append(0.0)

    def at(self, tau_s: float) -> tuple[float, float, float]:
        """(s m, v m/s, a m/s²) at ``tau_s`` seconds after the start (clamped to the start before it)."""
        if tau_s >= self.duration_s:
            return self.end_s_m + self.end_v_mps * (tau_s - self.duration_s), self.end_v_mps, 0.0
        if tau_s <= 0.0:
            return 0.0, self._v[0], self._a[0]
        i = bisect_right(self._t, tau_s) - 1
        dt = tau_s - self._t[i]
        v, a, j = self._v[i], self._a[i], self._j[i]
        return (
            self._s[i] + v * dt + a * dt * dt / 2.0 + j * dt**3 / 6.0,
            v + a * dt + j * dt * dt / 2.0,
            a + j * dt,
        )


def velocity_change(
    v0_mps: float, a0_mps2: float, v1_mps: float, a_max_mps2: float, j_max_mps3: float
) -> list[Phase]:
    """Time-optimal phases from speed ``v0`` and acceleration ``a0`` to speed ``v1`` at zero acceleration."""
    # The speed reached by bringing the acceleration to zero as fast as the jerk allows.
    v_free = v0_mps + a0_mps2 * abs(a0_mps2) / (2.0 * j_max_mps3)
    if abs(v1_mps - v_free) < _EPS:
        return [(abs(a0_mps2) / j_max_mps3, -math.copysign(j_max_mps3, a0_mps2))] if a0_mps2 else []
    sign = 1.0 if v1_mps > v_free else -1.0
    a0 = sign * a0_mps2  # in the frame where the change is positive
    dv = sign * (v1_mps - v0_mps)
    a_peak = max(a_max_mps2, a0)
    t_plateau = (dv - (2.0 * a_peak * a_peak - a0 * a0) / (2.0 * j_max_mps3)) / a_peak
    if t_plateau < 0.0:  # the plateau is never reached: a triangular acceleration pulse
        a_peak = math.sqrt(max(j_max_mps3 * dv + a0 * a0 / 2.0, 0.0))
        t_plateau = 0.0
    return [
        ((a_peak - a0) / j_max_mps3, sign * j_max_mps3),
        (t_plateau, 0.0),
        (a_peak / j_max_mps3, -sign * j_max_mps3),
    ]


def _rest_to_speed_time_s(v_mps: float, a_max_mps2: float, j_max_mps3: float) -> float:
    """Duration of the time-optimal velocity change from rest to ``v`` (s)."""
    if v_mps * j_max_mps3 >= a_max_mps2 * a_max_mps2:
        return a_max_mps2 / j_max_mps3 + v_mps / a_max_mps2
    return 2.0 * math.sqrt(v_mps / j_max_mps3)


def rest_to_rest(distance_m: float, v_max_mps: float, a_max_mps2: float, j_max_mps3: float) -> list[Phase]:
    """Time-optimal phases moving ``distance_m`` >= 0 from rest to rest."""
    if distance_m <= _EPS:
        return []
    # Speeding up to v and back down covers v * T(v) (each half covers v * T(v) / 2).
    v_peak = v_max_mps
    cruise_s = (distance_m - v_peak * _rest_to_speed_time_s(v_peak, a_max_mps2, j_max_mps3)) / v_peak
    if cruise_s < 0.0:  # too short to reach v_max: solve v * T(v) = distance
        cruise_s = 0.0
        a2_j = a_max_mps2 * a_max_mps2 / j_max_mps3
        v_peak = (-a2_j + math.sqrt(a2_j * a2_j + 4.0 * a_max_mps2 * distance_m)) / 2.0
        if v_peak < a2_j:  # acceleration limit not reached either
            v_peak = (distance_m * math.sqrt(j_max_mps3) / 2.0) ** (2.0 / 3.0)
    return [
        *velocity_change(0.0, 0.0, v_peak, a_max_mps2, j_max_mps3),
        (cruise_s, 0.0),
        *velocity_change(v_peak, 0.0, 0.0, a_max_mps2, j_max_mps3),
    ]
