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


# ------------------------------------------------------------------ parts of the floor closed off
def _grid_parts(scene, resolution=0.01):
    """Brute force, independent of the code under test: base-centre room on a grid (inside the floor
    inset by the base radius, at least radius + base radius from every obstacle centre), labelled
    8-connected -> (xs, ys, labels)."""
    from scipy.ndimage import label
    r = scene.robot.base_radius
    xmin, ymin, xmax, ymax = scene.bounds
    xs = np.arange(xmin + r, xmax - r + 1e-9, resolution)
    ys = np.arange(ymin + r, ymax - r + 1e-9, resolution)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    free = np.ones(gx.shape, dtype=bool)
    for o in scene.obstacles:
        free &= np.hypot(gx - o.center[0], gy - o.center[1]) >= o.radius + r
    labels, _ = label(free, structure=np.ones((3, 3)))
    return xs, ys, labels


def _label_at(grid, xy):
    xs, ys, labels = grid
    i = np.clip(np.round((xy[..., 0] - xs[0]) / (xs[1] - xs[0])).astype(int), 0, xs.size - 1)
    j = np.clip(np.round((xy[..., 1] - ys[0]) / (ys[1] - ys[0])).astype(int), 0, ys.size - 1)
    return labels[i, j]


# the start placement the planner finds for the fixture with seed 1
POCKET_START = np.array([[1.367, 1.189, -2.601], [1.719, 2.189, -0.796], [0.74, 2.48, -1.262], [0.527, 1.68, 1.764]])


def test_base_reach_matches_a_brute_force_labelling_of_the_floor():
    from pathlib import Path

    from mcdpr_ompl.scene import load_scene
    from mcdpr_ompl.waypoints import base_reach
    scene = load_scene(Path(__file__).parent / "fixtures" / "pocket_waypoint.toml")
    start = POCKET_START
    grid = _grid_parts(scene)
    held = set(_label_at(grid, start[:, :2]).tolist())
    assert 0 not in held and len(held) == 1
    pockets = set(np.unique(grid[2]).tolist()) - held - {0}
    assert pockets                                        # the corner behind table-1
    allowed, closed = base_reach(scene, start)
    assert len(closed) == len(pockets)
    # every grid node well inside the room (1.5 cm from every boundary), checked both ways
    xs, ys, _ = grid
    pts = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    r = scene.robot.base_radius
    xmin, ymin, xmax, ymax = scene.bounds
    gap = np.min([pts[:, 0] - xmin - r, xmax - r - pts[:, 0], pts[:, 1] - ymin - r, ymax - r - pts[:, 1]], axis=0)
    for o in scene.obstacles:
        gap = np.minimum(gap, np.hypot(pts[:, 0] - o.center[0], pts[:, 1] - o.center[1]) - o.radius - r)
    pts = pts[gap > 0.015]
    lab = _label_at(grid, pts)
    assert np.array_equal(allowed(pts), np.isin(lab, list(held)))
    assert (~allowed(pts)).sum() > 0                      # some of them lie in the pocket
    # nothing closed off: None (every part holds a base, or there is one part)
    pocket_pt = pts[np.isin(lab, list(pockets))][0]
    assert base_reach(scene, np.vstack([start[:3, :2], pocket_pt])) is None
    whole = parse_scene(SCENE)
    assert base_reach(whole, np.array([[0.5, 0.5], [5.5, 0.5], [5.5, 3.5], [0.5, 3.5]])) is None


