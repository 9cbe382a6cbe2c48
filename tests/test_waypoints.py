"""Intermediate via points (paper, section 4): clearance-maximising routes."""

import numpy as np
import pytest

from mcdpr_ompl.errors import InputError
from mcdpr_ompl.scene import parse_scene
from mcdpr_ompl.waypoints import clearance_route, insert_via_points

SCENE = """
name = "pillar-between"
[floor]
bounds = [0.0, 0.0, 6.0, 4.0]
[[obstacles]]
name = "pillar"
center = [3.0, 2.0]
radius = 0.4
height = 2.0
[[waypoints]]
position = [1.0, 2.0, 0.8]
task = "pick"
[[waypoints]]
position = [5.0, 2.0, 0.9]
task = "place"
"""


def _min_clearance(route, c, r):
    # brute force: dense points along the polyline
    pts = np.concatenate([np.linspace(a, b, 50) for a, b in zip(route[:-1], route[1:])])
    return (np.hypot(*(pts - c).T) - r).min()


def test_route_goes_around_a_pillar_and_ends_exactly():
    scene = parse_scene(SCENE)
    a, b = scene.waypoint_array
    route = clearance_route(scene, a, b)
    assert np.array_equal(route[0], a[:2]) and np.array_equal(route[-1], b[:2])
    # the straight line hits the pillar; the route keeps well clear of it
    assert _min_clearance(np.array([a[:2], b[:2]]), np.array([3.0, 2.0]), 0.4) < 0
    assert _min_clearance(route, np.array([3.0, 2.0]), 0.4) > 0.3
    # a larger clearance weight never gives a route closer to the pillar
    tight = clearance_route(scene, a, b, weight=0.05)
    assert _min_clearance(route, np.array([3.0, 2.0]), 0.4) >= _min_clearance(tight, np.array([3.0, 2.0]), 0.4) - 1e-9


def test_insert_via_points_spacing_heights_and_tasks():
    scene = parse_scene(SCENE)
    out = insert_via_points(scene, spacing=0.6)
    wps = out.waypoint_array
    assert np.array_equal(wps[0], scene.waypoint_array[0]) and np.array_equal(wps[-1], scene.waypoint_array[-1])
    assert all(w.task == "via" for w in out.waypoints[1:-1]) and len(out.waypoints) > 4
    d = np.linalg.norm(np.diff(wps[:, :2], axis=0), axis=1)
    assert d.max() <= 0.6 + 1e-9
    # heights interpolated between the two task heights, monotonically
    assert np.all(np.diff(wps[:, 2]) >= -1e-12) and wps[1:-1, 2].min() > 0.8 and wps[1:-1, 2].max() < 0.9
    # no via point inside the pillar
    assert (np.hypot(wps[:, 0] - 3.0, wps[:, 1] - 2.0) > 0.4).all()


def test_bad_spacing():
    with pytest.raises(InputError, match="spacing"):
        insert_via_points(parse_scene(SCENE), spacing=0.0)


TABLE_PICK = """
name = "pick-on-a-table"
[floor]
bounds = [0.0, 0.0, 6.0, 4.0]
[[obstacles]]
name = "table"
center = [2.0, 2.0]
radius = 0.4
height = 0.85
[[obstacles]]
name = "cabinet"
center = [3.5, 2.0]
radius = 0.3
height = 0.9
[[waypoints]]
position = [2.0, 2.0, 1.0]
task = "pick"
[[waypoints]]
position = [5.0, 2.0, 0.7]
task = "place"
"""


def test_a_route_leaves_the_table_a_pick_stands_over():
    # the pick is above a table taller than the place's height: the route starts over the table (the
    # platform is there) and leaves it; the cabinet, as tall but under neither end, stays forbidden
    scene = parse_scene(TABLE_PICK)
    a, b = scene.waypoint_array
    route = clearance_route(scene, a, b)
    assert np.array_equal(route[0], a[:2]) and np.array_equal(route[-1], b[:2])
    pts = np.concatenate([np.linspace(p, q, 20) for p, q in zip(route[:-1], route[1:])])
    inside = np.hypot(pts[:, 0] - 2.0, pts[:, 1] - 2.0) < 0.4
    assert inside[0] and not inside[-1]
    assert not inside[np.argmin(inside):].any()             # once off the table, the route stays off
    assert _min_clearance(route, np.array([3.5, 2.0]), 0.3) > 0.0
    out = insert_via_points(scene, spacing=0.6)
    assert len(out.waypoints) > 2
