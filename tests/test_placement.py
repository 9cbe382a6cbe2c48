"""Base placements (``mcdpr_ompl.placement``): placements that hold a whole line, slot matching,
headings aimed so that a wheel contact points at the platform."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from mcdpr_ompl import CollisionChecker, load_scene
from mcdpr_ompl.placement import (CLEAR_REACH, aim_headings, clear_placement, match_slots, random_placements,
                                  segment_placement, valid_placements)
from oracle import cable_hits, oracle_hull_mu, oracle_lp_margin

SCENES = Path(__file__).resolve().parents[1] / "scenes"

# Bases found by the greedy planner at way-point 5 of warehouse_posts (see test_greedy.py).
WAREHOUSE_WP5 = np.array([[7.45, 2.11, 2.57], [6.31, 3.37, 1.89], [8.15, 2.76, -2.87], [7.53, 1.07, 1.61]])


def test_segment_placement_holds_the_whole_line_and_prefers_nearby_bases():
    scene = load_scene(SCENES / "warehouse_posts.toml")
    checker = CollisionChecker.from_scene(scene)
    obstacles = np.array([(o.center[0], o.center[1], o.radius, o.height) for o in scene.obstacles])
    p0, p1 = scene.waypoint_array[5], scene.waypoint_array[5] + np.array([-0.5, -0.05, -0.02])
    best, mu_best = segment_placement(checker, p0, p1, np.random.default_rng(3))
    near, mu_near = segment_placement(checker, p0, p1, np.random.default_rng(3), near=WAREHOUSE_WP5)
    line = p0 + np.linspace(0.0, 1.0, 6)[:, None] * (p1 - p0)       # the 0.1 m points the search checks
    for g, m in ((best, mu_best), (near, mu_near)):
        assert g is not None and m > 0
        bb = np.broadcast_to(g, (line.shape[0], 4, 3))
        assert (oracle_lp_margin(bb, line, scene.robot) > 0).all()
        assert not cable_hits(bb, line, obstacles, scene.robot.exit_height, 400).any()
        assert (checker.base_violations(bb) == 0).all()
    assert mu_near >= 0.5 * mu_best - 1e-12

    def moved(g):     # bases matched to slots in the best order
        return min(sum(np.hypot(*(g[p[j], :2] - WAREHOUSE_WP5[j, :2])) for j in range(4))
                   for p in itertools.permutations(range(4)))
    assert moved(near) <= moved(best) + 1e-12


def test_segment_placement_near_bases_keeps_above_a_threshold_the_caller_needs():
    # the nearest placement of the half-best set may lie below the caller's threshold; with above=
    # it is the nearest of those above it (and the best one when none is)
    scene = load_scene(SCENES / "warehouse_posts.toml")
    checker = CollisionChecker.from_scene(scene)
    p0, p1 = scene.waypoint_array[5], scene.waypoint_array[5] + np.array([-0.5, -0.05, -0.02])
    _, mu_best = segment_placement(checker, p0, p1, np.random.default_rng(3))
    _, mu_near = segment_placement(checker, p0, p1, np.random.default_rng(3), near=WAREHOUSE_WP5)
    assert mu_near < 0.9 * mu_best                       # the case the threshold is for
    above = 0.5 * (mu_near + mu_best)
    g, m = segment_placement(checker, p0, p1, np.random.default_rng(3), near=WAREHOUSE_WP5, above=above)
    k = math.ceil(np.linalg.norm(p1 - p0) / 0.1) + 1                  # the points the search checks
    line = p0 + np.linspace(0.0, 1.0, k)[:, None] * (p1 - p0)
    bb = np.broadcast_to(g, (line.shape[0], 4, 3))
    assert m > above
    assert min(oracle_hull_mu(b, q, scene.robot) for b, q in zip(bb, line)) == pytest.approx(m, abs=1e-6)
    # out of reach: the best placement
    g2, m2 = segment_placement(checker, p0, p1, np.random.default_rng(3), near=WAREHOUSE_WP5, above=mu_best + 1.0)
    assert m2 == pytest.approx(mu_best, abs=1e-12)


def test_match_slots_finds_the_least_displacement_order():
    rng = np.random.default_rng(11)
    bases = rng.uniform(0, 5, (4, 3))
    cand = rng.uniform(0, 5, (30, 4, 3))
    got, moved = match_slots(cand, bases)
    for c, g, m in zip(cand, got, moved):
        costs = {}
        for order in itertools.permutations(range(4)):
            costs[order] = sum(math.dist(c[order[j], :2], bases[j, :2]) for j in range(4))
        assert m == pytest.approx(min(costs.values()), abs=1e-12)
        # the same four slots, reordered
        assert sorted(map(tuple, g.tolist())) == sorted(map(tuple, c.tolist()))
        assert sum(math.dist(g[j, :2], bases[j, :2]) for j in range(4)) == pytest.approx(m, abs=1e-12)


def test_aimed_headings_point_a_wheel_contact_at_the_platform():
    robot = load_scene(SCENES / "custom_robot.toml").robot
    rng = np.random.default_rng(5)
    p = np.array([3.0, 2.0, 1.2])
    cand = random_placements(rng, p, 50)
    aimed = aim_headings(cand, p, robot, rng, jitter=0.0)
    assert np.array_equal(aimed[..., :2], cand[..., :2])
    contacts = np.array(robot.wheel_contacts)
    for pose in aimed.reshape(-1, 3):
        c, s = math.cos(pose[2]), math.sin(pose[2])
        world = contacts @ np.array([[c, s], [-s, c]])          # rotate each contact by the heading
        to_p = math.atan2(p[1] - pose[1], p[0] - pose[0])
        ang = np.arctan2(world[:, 1], world[:, 0])
        assert np.abs((ang - to_p + math.pi) % (2 * math.pi) - math.pi).min() < 1e-9


def test_aimed_headings_find_more_valid_placements_for_a_high_platform():
    # custom robot (rectangular footprint, heavy bases), platform 0.25 m under the cable exits
    scene = load_scene(SCENES / "custom_robot.toml")
    checker = CollisionChecker.from_scene(scene)
    p = scene.waypoint_array[2]
    plain, _ = valid_placements(checker, p, np.random.default_rng(0), n=6000)
    aimed, mu = valid_placements(checker, p, np.random.default_rng(0), n=6000, aim=True)
    assert aimed.shape[0] >= 3 * max(plain.shape[0], 1)
    assert (mu > 0).all() and (checker.violations(aimed, np.broadcast_to(p, (aimed.shape[0], 3))) == 0).all()
    assert (oracle_lp_margin(aimed[:20], np.broadcast_to(p, (min(20, aimed.shape[0]), 3)), scene.robot) > 0).all()


def test_the_pooled_search_finds_a_placement_where_random_placements_find_none():
    """cluttered_pick: way-point 0 over a table near the floor edge. 4,000 random placements have no
    collision-free one; the pooled search (bases free one by one, then combined) finds a valid one,
    so the reachability check accepts the way-point that the greedy planner reaches."""
    from mcdpr_ompl import PlanOptions, plan_scene
    from mcdpr_ompl.placement import best_placement, pooled_placement, waypoint_margins
    from oracle import check_plan
    scene = load_scene(Path(__file__).parent / "fixtures" / "cluttered_pick.toml")
    checker = CollisionChecker.from_scene(scene)
    p = np.asarray(scene.waypoints[0].position)
    assert best_placement(checker, p, np.random.default_rng(0), n=4000)[0] is None
    bases, mu = pooled_placement(checker, p, np.random.default_rng(0))
    assert bases is not None and mu > 0
    assert checker.violations(bases, p) == 0
    assert not cable_hits(bases[None], p[None], [(*o.center, o.radius, o.height) for o in scene.obstacles],
                          scene.robot.exit_height, 400).any()
    assert oracle_lp_margin(bases[None], p[None], scene.robot)[0] > 0          # µ > 0 by the LP
    assert (waypoint_margins(scene) > 0).all()
    # with seed 0 the plain search of the initial placement finds none either: the pooled one starts the plan
    rng = np.random.default_rng(0)
    assert best_placement(checker, p, rng)[0] is None
    plan = plan_scene(scene, PlanOptions(seed=0, margin={"enabled": False}, optimise={"enabled": False}))
    assert check_plan(plan, scene) == []


def test_pooled_placements_are_all_valid_best_first_and_give_the_pooled_placement():
    """Every combination the pooled search returns holds the platform (LP oracle, brute-force cable
    check), they come best first, and pooled_placement starts its refinement from the first."""
    from mcdpr_ompl.placement import best_placement, pooled_placement, pooled_placements
    from mcdpr_ompl.statics import capacity_margin
    scene = load_scene(Path(__file__).parent / "fixtures" / "cluttered_pick.toml")
    checker = CollisionChecker.from_scene(scene)
    p = np.asarray(scene.waypoints[0].position)
    cand, mu = pooled_placements(checker, p, np.random.default_rng(0), mu_min=0.0)
    assert cand.shape[0] >= 1 and cand.shape[1:] == (4, 3) and mu.shape == (cand.shape[0],)
    assert (np.diff(mu) <= 0).all() and (mu > 0).all()
    pp = np.broadcast_to(p, (cand.shape[0], 3))
    np.testing.assert_allclose(mu, capacity_margin(cand, pp, scene.robot))
    k = min(20, cand.shape[0])
    assert (oracle_lp_margin(cand[:k], pp[:k], scene.robot) > 0).all()
    assert not cable_hits(cand[:k], pp[:k], [(*o.center, o.radius, o.height) for o in scene.obstacles],
                          scene.robot.exit_height, 400).any()
    # a floor: none below it
    _, mu_hi = pooled_placements(checker, p, np.random.default_rng(0), mu_min=float(mu[0]) / 2)
    assert (mu_hi > mu[0] / 2).all() and mu_hi.size <= mu.size
    best, best_mu = pooled_placement(checker, p, np.random.default_rng(0))
    assert best_mu >= mu[0] - 1e-12
    assert best_placement(checker, p, np.random.default_rng(0), n=4000)[0] is None   # why the fallback exists


def test_a_thin_set_of_placements_is_not_declared_unreachable_on_one_unlucky_draw():
    """thin_placements (random scene 130): the pick beside a table by the wall has few valid base
    placements. The plain search and one pooled draw (the search before the wider draws) missed them
    on 4 of the seeds 0-9, and the pre-check failed the scene as unreachable; with the wider draws
    that follow a miss the search finds them on every seed, each one valid by the LP oracle and the
    brute-force cable check, and the plan runs."""
    from mcdpr_ompl import PlanOptions, plan_scene
    from mcdpr_ompl.placement import best_placement, pooled_placement, waypoint_placements
    from oracle import check_plan
    scene = load_scene(Path(__file__).parent / "fixtures" / "thin_placements.toml")
    checker = CollisionChecker.from_scene(scene)
    p = np.asarray(scene.waypoints[0].position)
    rows = [(*o.center, o.radius, o.height) for o in scene.obstacles]
    missed = 0
    for seed in range(10):
        rng = np.random.default_rng(seed)              # the search without the wider draws
        mu_one = max(best_placement(checker, p, rng, refine=True)[1], pooled_placement(checker, p, rng)[1])
        missed += mu_one <= 0
        bases, mu = waypoint_placements(scene, seed=seed)[0]
        assert mu > 0, f"seed {seed}: way-point 0 declared unreachable"
        assert mu >= mu_one
        assert checker.violations(bases, p) == 0
        assert not cable_hits(bases[None], p[None], rows, scene.robot.exit_height, 400).any()
        assert oracle_lp_margin(bases[None], p[None], scene.robot)[0] > 0
    assert missed >= 2                  # why the wider draws exist
    plan = plan_scene(scene, PlanOptions(seed=1))
    assert check_plan(plan, scene) == []


def test_large_bases_get_a_search_ring_that_fits_them():
    """big_bases (1 m bases): the ring of 0.45-2.2 m with an inner radius of 1.5 base radii found no
    placement at either way-point; scaled to the bases, the search finds valid ones (LP oracle, brute
    force cables), and the scene plans. Bases too large for the floor (3 m on 5 m) give no placement,
    not an error."""
    from dataclasses import replace

    from mcdpr_ompl import PlanOptions, plan_scene
    from mcdpr_ompl.placement import search_placement, waypoint_placements
    from oracle import check_plan
    scene = load_scene(Path(__file__).parent / "fixtures" / "big_bases.toml")
    checker = CollisionChecker.from_scene(scene)
    for k, (bases, mu) in enumerate(waypoint_placements(scene)):
        p = scene.waypoint_array[k]
        assert mu > 0 and checker.violations(bases, p) == 0
        assert oracle_lp_margin(bases[None], p[None], scene.robot)[0] > 0
        # every footprint clear of the platform's vertical
        assert (np.hypot(*(bases[:, :2] - p[:2]).T) > scene.robot.base_radius).all()
    plan = plan_scene(scene, PlanOptions(seed=1))
    assert check_plan(plan, scene) == []
    huge = replace(scene, robot=replace(scene.robot, base_radius=3.0))
    hc = CollisionChecker.from_scene(huge)
    bases, mu, _ = search_placement(hc, huge.waypoint_array[0], np.random.default_rng(0))
    assert bases is None and mu == -math.inf


def test_the_lifts_new_end_placements_come_from_the_pooled_search_where_random_ones_find_none():
    """Where the lift plans the plan's last stretch again with a new end placement (random scene 401's
    place on a table by the wall: four random bases are rarely free at once there), the placements
    come from the pooled search: every one valid at the lift's threshold (brute-force cable check, LP
    oracle), where the random search finds none. Before, the lift's pool was empty there and its
    sampling plan kept 0.11 N at that place (2 % of the scene's bound). An inner segment's end (the
    next one's start) keeps the random search alone."""
    from mcdpr_ompl.evaluator import ValidityEvaluator
    from mcdpr_ompl.placement import pooled_placements
    from mcdpr_ompl.random_scene import generate
    from mcdpr_ompl.scene import parse_scene
    from mcdpr_ompl.sampling.planner import _end_placements
    from mcdpr_ompl.statics import capacity_margin
    scene = parse_scene(generate(401, 4, 3))
    checker = CollisionChecker.from_scene(scene)
    p = scene.waypoint_array[2]
    _, pooled_mu = pooled_placements(checker, p, np.random.default_rng(0), mu_min=0.0)
    tau = 0.5 * float(pooled_mu[0])
    at_tau = ValidityEvaluator(checker, tau)
    assert valid_placements(checker, p, np.random.default_rng(1), n=2000, mu_min=tau, aim=True)[0].shape[0] == 0
    near = np.array([[p[0] + 1.0, p[1], 0.0], [p[0], p[1] + 1.0, 0.0],
                     [p[0] - 1.0, p[1], 0.0], [p[0], p[1] - 1.0, 0.0]])
    assert _end_placements(at_tau, p, near, np.random.default_rng(1), 20).shape[0] == 0    # an inner segment's
    found = _end_placements(at_tau, p, near, np.random.default_rng(1), 20, pooled=True)       # the plan's last
    assert found.shape[0] >= 1 and found.shape[1:] == (4, 3)
    pp = np.broadcast_to(p, (found.shape[0], 3))
    assert (checker.violations(found, pp) == 0).all()
    assert (capacity_margin(found, pp, scene.robot) > tau).all()
    assert (oracle_lp_margin(found, pp, scene.robot) > 0).all()
    assert not cable_hits(found, pp, [(*o.center, o.radius, o.height) for o in scene.obstacles],
                          scene.robot.exit_height, 400).any()


def test_clear_placement_moves_the_bases_a_little_to_a_placement_that_keeps_the_larger_clearance():
    """A placement with a base 1 cm from a post (valid without a clearance, not with 3 cm): the
    placement found keeps 3 cm by brute force (base circles, 2,000 points on each cable), moves each
    base by at most the widest ring and keeps every heading, and its µ (the oracle's hull of the
    wrench set; the LP's tension margin positive) is the one returned, above the floor asked for; None
    where the floor asked for is above what any nearby placement holds."""
    from mcdpr_ompl import Robot
    from mcdpr_ompl.scene import parse_scene
    scene = parse_scene('name = "t"\n[floor]\nbounds = [0.0, 0.0, 4.0, 4.0]\n[[obstacles]]\nname = "post"\n'
                        'center = [0.8, 0.8]\nradius = 0.1\nheight = 2.0\n[[waypoints]]\n'
                        'position = [2.0, 2.0, 0.8]\n[[waypoints]]\nposition = [2.4, 2.4, 0.8]\n')
    robot = Robot()
    p = np.array([2.0, 2.0, 0.8])
    bases = np.array([[1.16, 0.8, 0.9], [3.0, 1.0, 0.67], [3.0, 3.0, 0.9], [1.0, 3.0, 0.9]])
    assert CollisionChecker.from_scene(scene).violations(bases, p) == 0
    wide = CollisionChecker.from_scene(scene, base_margin=0.03, cable_margin=0.03)
    assert wide.violations(bases, p) != 0
    mu0 = float(oracle_hull_mu(bases, p, robot))
    new, mu = clear_placement(wide, p, bases, np.random.default_rng(0), above=0.9 * mu0)
    assert new is not None
    gap = np.hypot(new[:, 0] - 0.8, new[:, 1] - 0.8) - 0.1 - robot.base_radius
    assert gap.min() >= 0.03 - 1e-9
    pairs = [(j, k) for j in range(4) for k in range(j + 1, 4)]
    assert min(np.hypot(*(new[j, :2] - new[k, :2])) - 2 * robot.base_radius for j, k in pairs) >= 0.03
    s = np.linspace(0.0, 1.0, 2000)[:, None]
    for j in range(4):
        pts = np.array([*new[j, :2], robot.exit_height]) + s * (p - np.array([*new[j, :2], robot.exit_height]))
        outside = np.hypot(pts[:, 0] - 0.8, pts[:, 1] - 0.8) - 0.1
        assert outside.min() >= 0.03 - 1e-3
    assert np.hypot(*(new - bases)[:, :2].T).max() <= max(CLEAR_REACH) + 1e-12
    assert np.array_equal(new[:, 2], bases[:, 2])
    hull = float(oracle_hull_mu(new, p, robot))
    assert hull == pytest.approx(mu, abs=1e-6) and hull > 0.9 * mu0
    assert oracle_lp_margin(new[None], p[None], robot)[0] > 0
    assert clear_placement(wide, p, bases, np.random.default_rng(0), above=mu0 + 5.0) == (None, -math.inf)