def test_a_waypoint_held_only_from_a_closed_off_pocket_fails_before_any_planning(intercept_segment_plans):
    """The placement search at way-point 1 finds placements with µ > 0, every one with a base in the
    corner pocket behind table-1 (brute-force labelling); the bases start in the rest of the floor,
    so no plan can reach them: the run fails at once, naming the way-point, and no planner runs."""
    from pathlib import Path

    from mcdpr_ompl import CollisionChecker, PlanningFailed, PlanOptions, plan_scene
    from mcdpr_ompl.placement import pooled_placements
    from mcdpr_ompl.scene import load_scene
    scene = load_scene(Path(__file__).parent / "fixtures" / "pocket_waypoint.toml")
    checker = CollisionChecker.from_scene(scene)
    grid = _grid_parts(scene)
    held = set(_label_at(grid, POCKET_START[:, :2]).tolist())
    found, mu = pooled_placements(checker, scene.waypoint_array[1], np.random.default_rng(0), mu_min=0.0)
    assert found.shape[0] > 100 and mu[0] > 1.0
    outside = ~np.isin(_label_at(grid, found[..., :2]), list(held))
    assert outside.any(axis=1).all()                      # each needs a base in the pocket
    seen = []
    intercept_segment_plans(lambda task: seen.append(task.index))
    with pytest.raises(PlanningFailed) as err:
        plan_scene(scene, PlanOptions.from_scene(scene, seed=1, timings=False))
    assert err.value.reason == "way-point unreachable from the start" and err.value.segment == 0
    assert "way-point 1 [2.652, 0.835, 0.638] is unreachable from the start placement" in str(err.value)
    assert seen == []
    from mcdpr_ompl.pipeline import initial_placement
    start, _ = initial_placement(scene, CollisionChecker.from_scene(scene, base_margin=0.03, cable_margin=0.03),
                                 np.random.default_rng(1))
    assert np.allclose(start, POCKET_START, atol=1e-3)    # the start the brute force above labelled


def test_a_scene_with_a_pocket_but_reachable_waypoints_goes_on_to_plan(intercept_segment_plans):
    """No false rejection: without way-point 1 the fixture still has its pocket (the check runs), and
    its other way-points hold with every base outside it, so the run reaches the segment planner."""
    from dataclasses import replace
    from pathlib import Path

    from mcdpr_ompl import PlanningFailed, PlanOptions, plan_scene
    from mcdpr_ompl.scene import load_scene
    from mcdpr_ompl.task import SegmentPlan
    from mcdpr_ompl.waypoints import base_reach
    scene = load_scene(Path(__file__).parent / "fixtures" / "pocket_waypoint.toml")
    scene = replace(scene, waypoints=(scene.waypoints[0], scene.waypoints[2]))
    assert base_reach(scene, POCKET_START) is not None
    seen = []

    def hook(task):
        seen.append(task.index)
        return SegmentPlan.failed("stand-in", "stand-in")

    intercept_segment_plans(hook)
    with pytest.raises(PlanningFailed) as err:
        plan_scene(scene, PlanOptions.from_scene(scene, seed=1, timings=False))
    assert err.value.reason == "stand-in" and seen and set(seen) == {0}


def test_placement_searches_keep_every_base_where_allowed():
    from pathlib import Path

    from mcdpr_ompl import CollisionChecker
    from mcdpr_ompl.placement import best_placement, pooled_placements, search_placement
    from mcdpr_ompl.scene import load_scene
    scene = load_scene(Path(__file__).parent / "fixtures" / "pocket_waypoint.toml")
    checker = CollisionChecker.from_scene(scene)
    p = scene.waypoint_array[2]
    half = p[0]                                          # only bases west of the platform's x + 0.3 m

    def allowed(xy):
        return np.asarray(xy)[..., 0] < half + 0.3
    free, _ = best_placement(checker, p, np.random.default_rng(2))
    assert free is not None and not allowed(free[:, :2]).all()      # the search alone goes east too
    for bases in (best_placement(checker, p, np.random.default_rng(2), allowed=allowed)[0],
                  search_placement(checker, p, np.random.default_rng(2), allowed=allowed)[0]):
        assert bases is not None and allowed(bases[:, :2]).all() and checker.violations(bases, p) == 0
    pool, mu = pooled_placements(checker, p, np.random.default_rng(2), allowed=allowed)
    assert pool.shape[0] > 0 and allowed(pool[..., :2]).all()
