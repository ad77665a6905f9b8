"""The uploaded geofence (sitl.autopilot.geofence) as PX4 reads the fence items: polygons of
param1 consecutive vertices, circles of radius param1, inclusion and exclusion; malformed
areas left out and named; a point inside at least one inclusion and outside every exclusion.
"""

from __future__ import annotations

import math

import pytest

from conftest import HOME, deg_e7
from sitl.autopilot import geofence as gf
from sitl.autopilot.mission import MissionItem

INC, EXC = gf.FENCE_POLYGON_INCLUSION, gf.FENCE_POLYGON_EXCLUSION
SQUARE = [(0.0, 0.0), (0.0, 10.0), (10.0, 10.0), (10.0, 0.0)]


def _item(seq: int, command: int, n: float, e: float, param1: float,
          xy: tuple[int, int] | None = None) -> MissionItem:
    x, y = xy if xy is not None else deg_e7(n, e)
    return MissionItem(seq, 5, command, 0, 1, param1, 0.0, 0.0, 0.0, x, y, 0.0, 1)


def _polygon(first: int, command: int, corners, count: float | None = None) -> list[MissionItem]:
    n = len(corners) if count is None else count
    return [_item(first + k, command, a, b, n) for k, (a, b) in enumerate(corners)]


def test_polygon_vertices_are_local_ne_metres_about_the_origin():
    fence = gf.build_fence(_polygon(0, INC, SQUARE), HOME)
    (poly,) = fence.areas
    assert isinstance(poly, gf.Polygon) and poly.inclusion and fence.problems == ()
    for (n, e), (vn, ve) in zip(SQUARE, poly.vertices_ne_m):
        assert abs(vn - n) < 0.02 and abs(ve - e) < 0.02
    (hole,) = gf.build_fence(_polygon(0, EXC, SQUARE), HOME).areas
    assert not hole.inclusion


@pytest.mark.parametrize("n,e,inside", [
    (5.0, 5.0, True), (0.5, 9.5, True), (9.5, 0.5, True), (-0.5, 5.0, False),
    (10.5, 5.0, False), (5.0, -0.5, False), (5.0, 10.5, False), (20.0, 20.0, False),
])
def test_a_point_is_inside_a_polygon_by_ray_casting(n, e, inside):
    poly = gf.Polygon(tuple(SQUARE), True)
    assert poly.contains(n, e) is inside


def test_a_concave_polygon_and_a_triangle():
    # an L: the notch at the top right is outside
    ell = gf.Polygon(((0.0, 0.0), (0.0, 10.0), (5.0, 10.0), (5.0, 5.0), (10.0, 5.0),
                      (10.0, 0.0)), True)
    assert ell.contains(2.0, 8.0) and ell.contains(8.0, 2.0) and not ell.contains(8.0, 8.0)
    tri = gf.Polygon(((0.0, 0.0), (10.0, 0.0), (0.0, 10.0)), True)
    assert tri.contains(2.0, 2.0) and tri.contains(4.9, 4.9) and not tri.contains(5.1, 5.1)
    assert not tri.contains(-1.0, 2.0) and not tri.contains(2.0, -1.0)


def test_a_circle_includes_its_rim():
    c = gf.Circle((10.0, -5.0), 3.0, True)
    assert c.contains(13.0, -5.0) and c.contains(10.0, -8.0) and c.contains(10.0, -5.0)
    assert not c.contains(13.01, -5.0) and not c.contains(10.0, -1.99)
    (built,) = gf.build_fence([_item(0, gf.FENCE_CIRCLE_EXCLUSION, 10.0, -5.0, 3.0)],
                              HOME).areas
    assert isinstance(built, gf.Circle) and not built.inclusion and built.radius_m == 3.0
    assert math.dist(built.center_ne_m, (10.0, -5.0)) < 0.02


def test_inside_one_inclusion_and_outside_every_exclusion():
    left = gf.Circle((0.0, 0.0), 10.0, True)
    right = gf.Circle((0.0, 30.0), 10.0, True)
    hole = gf.Circle((0.0, 30.0), 2.0, False)
    fence = gf.Fence((left, right, hole))
    assert fence and fence.contains(0.0, 5.0) and fence.contains(0.0, 25.0)
    assert not fence.contains(0.0, 15.0) and not fence.contains(0.0, 30.0)
    holes_only = gf.Fence((hole,))
    assert holes_only.contains(0.0, 0.0) and not holes_only.contains(0.0, 31.0)
    assert not gf.Fence() and gf.Fence().contains(0.0, 0.0)
    assert gf.Fence((hole, right)).contains(0.0, 25.0)     # the order of areas: no matter
    assert not gf.Fence((hole, right)).contains(0.0, 30.0)


