"""The geofence as pure geometry (navigation/geofence.py): zones from fence items, the breach and
predicted-breach checks, and whether a path's legs stay inside."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.navigation.geofence import (
    Braking,
    Circle,
    FenceZones,
    Geofence,
    GeofenceConfig,
    Polygon,
    stopping_point,
    zones_from_items,
)
from autopilot.topics import MissionItem
from flightkit.frames import geodetic_to_ned, ned_to_geodetic

from .conftest import HOME

HOME_NED = (0.0, 0.0, 0.0)
BRAKING = Braking(acc_xy_mps2=2.0, jerk_xy_mps3=4.0, acc_down_mps2=3.0, jerk_z_mps3=20.0)
SQUARE = Polygon(((-20.0, -20.0), (20.0, -20.0), (20.0, 20.0), (-20.0, 20.0)), inclusion=True)
# an L: the square without its north-east quarter
ELL = Polygon(((-20.0, -20.0), (20.0, -20.0), (20.0, 0.0), (0.0, 0.0), (0.0, 20.0), (-20.0, 20.0)), True)


def fence(*zones: Polygon | Circle, **config: float) -> Geofence:
    return Geofence(FenceZones(zones), dataclasses.replace(GeofenceConfig(), **config))


def item(seq: int, command: int, ne: tuple[float, float], p1: float, p2: float = 0.0) -> MissionItem:
    lat, lon, _ = ned_to_geodetic(np.array([ne[0], ne[1], 0.0]), *HOME)
    return MissionItem(seq, command, mavlink.MAV_FRAME_GLOBAL_INT, (p1, p2, 0.0, 0.0), lat, lon, 0.0, False)


def to_ne(lat: float, lon: float) -> tuple[float, float]:
    n, e, _ = geodetic_to_ned(lat, lon, HOME[2], *HOME)
    return float(n), float(e)


def test_points_inside_and_outside_polygons_and_circles() -> None:
    assert ELL.contains((-10.0, -10.0)) and ELL.contains((10.0, -10.0)) and ELL.contains((-10.0, 10.0))
    assert not ELL.contains((10.0, 10.0))  # the missing quarter
    assert not ELL.contains((30.0, 0.0))
    ring = Circle((5.0, 5.0), 3.0, inclusion=True)
    assert ring.contains((5.0, 7.9)) and not ring.contains((5.0, 8.1))


def test_inside_one_inclusion_group_and_outside_every_exclusion() -> None:
    # GIVEN two groups: group 0 is the square AND a circle (their overlap), group 1 a far circle
    f = fence(
        SQUARE, Circle((0.0, 0.0), 10.0, True, group=0), Circle((100.0, 0.0), 10.0, True, group=1),
        Circle((-5.0, 0.0), 2.0, inclusion=False),
    )
    assert f.violation((5.0, 0.0, -3.0), HOME_NED) is None  # inside group 0
    assert f.violation((15.0, 15.0, -3.0), HOME_NED) == ("outside the fence", False)  # square only
    assert f.violation((100.0, 5.0, -3.0), HOME_NED) is None  # inside group 1
    assert f.violation((-5.0, 1.0, -3.0), HOME_NED) == ("inside an exclusion zone", False)


def test_limits_from_home() -> None:
    f = fence(max_hor_dist_m=30.0, max_ver_dist_m=20.0)
    assert f.active and f.violation((29.0, 0.0, -19.0), HOME_NED) is None
    assert f.violation((25.0, 25.0, -5.0), HOME_NED) == ("maximum distance 30 m", False)
    assert f.violation((0.0, 0.0, -21.0), HOME_NED) == ("maximum altitude 20 m", True)
    assert not fence().active  # nothing uploaded, no limits: nothing to enforce
    assert not dataclasses.replace(f, enabled=False).active  # DO_FENCE_ENABLE 0


def test_fence_items_become_zones() -> None:
    c = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    items = [item(k, c, ne, 4.0, 1.0) for k, ne in enumerate([(-20, -20), (20, -20), (20, 20), (-20, 20)])]
    items.append(item(4, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, (5.0, 5.0), 3.0))
    zones = zones_from_items(items, to_ne)
    polygon, circle = zones.zones
    assert isinstance(polygon, Polygon) and polygon.inclusion and polygon.group == 1
    assert np.allclose(polygon.vertices_ne_m, SQUARE.vertices_ne_m, atol=1e-3)
    assert isinstance(circle, Circle) and not circle.inclusion and circle.radius_m == 3.0
    assert np.allclose(circle.center_ne_m, (5.0, 5.0), atol=1e-3)


@pytest.mark.parametrize(
    ("items", "problem"),
    [
        ([item(0, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, (0, 0), 3.0)], "cut short"),
        ([item(0, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, (0, 0), 2.0)], ">= 3 vertices"),
        ([item(0, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, (0, 0), 0.0)], "not > 0"),
        ([item(0, mavlink.MAV_CMD_NAV_WAYPOINT, (0, 0), 0.0)], "not a fence item"),
    ],
)
def test_malformed_fence_lists_are_refused_with_the_item(items: list[MissionItem], problem: str) -> None:
    with pytest.raises(ValueError, match=f"fence item 0: .*{problem}"):
        zones_from_items(items, to_ne)


def test_the_stopping_point_lies_ahead_by_the_braking_distance() -> None:
    assert stopping_point((1.0, 2.0, -5.0), (0.0, 0.0, 0.0), BRAKING) == (1.0, 2.0, -5.0)
    # 2 m/s north: 2 (0.5 + 2 / 8) + 4 / 4 = 2.5 m
    n, e, d = stopping_point((0.0, 0.0, -5.0), (2.0, 0.0, 0.0), BRAKING)
    assert (n, e, d) == pytest.approx((2.5, 0.0, -5.0))
    # climbing 1 m/s: 1 (0.5 + 3 / 40) + 1 / 6 m higher; a descent predicts nothing
    rising = stopping_point((0.0, 0.0, -5.0), (0.0, 0.0, -1.0), BRAKING)
    assert rising[2] == pytest.approx(-5.0 - 0.575 - 1 / 6)
    assert stopping_point((0.0, 0.0, -5.0), (0.0, 0.0, 1.0), BRAKING)[2] == -5.0


def test_a_vehicle_heading_for_the_line_breaches_before_it_crosses() -> None:
    f = fence(SQUARE)
    # 2 m short of the north edge at 2 m/s towards it: still inside, but it would stop 0.5 m outside
    breach = f.check((18.0, 0.0, -5.0), (2.0, 0.0, 0.0), HOME_NED, BRAKING)
    assert breach is not None and breach.predicted and breach.what == "outside the fence"
    assert breach.breach_type == mavlink.FENCE_BREACH_BOUNDARY
    assert f.check((18.0, 0.0, -5.0), (-2.0, 0.0, 0.0), HOME_NED, BRAKING) is None  # going away
    outside = f.check((21.0, 0.0, -5.0), (0.0, 0.0, 0.0), HOME_NED, BRAKING)
    assert outside is not None and not outside.predicted
    no_predict = fence(SQUARE, predict=0)
    assert no_predict.check((18.0, 0.0, -5.0), (2.0, 0.0, 0.0), HOME_NED, BRAKING) is None


def test_a_climb_towards_the_ceiling_breaches_the_altitude_limit() -> None:
    f = fence(max_ver_dist_m=10.0)
    breach = f.check((0.0, 0.0, -9.5), (0.0, 0.0, -1.5), HOME_NED, BRAKING)
    assert breach is not None and breach.vertical and breach.predicted
    assert breach.breach_type == mavlink.FENCE_BREACH_MAXALT


def test_paths_legs_are_checked_exactly() -> None:
    ell = fence(ELL)
    # both ends inside the L, the leg cuts across the missing quarter
    assert ell.path_violation([(10.0, -10.0, -5.0), (-10.0, 10.0, -5.0)], HOME_NED) is None
    cut = [(15.0, -5.0, -5.0), (-5.0, 15.0, -5.0)]
    assert ell.path_violation(cut, HOME_NED) == (1, "leaves the fence")
    # the first point itself outside is leg 0
    start_outside = [(10.0, 10.0, -5.0), (-10.0, -10.0, -5.0)]
    assert ell.path_violation(start_outside, HOME_NED) == (0, "outside the fence")
    # a leg across an exclusion circle, its ends outside the circle
    hole = fence(SQUARE, Circle((0.0, 0.0), 3.0, inclusion=False))
    across = [(-10.0, 0.0, -5.0), (10.0, 0.0, -5.0)]
    assert hole.path_violation(across, HOME_NED) == (1, "crosses an exclusion zone")
    assert hole.path_violation([(-10.0, 5.0, -5.0), (10.0, 5.0, -5.0)], HOME_NED) is None
    # from one inclusion group into another where they overlap: inside all along
    two = fence(Circle((0.0, 0.0), 10.0, True, 0), Circle((15.0, 0.0), 10.0, True, 1))
    assert two.path_violation([(0.0, 0.0, -5.0), (15.0, 0.0, -5.0)], HOME_NED) is None
    apart = fence(Circle((0.0, 0.0), 5.0, True, 0), Circle((15.0, 0.0), 5.0, True, 1))
    assert apart.path_violation([(0.0, 0.0, -5.0), (15.0, 0.0, -5.0)], HOME_NED) == (1, "leaves the fence")
    # a waypoint above the ceiling, a leg beyond the distance limit
    limits = fence(max_ver_dist_m=10.0, max_hor_dist_m=50.0)
    path = [(0.0, 0.0, 0.0), (0.0, 0.0, -5.0), (0.0, 0.0, -12.0)]
    assert limits.path_violation(path, HOME_NED) == (2, "maximum altitude 10 m")
    far = [(0.0, 0.0, -5.0), (60.0, 0.0, -5.0)]
    assert limits.path_violation(far, HOME_NED) == (1, "maximum distance 50 m")


def test_an_inactive_fence_allows_everything() -> None:
    far = [(0.0, 0.0, 0.0), (1e4, 0.0, -500.0)]
    assert fence().path_violation(far, HOME_NED) is None
    assert fence().check((1e4, 0.0, -500.0), (10.0, 0.0, 0.0), HOME_NED, BRAKING) is None
    assert math.isfinite(BRAKING.lag_s)
