"""The greedy planner (``mcdpr_ompl.greedy``, ``mcdpr_ompl.greedy_planner``): candidate steps, the
base search of Algorithm 1, the held approach and the relay fallback on warehouse_posts."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mcdpr_ompl import CollisionChecker, GreedyParams, PlanOptions, capacity_margin, load_scene, plan_scene
from mcdpr_ompl.greedy import approach_search, base_search, candidate_steps
from mcdpr_ompl.placement import segment_placement
from mcdpr_ompl.smoothing import turn_then_drive
from oracle import cable_hits, check_plan, oracle_lp_margin

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"

# Bases found by the greedy planner at way-point 5 of warehouse_posts: two of them north of the
# shelving row, their cables threaded between post-a5 and post-a6. Following the platform west
# would sweep those cables through post-a5; the relay must take the bases through the gap first.
WAREHOUSE_WP5 = np.array([[7.45, 2.11, 2.57], [6.31, 3.37, 1.89], [8.15, 2.76, -2.87], [7.53, 1.07, 1.61]])


def _angle_to_line(direction, heading):
    d = (direction - heading + math.pi) % (2 * math.pi) - math.pi
    d = abs(d)
    return min(d, math.pi - d)


def _obstacles(scene) -> np.ndarray:
    return np.array([(o.center[0], o.center[1], o.radius, o.height) for o in scene.obstacles]).reshape(-1, 4)


# ------------------------------------------------------------------------------- candidates
@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5, math.pi])
def test_candidates_respect_differential_drive(yaw):
    pose = np.array([1.0, 2.0, yaw])
    c = candidate_steps(pose, 0.3, turn_in_place=True)
    assert np.allclose(c[0, :2], pose[:2]) and _angle_to_line(c[0, 2], yaw) < 1e-12   # stay first
    moving = 0
    for x, y, th in c[1:]:
        d = math.hypot(x - 1.0, y - 2.0)
        turn = abs((th - yaw + math.pi) % (2 * math.pi) - math.pi)
        assert turn <= math.pi / 4 + 1e-12
        if d > 1e-12:
            moving += 1
            assert d == pytest.approx(0.3)
            # the motion lies along the new heading (forward or reverse): never sideways
            assert _angle_to_line(math.atan2(y - 2.0, x - 1.0), th) < 1e-9
    assert moving == 6                                    # forward, backward, four diagonals
    # no candidate moves perpendicular to the current heading
    for x, y, _ in c[1:]:
        if math.hypot(x - 1.0, y - 2.0) > 0:
            assert _angle_to_line(math.atan2(y - 2.0, x - 1.0), yaw) <= math.pi / 4 + 1e-9


# ------------------------------------------------------------------------------- base search
def test_base_search_increases_mu_and_avoids_obstacles():
    scene = load_scene(SCENES / "paper_fig4.toml")
    checker = CollisionChecker.from_scene(scene)
    start = np.asarray(scene.start)
    target = scene.waypoint_array[1]
    res = base_search(start, target, checker, GreedyParams())
    assert np.all(np.diff(res.mu) > 0)                     # strictly climbing, as Algorithm 1
    assert res.mu[-1] > 0 > res.mu[0]
    assert np.isclose(res.mu[-1], capacity_margin(res.keyframes[-1], target))
    assert (checker.base_violations(res.keyframes) == 0).all()
    sw = checker.swept_violations(res.keyframes[:-1, :, :2], res.keyframes[1:, :, :2])
    assert (sw == 0).all()


def _pick_start():
    """pick_and_carry, segment 0 with its payload, 3 cm clearance: bases placed for the pick."""
    from dataclasses import replace
    from mcdpr_ompl.placement import best_placement
    scene = load_scene(SCENES / "pick_and_carry.toml")
    scene = replace(scene, robot=scene.segment_robots()[0])
    checker = CollisionChecker.from_scene(scene, base_margin=0.03, cable_margin=0.03)
    start, _ = best_placement(checker, scene.waypoint_array[0], np.random.default_rng(0))
    return scene, checker, start


def _turn_then_drive_poses(a, b, spacing=0.05):
    """Independent of the planner: half-turned, turned, then the straight drive at points at most
    ``spacing`` [m] apart (the spacing the planner promises to check)."""
    n_drive = max(1, math.ceil(float(np.hypot(*(b[:, :2] - a[:, :2]).T).max()) / spacing - 1e-9))
    dyaw = (b[:, 2] - a[:, 2] + math.pi) % (2 * math.pi) - math.pi
    out = []
    for f in (0.5, 1.0):
        p = a.copy()
        p[:, 2] = a[:, 2] + f * dyaw
        out.append(p)
    for f in np.linspace(0.0, 1.0, n_drive + 1)[1:]:
        p = b.copy()
        p[:, :2] = a[:, :2] + f * (b[:, :2] - a[:, :2])
        out.append(p)
    return out


@pytest.mark.parametrize("frac,tau", [(0.25, 3.0), (0.5, 2.0)])
def test_base_search_holds_the_platform_above_its_floor_until_the_target_is_above_it(frac, tau):
    # Algorithm 1 planning for a threshold tau: until µ at the target exceeds tau, every placement
    # on the way holds the platform with µ > tau somewhere on its line (anchor, thirds, target);
    # the paper's floor (0) does not (a placement there holds µ > 0 only): the case this is about
    from oracle import oracle_hull_mu
    scene, checker, start = _pick_start()
    p0, p1 = scene.waypoint_array[0], scene.waypoint_array[1]
    q = p0 + frac * (p1 - p0)
    on_line = [p0 + f * (q - p0) for f in (0.0, 1.0 / 3.0, 2.0 / 3.0)] + [q]

    def worst_hold(res, moves=False):
        worst = math.inf
        for k in range(1, len(res.keyframes)):
            if res.mu[k - 1] > tau:
                break                                   # the target holds: µ only grows from here
            poses = (_turn_then_drive_poses(res.keyframes[k - 1], res.keyframes[k]) if moves
                     else [res.keyframes[k]])
            for b in poses:
                worst = min(worst, max(oracle_hull_mu(b, p, scene.robot) for p in on_line))
        return worst

    paper = base_search(start, q, checker, GreedyParams(), cable_targets=(p0,), anchor=p0)
    assert worst_hold(paper) <= tau
    held = base_search(start, q, checker, GreedyParams(), cable_targets=(p0,), anchor=p0, floor=tau)
    assert worst_hold(held) > tau
    assert float(capacity_margin(held.keyframes[-1], q, scene.robot)) > tau      # and it still gets there
    moves = base_search(start, q, checker, GreedyParams(hold_moves=True), cable_targets=(p0,), anchor=p0, floor=tau)
    assert worst_hold(moves, moves=True) > tau


def test_the_last_rung_holds_the_moves_and_solves_the_pick_at_40_percent():
    # pick_and_carry's first segment (with the payload, 3 cm) at 2.5 N (40 % of its bound): every rung
    # fails but the last, whose moves hold the platform too; its path keeps µ > 2.5 N (hull oracle)
    import time
    from dataclasses import replace
    from mcdpr_ompl.pipeline import initial_placement, segment_planner
    from mcdpr_ompl.task import SegmentTask
    from oracle import oracle_hull_mu
    scene = load_scene(SCENES / "pick_and_carry.toml")
    scene = replace(scene, robot=scene.segment_robots()[0])
    opts = replace(PlanOptions(), mu_min=2.5, clearance=0.03)
    planner = segment_planner(scene, opts, CollisionChecker.from_scene(scene))
    start, _ = initial_placement(scene, planner.checker, np.random.default_rng(0))
    wps = scene.waypoint_array
    out = planner.plan(SegmentTask(0, start, wps[0], wps[1], scene, opts, time.perf_counter))
    assert out.solved
    assert out.details["attempt"] == 9                      # the tenth rung, the last
    pick = np.linspace(0, out.bases.shape[0] - 1, 60).astype(int)
    assert min(oracle_hull_mu(out.bases[k], out.platform[k], scene.robot) for k in pick) > 2.5
    assert (planner.checker.violations(out.bases, out.platform) == 0).all()


# --------------------------------------------------------------------------- geodesic fields
def test_geodesic_field_reaches_a_goal_whose_nearest_grid_node_is_blocked():
    # a goal slot hard against an obstacle (a placement squeezed into a gap): the 5 cm node it rounds
    # to lies inside the inflated obstacle; the field must still measure the way to it, not inf
    from mcdpr_ompl.greedy import geodesic_fields
    from mcdpr_ompl.scene import parse_scene
    scene = parse_scene("""