def test_malformed_areas_are_left_out_and_named_and_the_rest_kept():
    items = (_polygon(0, INC, SQUARE[:2])                                 # 2 vertices
             + _polygon(2, EXC, SQUARE, count=5)                          # says 5, has 4
             + [_item(6, gf.FENCE_CIRCLE_INCLUSION, 0.0, 0.0, 0.0),       # radius 0
                _item(7, gf.FENCE_CIRCLE_INCLUSION, 0.0, 0.0, math.nan),
                _item(8, gf.FENCE_RETURN_POINT, 1.0, 1.0, 0.0),           # not an area: fine
                _item(9, 16, 0.0, 0.0, 0.0)]                              # not a fence item
             + _polygon(10, INC, SQUARE))
    fence = gf.build_fence(items, HOME)
    assert fence.problems == ("polygon at item 0 (2 vertices) ignored",
                              "polygon at item 2 (5 vertices) ignored",
                              "circle at item 6 ignored (radius 0.0)",
                              "circle at item 7 ignored (radius nan)",
                              "item 9: command 16 is not a fence item, ignored")
    assert len(fence.areas) == 1 and fence.areas[0].contains(5.0, 5.0)


def test_a_polygon_broken_in_the_middle_is_skipped_whole():
    mixed = _polygon(0, INC, SQUARE)
    mixed[2] = _item(2, EXC, 10.0, 10.0, 4)                 # another command mid-polygon
    fence = gf.build_fence(mixed + _polygon(4, EXC, SQUARE), HOME)
    assert fence.problems[0] == "polygon at item 0 (4 vertices) ignored"
    other = _polygon(0, INC, SQUARE)
    other[3] = _item(3, INC, 10.0, 0.0, 3)                  # another count mid-polygon
    assert gf.build_fence(other, HOME).problems[0] == "polygon at item 0 (4 vertices) ignored"
    nan_count = [_item(k, INC, n, e, math.nan) for k, (n, e) in enumerate(SQUARE)]
    fence = gf.build_fence(nan_count, HOME)
    assert fence.areas == () and fence.problems[0] == "polygon at item 0 (0 vertices) ignored"
    assert all(p.endswith("(0 vertices) ignored") for p in fence.problems)


def test_vertices_and_centres_out_of_range_leave_their_area_out():
    bad_lat = _polygon(0, INC, SQUARE)
    bad_lat[1] = _item(1, INC, 0.0, 0.0, 4, xy=(900_000_001, 0))
    fence = gf.build_fence(bad_lat + _polygon(4, EXC, SQUARE), HOME)
    assert fence.problems == ("polygon at item 0 (4 vertices) ignored",)
    assert len(fence.areas) == 1 and not fence.areas[0].inclusion
    bad_lon = _item(0, gf.FENCE_CIRCLE_INCLUSION, 0.0, 0.0, 5.0, xy=(0, -1_800_000_001))
    assert gf.build_fence([bad_lon], HOME).problems == ("circle at item 0 ignored (radius 5.0)",)
    edge = _item(0, gf.FENCE_CIRCLE_INCLUSION, 0.0, 0.0, 5.0, xy=(-900_000_000, 1_800_000_000))
    assert len(gf.build_fence([edge], HOME).areas) == 1      # the poles and the date line: ok


def test_triangles_small_circles_and_a_lone_vertex_followed_by_an_area():
    tri = gf.build_fence(_polygon(0, INC, [(0.0, 0.0), (10.0, 0.0), (0.0, 10.0)]), HOME)
    assert len(tri.areas) == 1 and tri.problems == () and tri.contains(2.0, 2.0)
    small = gf.build_fence([_item(0, gf.FENCE_CIRCLE_EXCLUSION, 0.0, 0.0, 0.5)], HOME)
    assert len(small.areas) == 1 and small.areas[0].radius_m == 0.5
    lone = _polygon(0, EXC, SQUARE[:1]) + [_item(1, gf.FENCE_CIRCLE_INCLUSION, 0.0, 0.0, 9.0)]
    fence = gf.build_fence(lone, HOME)
    assert fence.problems == ("polygon at item 0 (1 vertices) ignored",)
    assert len(fence.areas) == 1 and isinstance(fence.areas[0], gf.Circle)


@pytest.mark.parametrize("xy,kept", [
    ((-900_000_000, 0), True), ((900_000_000, 0), True),
    ((0, -1_800_000_000), True), ((0, 1_800_000_000), True),
    ((-905_000_000, 0), False), ((0, 1_805_000_000), False),
])
def test_circle_centres_up_to_the_poles_and_the_date_line(xy, kept):
    fence = gf.build_fence([_item(0, gf.FENCE_CIRCLE_INCLUSION, 0.0, 0.0, 5.0, xy=xy)], HOME)
    assert (len(fence.areas) == 1) is kept and (fence.problems == ()) is kept


def test_a_point_level_with_a_vertex_is_counted_once():
    # a diamond: the test ray from a point level (same east) with a vertex passes through it
    diamond = gf.Polygon(((0.0, 5.0), (5.0, 10.0), (10.0, 5.0), (5.0, 0.0)), True)
    for n, inside in ((5.0, True), (1.0, True), (9.0, True), (-1.0, False), (11.0, False)):
        assert diamond.contains(n, 5.0) is inside, n
    kite = gf.Polygon(((0.0, 0.0), (4.0, 5.0), (10.0, 0.0), (4.0, -5.0)), True)
    for n, inside in ((2.0, True), (4.0, True), (-1.0, False), (12.0, False)):
        assert kite.contains(n, 0.0) is inside, n