name = "gap"
[floor]
bounds = [0.0, 0.0, 4.0, 4.0]
[[obstacles]]
name = "post"
center = [2.0, 2.0]
radius = 0.31
height = 0.5
[[waypoints]]
position = [1.0, 1.0, 0.8]
[[waypoints]]
position = [3.0, 3.0, 0.8]
""")
    checker = CollisionChecker.from_scene(scene)
    r_min = 0.31 + scene.robot.base_radius
    goal = np.array([2.0 + r_min + 0.004, 2.0])              # free; the 5 cm node nearest to it is not
    assert checker.base_free_xy(goal) and not checker.base_free_xy(np.round(goal / 0.05) * 0.05)
    field = geodesic_fields(checker, goal[None])[0]
    # brute force: along the free straight line from the east the distance is the line's length
    east = np.array([3.5, 2.0])
    line = goal + np.linspace(0.0, 1.0, 200)[:, None] * (east - goal)
    assert checker.base_free_xy(line).all()
    d = float(field(east))
    assert np.isfinite(d) and abs(d - np.linalg.norm(east - goal)) <= 0.06
    # round the obstacle: at least the straight distance, at most half a lap round its inflated disc longer
    west = np.array([2.0 - r_min - 0.2, 2.0])
    dw = float(field(west))
    assert np.linalg.norm(west - goal) <= dw <= np.linalg.norm(west - goal) + math.pi * (r_min + 0.2)


# ------------------------------------------------------------------ relay fallback (warehouse posts)
def test_held_approach_threads_the_bases_through_the_gap_holding_the_platform():
    scene = load_scene(SCENES / "warehouse_posts.toml")
    checker = CollisionChecker.from_scene(scene)
    p0 = scene.waypoint_array[5]
    assert checker.violations(WAREHOUSE_WP5, p0) == 0 and capacity_margin(WAREHOUSE_WP5, p0, scene.robot) > 0
    goal, _ = segment_placement(checker, p0, p0 + np.array([-1.0, -0.1, 0.0]), np.random.default_rng(1),
                                near=WAREHOUSE_WP5)
    assert goal is not None and (goal[:, 1] < 2.4).sum() >= 3    # slots in the south aisle (2 bases start there)
    res = approach_search(WAREHOUSE_WP5, goal, p0, checker, GreedyParams(), anchor=p0, hold=True)
    raw = turn_then_drive(res.keyframes)
    plat = np.broadcast_to(p0, (raw.samples.shape[0], 3))
    assert (oracle_lp_margin(raw.samples, plat, scene.robot) > 0).all()
    assert not cable_hits(raw.samples, plat, _obstacles(scene), scene.robot.exit_height, 400).any()
    end = res.keyframes[-1]
    # the bases went all the way (as close as the 5 cm grid floor allows), the north ones through the gap
    d = np.hypot(end[:, None, 0] - goal[None, :, 0], end[:, None, 1] - goal[None, :, 1]).min(axis=1)
    assert d.max() <= 0.1
    assert (end[:, 1] < 2.4).sum() >= 3


def test_held_approach_keeps_the_floor_it_is_given_all_the_way():
    # the relay of a segment planned for µ > 2 N: the bases drive through the gap holding the platform
    # above 2 N at every sample of the motion (the paper's floor, 0, lets it dip to a few mN there)
    from oracle import oracle_hull_mu
    scene = load_scene(SCENES / "warehouse_posts.toml")
    checker = CollisionChecker.from_scene(scene)
    p0 = scene.waypoint_array[5]
    goal, _ = segment_placement(checker, p0, p0 + np.array([-1.0, -0.1, 0.0]), np.random.default_rng(1),
                                near=WAREHOUSE_WP5)
    tau = 2.0
    assert min(oracle_hull_mu(b, p0, scene.robot) for b in (WAREHOUSE_WP5, goal)) > tau
    lows = []
    for floor in (0.0, tau):
        res = approach_search(WAREHOUSE_WP5, goal, p0, checker, GreedyParams(), anchor=p0, hold=True, floor=floor)
        raw = turn_then_drive(res.keyframes)
        lows.append(min(oracle_hull_mu(b, p0, scene.robot) for b in raw.samples))
        end = res.keyframes[-1]
        assert np.hypot(end[:, None, 0] - goal[None, :, 0], end[:, None, 1] - goal[None, :, 1]).min(axis=1).max() <= 0.1
    assert lows[0] < 0.5 < tau < lows[1]


def test_greedy_plans_warehouse_posts_with_the_relay():
    scene = load_scene(SCENES / "warehouse_posts.toml")
    # the README: solved, 6/6 segments, the relay on the last one (raw first-solution planner: with µ as the
    # objective the relay also serves, on segment 4; tests/test_compare.py solves the default)
    plan = plan_scene(scene, PlanOptions(seed=0, timings=False, margin={"enabled": False}, optimise={"enabled": False},
                                         clearance=0.0))
    assert plan.stats.success and len(plan.segments) == len(scene.waypoints) - 1
    assert check_plan(plan, scene) == []
    s = plan.samples
    assert not cable_hits(s.bases, s.platform, _obstacles(scene), scene.robot.exit_height, 400).any()
    relayed = [seg for seg in plan.segments if seg.details.get("relay_pieces")]
    # the relay serves segment 5 with the numpy µ and segment 4 with the compiled small-batch kernel: the
    # two differ by rounding (1e-14 N), enough to break a tie between two of Algorithm 1's candidates
    assert relayed and relayed[0].index in (4, 5)
    assert all(seg.planner == "greedy" for seg in plan.segments)
    # in the relay the platform only moves while the bases stand still
    a, b = relayed[0].sample_start, relayed[0].sample_stop
    moving_p = np.linalg.norm(np.diff(s.platform[a:b], axis=0), axis=1) > 0
    moving_b = np.abs(np.diff(s.bases[a:b], axis=0)).max(axis=(1, 2)) > 0
    assert moving_p.any() and not (moving_p & moving_b).any()


# ------------------------------------------------------------------ the climb's approach fallback
@pytest.mark.parametrize("goals, reached", [(3, 1), (3, None), (1, None)])
def test_the_approach_fallback_tries_goals_from_their_own_draws_until_one_climbs(monkeypatch, goals, reached):
    """Where the climb stalls, the bases head for a goal placement (the best of a seeded draw) and
    climb again; where that climb stalls too, the next goal comes from another draw, up to
    APPROACH_GOALS. Stand-ins for the searches record the goals; the climb from goal ``reached``
    (None: from none) succeeds."""
    import time
    from dataclasses import replace
    import mcdpr_ompl.greedy_planner as gpl
    from mcdpr_ompl.evaluator import ValidityEvaluator
    from mcdpr_ompl.greedy import BaseSearchResult
    from mcdpr_ompl.placement import best_placement
    from mcdpr_ompl.task import SegmentTask

    class Reached(Exception):
        pass

    scene = load_scene(SCENES / "open_floor.toml")
    checker = CollisionChecker.from_scene(scene)
    wps = scene.waypoint_array
    drawn, approached = [], []

    def draw(checker, q, rng, **kw):
        goal, mu = best_placement(checker, q, rng, **kw)
        drawn.append(goal)
        return goal, mu

    def approach(start, goal, q, *a, **kw):
        approached.append(goal)
        return BaseSearchResult(np.array([start, goal]), np.zeros(2), np.zeros((2, 4)))

    def climb(start, q, *a, **kw):
        for k, g in enumerate(drawn):
            if np.array_equal(start, g) and k == reached:
                raise Reached(k)
        return BaseSearchResult(np.array([start]), np.array([-1.0]), np.zeros((1, 4)))    # stalled

    monkeypatch.setattr(gpl, "best_placement", draw)
    monkeypatch.setattr(gpl, "approach_search", approach)
    monkeypatch.setattr(gpl, "base_search", climb)
    monkeypatch.setattr(gpl, "APPROACH_GOALS", goals)
    opts = replace(PlanOptions(seed=4), clearance=0.0)
    start = np.array([[0.5, 0.5, 0.0], [2.5, 0.5, 0.0], [2.5, 2.5, 0.0], [0.5, 2.5, 0.0]])
    task = SegmentTask(0, start, wps[0], wps[1], scene, opts, time.perf_counter)
    gp = GreedyParams(sub_length=0.0)
    if reached is None:
        out = gpl._climb(task, ValidityEvaluator(checker, 0.0), gp)
        assert not out.solved and "µ stayed at" in out.message
        assert len(drawn) == goals                           # every goal tried, then the failure
    else:
        with pytest.raises(Reached):
            gpl._climb(task, ValidityEvaluator(checker, 0.0), gp)
        assert len(drawn) == reached + 1                     # no goal drawn after the one that climbs
    assert [a is g for a, g in zip(approached, drawn)] == [True] * len(drawn)
    # each draw its own: different goals, and the same ones again from the same seed
    assert all(not np.array_equal(drawn[a], drawn[b]) for a in range(len(drawn)) for b in range(a))
    first = best_placement(checker, wps[1], np.random.default_rng(4), n=3000, refine=False)[0]
    assert np.array_equal(drawn[0], first)


# ------------------------------------------------------------------ the routed attempt
FIXTURES = Path(__file__).parent / "fixtures"


def _post_scene_task(last_resort=True, lift_to=()):
    import time
    from dataclasses import replace
    from mcdpr_ompl.pipeline import initial_placement, segment_planner
    from mcdpr_ompl.task import SegmentTask
    scene = load_scene(FIXTURES / "post_on_the_line.toml")
    opts = replace(PlanOptions(), clearance=0.03)
    planner = segment_planner(scene, opts, CollisionChecker.from_scene(scene))
    start, _ = initial_placement(scene, planner.checker, np.random.default_rng(0))
    wps = scene.waypoint_array
    return scene, planner, SegmentTask(0, start, wps[0], wps[1], scene, opts, time.perf_counter,
                                       last_resort=last_resort, lift_to=lift_to)


def test_route_vias_lie_on_the_clearance_route_round_the_post(monkeypatch):
    from mcdpr_ompl.greedy_planner import ROUTE_SPACING, route_vias
    from mcdpr_ompl.waypoints import clearance_route
    scene = load_scene(FIXTURES / "post_on_the_line.toml")
    checker = CollisionChecker.from_scene(scene)
    wps = scene.waypoint_array
    vias, mu = route_vias(scene, wps[0], wps[1], checker, np.random.default_rng(0))
    route = clearance_route(scene, wps[0], wps[1])
    length = float(np.linalg.norm(np.diff(route, axis=0), axis=1).sum())
    assert vias.shape == (math.ceil(length / ROUTE_SPACING) - 1, 3)
    # on the route (within half a grid cell), at the way-points' height, clear of the post, and held
    gaps = np.linalg.norm(vias[:, None, :2] - route[None], axis=2).min(axis=1)
    assert (gaps < 0.05 + 1e-9).all()
    assert np.allclose(vias[:, 2], 0.8)
    post = scene.obstacles[0]
    assert (np.hypot(vias[:, 0] - post.center[0], vias[:, 1] - post.center[1]) > post.radius + 0.3).all()
    assert (mu > 0).all()
    # no via points where the route keeps within ROUTE_DEVIATION of the straight line (unless asked)
    from mcdpr_ompl import greedy_planner
    bent = np.array([wps[0, :2], [2.5, 2.0 + 0.9 * greedy_planner.ROUTE_DEVIATION], wps[1, :2]])
    monkeypatch.setattr(greedy_planner, "clearance_route", lambda *a, **k: bent)
    assert route_vias(scene, wps[0], wps[1], checker, np.random.default_rng(0)) == (None, None)
    vias, _ = route_vias(scene, wps[0], wps[1], checker, np.random.default_rng(0), always=True)
    assert vias.shape == (2, 3)                                  # 2.4 m of route: two via points
    bent[1, 1] = 2.0 + 1.1 * greedy_planner.ROUTE_DEVIATION
    assert route_vias(scene, wps[0], wps[1], checker, np.random.default_rng(0))[0].shape == (2, 3)


def test_a_post_on_the_line_is_passed_by_the_routed_attempt():
    """The straight line between the two way-points crosses a post taller than the cable exits: no
    greedy attempt along it can pass (with ``route`` off the plan fails); the routed attempt goes
    round it, and the plan passes the oracle (which also checks the cables against the post)."""
    from mcdpr_ompl import PlanningFailed
    scene = load_scene(FIXTURES / "post_on_the_line.toml")
    plan = plan_scene(scene, PlanOptions.from_scene(scene, seed=0, timings=False))
    assert check_plan(plan, scene) == []
    routed = plan.segments[0].details["routed"]
    assert len(routed["via_points"]) >= 1 and len(routed["leg_attempts"]) == len(routed["via_points"]) + 1
    s = plan.samples
    assert not cable_hits(s.bases, s.platform, _obstacles(scene), scene.robot.exit_height, 400).any()
    post = scene.obstacles[0]
    assert np.hypot(s.platform[:, 0] - post.center[0], s.platform[:, 1] - post.center[1]).min() > post.radius
    # the margin is the objective there too: the routed tries were made at raised thresholds
    assert plan.stats.mu_min > 0.4 * plan.stats.mu_bound
    # the legs joined without repeating a row, and the merged search history keeps the format's counts
    # (K + 1 values of µ and K steps of candidates for K iterations) through the plan file
    from mcdpr_ompl.plan import Plan
    a, b = plan.segments[0].sample_start, plan.segments[0].sample_stop
    same = (np.abs(np.diff(s.bases[a:b], axis=0)).max(axis=(1, 2)) == 0) & \
           (np.abs(np.diff(s.platform[a:b], axis=0)).max(axis=1) == 0)
    assert not same.any()
    back = Plan.from_dict(plan.to_dict()).segments[0]
    assert back.history.mu.shape[0] == back.iterations + 1 == plan.segments[0].iterations + 1
    assert len(back.history.candidates) == back.iterations
    with pytest.raises(PlanningFailed):
        plan_scene(scene, PlanOptions.from_scene(scene, seed=0, timings=False, greedy={"route": False},
                                                 margin={"enabled": False}))


def test_the_routed_attempt_is_the_last_resort_and_aims_at_the_failed_thresholds(monkeypatch):
    """Where the straight line is not blocked by a tall obstacle, the routed attempt comes only on
    the try at the run's floor (``last_resort``), after the straight attempts failed; it is tried at
    the raised thresholds of ``lift_to`` first: its path keeps µ above the highest one it reaches
    (hull oracle). Here the line's blocking is hidden from the planner, so the straight attempts run
    (and fail: the platform would pass through the post). Whether the greedy search keeps 4.0 N or
    only 2.7 N round the post depends on the machine (the same code reached 4.0 N on one machine and
    2.7 N on another): either way the higher threshold is tried first and the path keeps the one it
    records."""
    from mcdpr_ompl import greedy_planner
    from oracle import oracle_hull_mu
    monkeypatch.setattr(greedy_planner, "line_blockers", lambda *a: ())
    scene, planner, task = _post_scene_task(last_resort=False)
    assert not planner.plan(task).solved
    from dataclasses import replace
    taus, legs = [], planner._legs

    def spy(task, vias, tau, t0):
        taus.append(tau)
        return legs(task, vias, tau, t0)
    monkeypatch.setattr(planner, "_legs", spy)
    out = planner.plan(replace(task, last_resort=True, lift_to=(4.0, 2.7)))
    floor = out.details["routed"]["mu_floor"] if out.solved else None
    assert floor in (4.0, 2.7) and taus[0] == 4.0 and taus[-1] == floor        # highest first, then down
    pick = np.linspace(0, out.bases.shape[0] - 1, 60).astype(int)
    assert min(oracle_hull_mu(out.bases[k], out.platform[k], scene.robot) for k in pick) > floor
    assert (planner.checker.violations(out.bases, out.platform) == 0).all()
    assert np.allclose(out.platform[-1], task.p_to) and np.allclose(out.bases[0], task.start_bases)


def test_a_failed_leg_of_the_routed_attempt_names_its_via_point():
    """A leg that ends at a via point reports it as the via point (the segment's way-point is the
    end of the last leg only). The via point here, in a corner of the floor, holds no platform."""
    scene, planner, task = _post_scene_task()
    out = planner._legs(task, np.array([[0.1, 0.1, 0.8], [2.5, 3.0, 0.8]]), 0.0, task.clock())
    assert not out.solved
    leg = out.message.split(" failed: ", 1)
    assert "leg 1 of 3" in leg[0] and "at via point 1 " in leg[1] and "way-point" not in leg[1]


def test_the_pipeline_asks_for_the_last_resort_only_at_its_floor_and_records_the_routed_threshold(
        monkeypatch, intercept_segment_plans):
    """``last_resort`` is true only on the try at the run's floor (on greedy's rung of ``auto``
    too: its routed attempt comes before the sampling rungs). On the post scene with the line's blocking hidden
    (so the straight attempts run first), stand-ins fail the raised tries: the floor's try routes
    the segment at the highest raised threshold it can keep, and the record says so (``mu_floor``)."""
    from mcdpr_ompl import greedy_planner
    from mcdpr_ompl.task import SegmentPlan
    monkeypatch.setattr(greedy_planner, "line_blockers", lambda *a: ())
    seen = []

    def hook(task):
        seen.append((task.options.planner, task.options.mu_min, task.last_resort))
        if task.options.planner == "greedy" and task.options.mu_min > 0:
            return SegmentPlan.failed("stand-in", "stand-in")
        return None

    intercept_segment_plans(hook)
    scene = load_scene(FIXTURES / "post_on_the_line.toml")
    plan = plan_scene(scene, PlanOptions.from_scene(scene, seed=0, timings=False))
    assert [lr for _, tau, lr in seen] == [tau == 0.0 for _, tau, _ in seen] and seen[-1] == ("greedy", 0.0, True)
    rec = plan.segments[0].details
    assert rec["routed"]["mu_floor"] > 0 and rec["mu_floor"] == rec["routed"]["mu_floor"]
    assert plan.stats.mu_min > rec["mu_floor"]
    seen.clear()
    free = load_scene(SCENES / "open_floor.toml")
    plan_scene(free, PlanOptions.from_scene(free, planner="auto", seed=1, timings=False))
    assert any(p == "greedy" and tau == 0.0 for p, tau, _ in seen)
    assert all(lr == (tau == 0.0) for p, tau, lr in seen if p == "greedy")
