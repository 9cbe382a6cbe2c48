"""Tests of mcdpr_ompl.geometry against brute-force references that share no code with it.

The references sample densely (points along each cable, positions along each swept motion,
points on each footprint circle and each forbidden-region boundary) and report a signed depth;
a case whose depth is within the sampling resolution of 0 is "undecided" and not compared. Every
comparison also asserts that both outcomes occur often and that few cases are undecided, so a
generator drifting to all-free or all-colliding makes the test fail rather than pass vacuously.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mcdpr_ompl import _kernels
from mcdpr_ompl.errors import InputError
from mcdpr_ompl.geometry import CollisionChecker, Rule, describe
from mcdpr_ompl.robot import Robot

import oracle
from oracle import circle_points, unit

ROBOT = Robot()
R_BASE = ROBOT.base_radius
H_EXIT = ROBOT.exit_height
BOUNDS = (0.0, 0.0, 6.0, 5.0)
# (cx, cy, R, h): a tall pillar, a table, a stool exactly as high as the exit points, a low box,
# and two overlapping cylinders
OBSTACLES = np.array([
    [2.0, 2.0, 0.30, 2.00],
    [4.0, 3.0, 0.50, 0.75],
    [1.2, 3.8, 0.20, H_EXIT],
    [4.5, 1.0, 0.40, 0.30],
    [3.0, 0.9, 0.35, 1.00],
    [3.4, 1.2, 0.25, 1.60],
])
NAMES = ["pillar", "table", "stool", "box", "drum-a", "drum-b"]
PRUNES = ["dense", "strtree"]


def make_checker(margin: float = 0.0, prune: str = "dense", obstacles=OBSTACLES) -> CollisionChecker:
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 4)
    return CollisionChecker(BOUNDS, obstacles[:, :2], obstacles[:, 2], obstacles[:, 3], ROBOT,
                            base_margin=margin, names=NAMES[: len(obstacles)] if len(obstacles) == len(NAMES) else None,
                            prune=prune)


def decide(depth, tol):
    """+1 colliding (depth > tol), -1 free (depth < -tol), 0 undecided."""
    return np.where(depth > tol, 1, np.where(depth < -tol, -1, 0))


def check_agreement(predicted_hit, verdict, *, min_each=0.15, max_undecided=0.05, what=""):
    predicted_hit = np.asarray(predicted_hit, dtype=bool)
    decided = verdict != 0
    assert decided.mean() >= 1.0 - max_undecided, f"{what}: too many undecided cases ({1 - decided.mean():.1%})"
    hits = verdict == 1
    assert hits.mean() >= min_each and (verdict == -1).mean() >= min_each, \
        f"{what}: generator unbalanced, {hits.mean():.1%} colliding, {(verdict == -1).mean():.1%} free"
    bad = decided & (predicted_hit != hits)
    assert not bad.any(), f"{what}: {bad.sum()} disagreements with the brute force, first at {np.argwhere(bad)[:5].tolist()}"


# ============================================================================ brute forces
# (in tests/oracle.py, shared with its plan checker; bound here to this file's robot and floor)
def brute_cable_depth(bases, platform, obstacles, n_samples=2000):
    return oracle.brute_cable_depth(bases, platform, obstacles, n_samples, exit_height=H_EXIT)


def brute_base_depths(xy, obstacles, margin):
    return oracle.brute_base_depths(xy, obstacles, margin, base_radius=R_BASE, bounds=BOUNDS)


def brute_swept(start, end, obstacles, margin, n_samples=1001):
    return oracle.brute_swept(start, end, obstacles, margin, n_samples, base_radius=R_BASE, bounds=BOUNDS)


# ============================================================================ generators
def cable_configurations(rng, n):
    """Platforms near obstacles, bases within 3 m: about half the cables meet a cylinder."""
    m = rng.integers(0, len(OBSTACLES), n)
    c, rad, hgt = OBSTACLES[m, :2], OBSTACLES[m, 2], OBSTACLES[m, 3]
    pxy = c + (rad + rng.uniform(-0.3, 1.0, n))[:, None] * unit(rng.uniform(0, 2 * np.pi, n))
    pz = rng.uniform(-0.1, 1.4, n)
    kind = rng.uniform(size=n)
    pz = np.where(kind < 0.05, H_EXIT, pz)                                 # horizontal cables
    pz = np.where((kind >= 0.05) & (kind < 0.15), hgt + rng.uniform(-0.02, 0.02, n), pz)  # near the top face
    bxy = pxy[:, None, :] + rng.uniform(-3, 3, (n, 4, 2))
    vertical = rng.uniform(size=n) < 0.05
    bxy[vertical, 0] = pxy[vertical]                                       # a vertical cable
    bases = np.concatenate([bxy, rng.uniform(-np.pi, np.pi, (n, 4, 1))], axis=-1)
    return bases, np.concatenate([pxy, pz[:, None]], axis=-1)


def grazing_cables(rng, n):
    """Cable 0 tangent to a circle of radius R (1 + e), |e| <= 2 %, at a height inside the cylinder."""
    m = rng.integers(0, len(OBSTACLES), n)
    c, rad, hgt = OBSTACLES[m, :2], OBSTACLES[m, 2], OBSTACLES[m, 3]
    e = rng.uniform(-0.02, 0.02, n)
    rt = rad * (1 + e)
    dist = rng.uniform(1.0, 3.0, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    a = c + dist[:, None] * unit(phi)
    # tangent point T seen from A: angle at the centre acos(rt / dist) off the direction to A
    side = rng.choice([-1.0, 1.0], n)
    tang = c + rt[:, None] * unit(phi + side * np.arccos(rt / dist))
    k = rng.uniform(1.2, 2.0, n)
    pxy = a + k[:, None] * (tang - a)
    z_t = rng.uniform(0.1, 1.0, n) * np.minimum(hgt, H_EXIT - 0.05)
    pz = H_EXIT + (z_t - H_EXIT) * k                                        # z at T (t = 1/k) is z_t
    bases, _ = cable_configurations(rng, n)
    bases[:, 0, :2] = a
    return bases, np.concatenate([pxy, pz[:, None]], axis=-1)


CORNERS = np.array([[0.5, 0.5], [5.5, 0.5], [5.5, 4.5], [0.5, 4.5]])   # free of every rule (checked below)


def base_sets(rng, n, margin, p_interesting=0.45):
    """Four bases near the floor corners (free), each replaced with probability p_interesting by
    one random on or around the floor, near an obstacle's inflated circle, near a floor edge or
    near another base's circle, so that every rule fails in a good share of the sets.

    Returns xy (n, 4, 2) and the bool mask (n, 4) of the replaced bases.
    """
    xy = CORNERS + rng.uniform(-0.2, 0.2, (n, 4, 2))
    kind = rng.integers(0, 4, (n, 4))
    anywhere = rng.uniform((-0.2, -0.2), (6.2, 5.2), (n, 4, 2))
    m = rng.integers(0, len(OBSTACLES), (n, 4))
    near_obst = OBSTACLES[m, :2] + (OBSTACLES[m, 2] + R_BASE + margin + rng.uniform(-0.1, 0.1, (n, 4)))[..., None] \
        * unit(rng.uniform(0, 2 * np.pi, (n, 4)))
    edge = rng.uniform((0.5, 0.5), (5.5, 4.5), (n, 4, 2))
    edge[..., 0] = np.where(rng.uniform(size=(n, 4)) < 0.5, R_BASE, 6.0 - R_BASE) + rng.uniform(-0.05, 0.05, (n, 4))
    near_base = np.roll(xy, 1, axis=1) + (2 * R_BASE + margin + rng.uniform(-0.1, 0.1, (n, 4)))[..., None] \
        * unit(rng.uniform(0, 2 * np.pi, (n, 4)))
    choice = np.choose(kind[..., None], [anywhere, near_obst, edge, near_base])
    interesting = rng.uniform(size=(n, 4)) < p_interesting
    return np.where(interesting[..., None], choice, xy), interesting


def mixed_configurations(rng, n, margin=0.0):
    """Bases from base_sets, platform on the floor: about a fifth of the configurations are free."""
    xy, _ = base_sets(rng, n, margin, 0.25)
    bases = np.concatenate([xy, rng.uniform(-np.pi, np.pi, (n, 4, 1))], axis=-1)
    platform = np.concatenate([rng.uniform((0.3, 0.3), (5.7, 4.7), (n, 2)), rng.uniform(0.05, 1.15, (n, 1))], -1)
    return bases, platform


def motions(rng, n, margin):
    """Simultaneous straight motions: corner bases jiggle, the others move up to 2 m; some
    configurations instead have base 0 grazing an obstacle or bases 1 and 2 passing each other."""
    start, interesting = base_sets(rng, n, margin, 0.3)
    length = np.where(interesting, rng.uniform(0.0, 2.0, (n, 4)), rng.uniform(0.0, 0.05, (n, 4)))
    end = start + length[..., None] * unit(rng.uniform(0, 2 * np.pi, (n, 4)))
    kind = rng.integers(0, 3, n)
    # base 0 passes an obstacle at distance R + r + margin + e, |e| <= 5 cm
    g = np.flatnonzero(kind == 1)
    m = rng.integers(0, len(OBSTACLES), g.size)
    d = OBSTACLES[m, 2] + R_BASE + margin + rng.uniform(-0.05, 0.05, g.size)
    phi = rng.uniform(0, 2 * np.pi, g.size)
    half = rng.uniform(0.3, 1.0, g.size)
    mid = OBSTACLES[m, :2] + d[:, None] * unit(phi)
    along = unit(phi + np.pi / 2) * half[:, None]
    f = rng.uniform(-0.7, 0.7, g.size)[:, None]                       # closest point inside the segment (mostly)
    start[g, 0] = mid - (1 + f) * along
    end[g, 0] = mid + (1 - f) * along
    # bases 1 and 2 swap sides with a lateral offset of 2 r + margin + e
    w = np.flatnonzero(kind == 2)
    o = 2 * R_BASE + margin + rng.uniform(-0.05, 0.05, w.size)
    p0 = rng.uniform((1.0, 1.0), (5.0, 4.0), (w.size, 2))
    dirn = unit(rng.uniform(0, 2 * np.pi, w.size))
    nrm = dirn[:, ::-1] * np.array([-1.0, 1.0])
    span = rng.uniform(0.3, 1.0, w.size)[:, None]
    start[w, 1] = p0 - span * dirn
    end[w, 1] = p0 + span * dirn
    start[w, 2] = p0 + span * dirn + o[:, None] * nrm
    end[w, 2] = p0 - span * dirn + o[:, None] * nrm
    return start, end


# ============================================================================ tests: cables and platform
def test_cables_match_dense_point_sampling():
    rng = np.random.default_rng(11)
    b1, p1 = cable_configurations(rng, 1500)
    b2, p2 = grazing_cables(rng, 500)
    bases, platform = np.concatenate([b1, b2]), np.concatenate([p1, p2])
    depth, res = brute_cable_depth(bases, platform, OBSTACLES)
    verdict_m = decide(depth, res[..., None])                                     # (N, 4, M)
    verdict = np.where((verdict_m == 1).any(-1), 1, np.where((verdict_m == -1).all(-1), -1, 0))
    for prune in PRUNES:
        hit = make_checker(prune=prune).cable_violations(bases, platform)
        assert hit.shape == (2000, 4) and hit.dtype == bool
        check_agreement(hit, verdict, what=f"cable ({prune})")
    # the grazing cables are within 2 % of R of the surface, and most are still decided
    g = verdict[1500:, 0]
    assert (g == 1).sum() > 100 and (g == -1).sum() > 100


@pytest.mark.parametrize("margin", [0.0, 0.04])
def test_small_batches_compiled_and_large_batches_numpy_give_the_same_hits(margin):
    # batches up to SMALL_BATCH go to the compiled loop of mcdpr_ompl._kernels, larger ones to the
    # numpy path: the brute force above checks the first (2000 poses), this the agreement of both
    assert _kernels.obstacle_hits() is not None, "numba is a dependency: the compiled loop must be used"
    rng = np.random.default_rng(12)
    b1, p1 = cable_configurations(rng, 1500)
    b2, p2 = grazing_cables(rng, 500)
    bases, platform = np.concatenate([b1, b2]), np.concatenate([p1, p2])
    platform[:150, 2] = H_EXIT                       # horizontal cables
    platform[150:300, 2] = rng.uniform(0.0, 0.05, 150)
    obs = OBSTACLES
    checker = CollisionChecker(BOUNDS, obs[:, :2], obs[:, 2], obs[:, 3], ROBOT, base_margin=margin,
                               cable_margin=margin, prune="dense")
    big_b, big_p = np.concatenate([bases] * 3), np.concatenate([platform] * 3)
    assert big_p.shape[0] > _kernels.SMALL_BATCH >= platform.shape[0]
    small_cable, big_cable = checker.cable_violations(bases, platform), checker.cable_violations(big_b, big_p)
    np.testing.assert_array_equal(big_cable, np.concatenate([small_cable] * 3))
    small_all, big_all = checker.violations(bases, platform), checker.violations(big_b, big_p)
    np.testing.assert_array_equal(big_all, np.concatenate([small_all] * 3))
    assert 0.2 < small_cable.mean() < 0.8
    assert (small_all & int(Rule.BASE_OBSTACLE)).any() and not (small_all & int(Rule.BASE_OBSTACLE)).all()


@pytest.mark.parametrize("margin", [0.0, 0.04])
def test_every_rule_of_a_small_batch_matches_the_large_batch_and_the_one_configuration_paths(margin):
    """The compiled mask of small batches (floor, base-base, platform rules) against the numpy path of
    large ones and the plain-Python path of one configuration, with every rule hit somewhere, on
    read-only input (the compiled loops need writable arrays: they get copies)."""
    assert _kernels.config_mask() is not None, "numba is a dependency: the compiled loop must be used"
    rng = np.random.default_rng(31)
    n = 1500
    bases = np.concatenate([rng.uniform((-0.3, -0.3), (6.3, 5.3), (n, 4, 2)),
                            rng.uniform(-np.pi, np.pi, (n, 4, 1))], axis=-1)
    bases[:300, :, :2] = bases[:300, :1, :2] + rng.normal(0.0, 0.3, (300, 4, 2))   # bases close together
    platform = np.concatenate([rng.uniform((-0.2, -0.2), (6.2, 5.2), (n, 2)), rng.uniform(-0.1, 1.3, (n, 1))], axis=-1)
    platform[300:400, :2] = OBSTACLES[rng.integers(0, len(OBSTACLES), 100), :2] + rng.normal(0.0, 0.1, (100, 2))
    platform[400:450, 2] = rng.choice([0.0, H_EXIT], 50)                             # on the limits
    bases.setflags(write=False)
    platform.setflags(write=False)
    obs = OBSTACLES
    checker = CollisionChecker(BOUNDS, obs[:, :2], obs[:, 2], obs[:, 3], ROBOT, base_margin=margin,
                               cable_margin=margin, prune="dense")
    small = checker.violations(bases, platform)
    assert platform.shape[0] <= _kernels.SMALL_BATCH < 3 * platform.shape[0]
    big = checker.violations(np.concatenate([bases] * 3), np.concatenate([platform] * 3))
    np.testing.assert_array_equal(big, np.concatenate([small] * 3))
    one = np.array([checker.violations(bases[i], platform[i]) for i in range(n)])
    np.testing.assert_array_equal(one, small)
    for rule in Rule:
        hit = (small & int(rule)) != 0
        assert hit.any() and not hit.all(), rule


def brute_cable_gap(bases, platform, obstacles, n_samples=2000):
    """Smallest distance [m] from 2000 points of each cable to each cylinder's surface (0 inside):
    (N, 4, M), and the sampling resolution (N, 4) (the distance is 1-Lipschitz in the point)."""
    n = bases.shape[0]
    a = np.concatenate([bases[..., :2], np.full((n, 4, 1), H_EXIT)], axis=-1)
    p = platform[:, None, :]
    s = np.linspace(0.0, 1.0, n_samples)
    gap = np.empty((n, 4, len(obstacles)))
    for m, (cx, cy, rad, hgt) in enumerate(obstacles):
        for i in range(0, n, 200):
            pts = a[i:i + 200, :, None, :] + s[:, None] * (p[i:i + 200, :, None, :] - a[i:i + 200, :, None, :])
            dr = np.maximum(np.hypot(pts[..., 0] - cx, pts[..., 1] - cy) - rad, 0.0)
            dz = np.maximum(pts[..., 2] - hgt, 0.0)
            gap[i:i + 200, :, m] = np.hypot(dr, dz).min(axis=-1)
    return gap, 0.5 * np.linalg.norm(p - a, axis=-1) / (n_samples - 1) + 1e-9


@pytest.mark.parametrize("prune", PRUNES)
def test_cable_margin_keeps_every_free_cable_that_far_from_every_cylinder(prune):
    """A cable free under ``cable_margin`` c is at least c from every cylinder (brute force); a cable
    flagged under it comes within c * sqrt(2) (the grown cylinder lies inside that distance: only
    its rim is larger than the rounded set of points within c)."""
    c = 0.1
    rng = np.random.default_rng(21)
    bases, platform = cable_configurations(rng, 1500)
    ok = platform[:, 2] > 0.05
    bases, platform = bases[ok], platform[ok]
    gap, res = brute_cable_gap(bases, platform, OBSTACLES)
    nearest = gap.min(axis=-1)                                                     # (N, 4)
    o = np.asarray(OBSTACLES)
    checker = CollisionChecker(BOUNDS, o[:, :2], o[:, 2], o[:, 3], ROBOT, cable_margin=c, prune=prune)
    hit = checker.cable_violations(bases, platform)
    free = ~hit
    assert free.mean() > 0.2 and hit.mean() > 0.2
    assert (nearest[free] >= c - res[free]).all()
    assert (nearest[hit] < c * np.sqrt(2.0) + res[hit]).all()
    # the margin only grows the cylinders: what is hit without it is hit with it
    assert not (make_checker(prune=prune).cable_violations(bases, platform) & free).any()
    # some cables are free without the margin and hit with it (the margin matters)
    assert (hit & ~make_checker(prune=prune).cable_violations(bases, platform)).sum() > 50
    # the one-configuration path agrees with the batch
    mask = checker.violations(bases[:50], platform[:50])
    assert np.array_equal((mask & Rule.CABLE_OBSTACLE) != 0, hit[:50].any(-1))
    one = np.array([checker.violations(bases[k], platform[k]) for k in range(50)]).reshape(-1)
    assert np.array_equal(one, mask)


def test_cable_margin_is_checked():
    for bad in (-0.1, float("nan"), "0.1", True):
        with pytest.raises(InputError, match="cable_margin"):
            CollisionChecker(BOUNDS, [], [], [], ROBOT, cable_margin=bad)


def test_cable_violations_per_obstacle_and_violations_bit():
    rng = np.random.default_rng(12)
    bases, platform = cable_configurations(rng, 800)
    depth, res = brute_cable_depth(bases, platform, OBSTACLES)
    for m in range(len(OBSTACLES)):
        single = make_checker(obstacles=OBSTACLES[m])
        verdict = decide(depth[..., m], res)
        predicted = single.cable_violations(bases, platform)
        decided = verdict != 0
        assert np.array_equal(predicted[decided], verdict[decided] == 1), f"obstacle {m}"
    checker = make_checker()
    mask = checker.violations(bases, platform)
    assert np.array_equal((mask & Rule.CABLE_OBSTACLE) != 0, checker.cable_violations(bases, platform).any(-1))


def test_tall_pillar_blocks_a_cable_that_passes_over_a_low_table():
    # base at (0.5, 2.5, H = 1.2), platform (4.5, 2.5, 0.8): above x = 2.5 the cable is at z = 1.0
    bases = np.array([[0.5, 2.5, 0.0], [5.5, 0.5, 0.0], [5.5, 4.5, 0.0], [3.0, 4.6, 0.0]])
    platform = np.array([4.5, 2.5, 0.8])
    for prune in PRUNES:
        table = CollisionChecker(BOUNDS, [(2.5, 2.5)], [0.4], [0.75], ROBOT, prune=prune)
        pillar = CollisionChecker(BOUNDS, [(2.5, 2.5)], [0.4], [2.0], ROBOT, prune=prune)
        just_below = CollisionChecker(BOUNDS, [(2.5, 2.5)], [0.4], [0.95], ROBOT, prune=prune)  # z = 1.0 +- 0.04 over it
        assert table.cable_violations(bases, platform).tolist() == [False] * 4
        assert table.violations(bases, platform) == 0
        assert pillar.cable_violations(bases, platform).tolist() == [True, False, False, False]
        assert pillar.violations(bases, platform) == Rule.CABLE_OBSTACLE
        # over the disk the cable descends from z = 1.04 to 0.96, so a 0.95 m table is just cleared
        # and a 0.97 m one is hit near its far rim
        assert not just_below.cable_violations(bases, platform).any()
        hit_rim = CollisionChecker(BOUNDS, [(2.5, 2.5)], [0.4], [0.97], ROBOT, prune=prune)
        assert hit_rim.cable_violations(bases, platform)[0]


def test_cable_touching_the_side_is_free_and_vertical_or_horizontal_cables_work():
    checker = CollisionChecker(BOUNDS, [(3.0, 2.0)], [0.5], [2.0], ROBOT)
    far = [[5.5, 4.5, 0], [5.5, 0.5, 0], [0.5, 0.5, 0]]
    # cable 0 along y = 2.5 (tangent to the circle at (3, 2.5)): free; along y = 2.49: hit
    for y, hit in ((2.5, False), (2.49, True), (2.51, False)):
        b = np.array([[1.0, y, 0.0]] + far)
        assert checker.cable_violations(b, [5.0, y, 0.6])[0] == hit
    # horizontal cable at z = H over a cylinder lower than H: free; with h = H exactly: hit (closed top)
    b = np.array([[1.0, 2.0, 0.0]] + far)
    assert not CollisionChecker(BOUNDS, [(3.0, 2.0)], [0.5], [1.0], ROBOT).cable_violations(b, [5.0, 2.0, H_EXIT])[0]
    assert CollisionChecker(BOUNDS, [(3.0, 2.0)], [0.5], [H_EXIT], ROBOT).cable_violations(b, [5.0, 2.0, H_EXIT])[0]
    # the same through violations() of one configuration (its own code path) and of a batch of one
    for hgt, expected in ((1.0, Rule.PLATFORM_BOUNDS), (H_EXIT, Rule.PLATFORM_BOUNDS | Rule.CABLE_OBSTACLE)):
        c = CollisionChecker(BOUNDS, [(3.0, 2.0)], [0.5], [hgt], ROBOT)
        assert c.violations(b, [5.0, 2.0, H_EXIT]) == expected
        assert c.violations(b[None], [[5.0, 2.0, H_EXIT]]).tolist() == [expected]
    # vertical cable: platform right under the exit point, inside / outside / above a low cylinder
    low = CollisionChecker(BOUNDS, [(3.0, 2.0)], [0.5], [0.5], ROBOT)
    bv = np.array([[3.2, 2.0, 0.0]] + far)
    assert low.cable_violations(bv, [3.2, 2.0, 0.4])[0]
    assert not low.cable_violations(bv, [3.2, 2.0, 0.6])[0]
    bo = np.array([[3.6, 2.0, 0.0]] + far)
    assert not low.cable_violations(bo, [3.6, 2.0, 0.4])[0]


@pytest.mark.parametrize("prune", PRUNES)
def test_platform_violations_against_the_definition(prune):
    rng = np.random.default_rng(13)
    n = 4000
    m = rng.integers(0, len(OBSTACLES), n)
    pxy = OBSTACLES[m, :2] + (OBSTACLES[m, 2] * rng.uniform(0.0, 1.6, n))[:, None] * unit(rng.uniform(0, 7, n))
    pxy = np.where(rng.uniform(size=(n, 1)) < 0.3, rng.uniform(-0.5, 6.5, (n, 2)), pxy)
    pz = np.where(rng.uniform(size=n) < 0.5, rng.uniform(-0.2, 1.5, n), OBSTACLES[m, 3] + rng.uniform(-0.1, 0.1, n))
    platform = np.concatenate([pxy, pz[:, None]], axis=1)
    mask = make_checker(prune=prune).platform_violations(platform)
    # reference: loop over obstacles in plain Python floats
    inside = np.array([any((x - cx) ** 2 + (y - cy) ** 2 < rad ** 2 and 0 <= z <= h for cx, cy, rad, h in OBSTACLES)
                       for x, y, z in platform.tolist()])
    outside = np.array([not (0 <= x <= 6 and 0 <= y <= 5 and 0 < z < H_EXIT) for x, y, z in platform.tolist()])
    assert 0.15 < inside.mean() < 0.85 and 0.15 < outside.mean() < 0.85
    assert np.array_equal((mask & Rule.PLATFORM_OBSTACLE) != 0, inside)
    assert np.array_equal((mask & Rule.PLATFORM_BOUNDS) != 0, outside)
    assert not (mask & ~np.uint8(Rule.PLATFORM_OBSTACLE | Rule.PLATFORM_BOUNDS)).any()


def test_platform_bounds_edges():
    checker = make_checker(obstacles=np.zeros((0, 4)))
    cases = {(0.0, 0.0, 0.5): 0, (6.0, 5.0, 0.5): 0, (-1e-9, 2.0, 0.5): Rule.PLATFORM_BOUNDS,
             (3.0, 5.0 + 1e-9, 0.5): Rule.PLATFORM_BOUNDS, (3.0, 2.0, 0.0): Rule.PLATFORM_BOUNDS,
             (3.0, 2.0, H_EXIT): Rule.PLATFORM_BOUNDS, (3.0, 2.0, 1e-9): 0, (3.0, 2.0, H_EXIT - 1e-9): 0}
    for p, expected in cases.items():
        assert checker.platform_violations(p) == expected, p


# ============================================================================ tests: bases
@pytest.mark.parametrize("margin", [0.0, 0.1])
def test_base_rules_match_sampled_footprint_circles(margin):
    rng = np.random.default_rng(21)
    xy, _ = base_sets(rng, 1500, margin)
    floor, obst, pair = brute_base_depths(xy, OBSTACLES, margin)
    tol = 1e-3
    bases = np.concatenate([xy, rng.uniform(-3, 3, (1500, 4, 1))], axis=-1)
    # one base at a time: base 0 of each set, sampled on its own
    f1, o1, _ = brute_base_depths(np.repeat(xy[:, :1], 4, axis=1), OBSTACLES, margin)
    v1 = np.where((decide(f1, tol) == 1) | (decide(o1, tol) == 1), 1,
                  np.where((decide(f1, tol) == -1) & (decide(o1, tol) == -1), -1, 0))
    for prune in PRUNES:
        checker = make_checker(margin, prune)
        mask = checker.base_violations(bases)
        assert mask.shape == (1500,) and mask.dtype == np.uint8
        assert np.array_equal(mask, checker.base_violations(xy))                     # yaw column optional
        check_agreement(mask & Rule.BASE_FLOOR, decide(floor, tol), what="floor")
        check_agreement(mask & Rule.BASE_OBSTACLE, decide(obst, tol), what="obstacle")
        check_agreement(mask & Rule.BASE_BASE, decide(pair, tol), what="base-base")
        v = decide(pair, tol)
        ok = checker.base_pairs_free(xy)
        assert np.array_equal(ok[v != 0], v[v != 0] == -1)
        check_agreement(~checker.base_free_xy(xy[:, 0]), v1, what="base_free_xy", min_each=0.1)


@pytest.mark.parametrize("margin", [0.0, 0.1])
def test_clearance_matches_distance_to_sampled_boundaries(margin):
    rng = np.random.default_rng(22)
    xy = base_sets(rng, 500, margin, 0.8)[0].reshape(-1, 2)
    checker = make_checker(margin)
    clear = checker.clearance_xy(xy)
    # brute force: distance to 4000 points on every inflated circle and on the inset floor edges
    x0, y0, x1, y1 = BOUNDS[0] + R_BASE, BOUNDS[1] + R_BASE, BOUNDS[2] - R_BASE, BOUNDS[3] - R_BASE
    t = np.linspace(0, 1, 4000)
    rect = np.concatenate([np.stack([x0 + t * (x1 - x0), np.full_like(t, y0)], 1),
                           np.stack([x0 + t * (x1 - x0), np.full_like(t, y1)], 1),
                           np.stack([np.full_like(t, x0), y0 + t * (y1 - y0)], 1),
                           np.stack([np.full_like(t, x1), y0 + t * (y1 - y0)], 1)])
    d_rect = np.min(np.hypot(xy[:, None, 0] - rect[:, 0], xy[:, None, 1] - rect[:, 1]), axis=1)
    in_rect = (xy[:, 0] > x0) & (xy[:, 0] < x1) & (xy[:, 1] > y0) & (xy[:, 1] < y1)
    signed = [np.where(in_rect, d_rect, -d_rect)]
    for cx, cy, rad, _ in OBSTACLES:
        pts = circle_points(np.array([cx, cy]), rad + R_BASE + margin, 4000)
        d = np.min(np.hypot(xy[:, None, 0] - pts[:, 0], xy[:, None, 1] - pts[:, 1]), axis=1)
        outside = np.hypot(xy[:, 0] - cx, xy[:, 1] - cy) > rad + R_BASE + margin
        signed.append(np.where(outside, d, -d))
    ref = np.min(signed, axis=0)
    assert (ref > 0.01).mean() > 0.2 and (ref < -0.01).mean() > 0.2
    # sampled boundaries overestimate distances by at most ~(spacing / 2)^2 / (2 d): well under 1 mm
    np.testing.assert_allclose(clear, ref, atol=1e-3)
    free = checker.base_free_xy(xy)
    assert np.array_equal(free[np.abs(clear) > 1e-9], clear[np.abs(clear) > 1e-9] > 0)


# ============================================================================ tests: swept motions
@pytest.mark.parametrize("margin", [0.0, 0.1])
def test_swept_motions_match_dense_sampling_along_s(margin):
    rng = np.random.default_rng(31)
    start, end = motions(rng, 1200, margin)
    floor, obst, pair, res, res_rel = brute_swept(start, end, OBSTACLES, margin)
    yaw = rng.uniform(-3, 3, (1200, 4, 1))
    for prune in PRUNES:
        checker = make_checker(margin, prune)
        mask = checker.swept_violations(start, end)
        assert mask.shape == (1200,) and mask.dtype == np.uint8
        check_agreement(mask & Rule.BASE_FLOOR, decide(floor, res), what="swept floor")
        check_agreement(mask & Rule.BASE_OBSTACLE, decide(obst, res), what="swept obstacle")
        check_agreement(mask & Rule.BASE_BASE, decide(pair, res_rel), what="swept base-base")
        # a yaw column is ignored; a motion fails every rule its end points fail, and more
        assert np.array_equal(mask, checker.swept_violations(np.concatenate([start, yaw], -1), end))
        static = checker.base_violations(start) | checker.base_violations(end)
        assert not (static & ~mask).any()
        assert ((mask & ~static) != 0).mean() > 0.05, "the generator must produce motions colliding only in between"


def test_swept_free_xy_single_base():
    rng = np.random.default_rng(32)
    start, end = motions(rng, 1500, 0.05)
    # base 0 of the sets that moved it far, or made it graze an obstacle
    moved = np.linalg.norm(end[:, 0] - start[:, 0], axis=-1) > 0.1
    s0, s1 = start[moved, 0], end[moved, 0]
    s = np.linspace(0, 1, 1001)[:, None]
    depth = np.empty(len(s0))
    for i in range(len(s0)):
        pos = s0[i] + s * (s1[i] - s0[i])
        fl = np.maximum.reduce([R_BASE - pos[:, 0], pos[:, 0] - 6 + R_BASE, R_BASE - pos[:, 1], pos[:, 1] - 5 + R_BASE])
        ob = (OBSTACLES[:, 2] + R_BASE + 0.05 - np.hypot(pos[:, None, 0] - OBSTACLES[:, 0],
                                                         pos[:, None, 1] - OBSTACLES[:, 1])).max(axis=1)
        depth[i] = max(fl.max(), ob.max())
    res = 0.5 * np.linalg.norm(s1 - s0, axis=-1) / 1000 + 1e-9
    for prune in PRUNES:
        checker = make_checker(0.05, prune)
        check_agreement(~checker.swept_free_xy(s0, s1), decide(depth, res), what="swept_free_xy")


def test_swept_base_base_closed_form_cases():
    checker = make_checker(obstacles=np.zeros((0, 4)))
    far = [[0.5, 0.5], [5.5, 0.5]]
    # two bases swapping places along parallel lines 0.49 / 0.5 / 0.51 m apart (2 r = 0.5)
    for gap, ok in ((0.49, False), (0.5, True), (0.51, True)):
        start = np.array([[2.0, 2.0], [4.0, 2.0 + gap]] + far)
        end = np.array([[4.0, 2.0], [2.0, 2.0 + gap]] + far)
        assert (checker.swept_violations(start, end) == 0) == ok, gap
        assert checker.base_violations(start) == 0 and checker.base_violations(end) == 0
    # moving together (same displacement) keeps the distance: free even if they pass an obstacle-free floor
    start = np.array([[2.0, 2.0], [2.6, 2.0]] + far)
    assert checker.swept_violations(start, start + [0.0, 1.0] * np.array([[1], [1], [0], [0]])) == 0


# ============================================================================ tests: API behaviour
def test_batch_equals_single_and_broadcasting():
    rng = np.random.default_rng(41)
    bases, platform = mixed_configurations(rng, 300, 0.05)
    # plus cables near obstacles: horizontal (z = H), vertical, platform below the floor or above H
    b2, p2 = cable_configurations(rng, 300)
    b2[:10, :, :2] = CORNERS + rng.uniform(-0.2, 0.2, (10, 4, 2))
    p2[:10] = [3.0, 2.5, H_EXIT]
    for prune in PRUNES:
        checker = make_checker(0.05, prune)
        mask = checker.violations(bases, platform)
        assert mask.shape == (300,) and mask.dtype == np.uint8
        assert 0.05 < (mask == 0).mean() < 0.95
        single = np.array([int(checker.violations(bases[i], platform[i])) for i in range(300)])
        assert np.array_equal(mask, single)
        mask2 = checker.violations(b2, p2)
        assert len(np.unique(mask2)) > 10
        assert np.array_equal(mask2, [int(checker.violations(b2[i], p2[i])) for i in range(300)])
        assert np.array_equal(checker.is_free(bases, platform), mask == 0)
        assert checker.violations(bases[0], platform[0]).shape == ()
        # (2, 150) batch, and one platform broadcast against many base sets
        assert np.array_equal(checker.violations(bases.reshape(2, 150, 4, 3), platform.reshape(2, 150, 3)),
                              mask.reshape(2, 150))
        np.testing.assert_array_equal(checker.violations(bases, platform[0]),
                                      [int(checker.violations(b, platform[0])) for b in bases])
        # the mask is the OR of the component checks
        comp = (checker.base_violations(bases) | checker.platform_violations(platform)
                | np.where(checker.cable_violations(bases, platform).any(-1), int(Rule.CABLE_OBSTACLE), 0))
        assert np.array_equal(mask, comp)
        assert checker.violations(np.zeros((0, 4, 3)), np.zeros((0, 3))).shape == (0,)
        xy = bases[:, 0, :2]
        assert np.array_equal(checker.base_free_xy(xy), [bool(checker.base_free_xy(p)) for p in xy])
        assert np.array_equal(checker.clearance_xy(xy), [float(checker.clearance_xy(p)) for p in xy])


def test_dense_and_strtree_agree_on_a_large_scene():
    rng = np.random.default_rng(42)
    m = 150
    centers = rng.uniform((0, 0), (30, 25), (m, 2))
    radii = rng.uniform(0.1, 0.6, m)
    heights = rng.uniform(0.3, 2.0, m)
    dense = CollisionChecker((0, 0, 30, 25), centers, radii, heights, ROBOT, base_margin=0.05, prune="dense")
    tree = CollisionChecker((0, 0, 30, 25), centers, radii, heights, ROBOT, base_margin=0.05, prune="strtree")
    auto = CollisionChecker((0, 0, 30, 25), centers, radii, heights, ROBOT, base_margin=0.05)
    platform = np.concatenate([rng.uniform((0, 0), (30, 25), (3000, 2)), rng.uniform(0.05, 1.15, (3000, 1))], 1)
    bases = np.concatenate([platform[:, None, :2] + rng.uniform(-3, 3, (3000, 4, 2)), np.zeros((3000, 4, 1))], -1)
    for a, b in ((dense, tree), (dense, auto)):
        assert np.array_equal(a.violations(bases, platform), b.violations(bases, platform))
        assert np.array_equal(a.cable_violations(bases, platform), b.cable_violations(bases, platform))
        end = bases[..., :2] + rng.uniform(-2, 2, (3000, 4, 2))
        assert np.array_equal(a.swept_violations(bases, end), b.swept_violations(bases, end))
        assert np.array_equal(a.base_free_xy(bases[..., :2]), b.base_free_xy(bases[..., :2]))
    cable_bits = dense.cable_violations(bases, platform)
    assert 0.05 < cable_bits.mean() < 0.95


def test_empty_obstacle_list():
    rng = np.random.default_rng(43)
    checker = CollisionChecker(BOUNDS, [], [], [], ROBOT)
    assert checker.n_obstacles == 0
    xy, _ = base_sets(rng, 400, 0.0)
    floor, _, pair = brute_base_depths(xy, np.zeros((0, 4)), 0.0)
    platform = np.concatenate([rng.uniform(-0.2, 6.2, (400, 2)), rng.uniform(-0.1, 1.3, (400, 1))], 1)
    mask = checker.violations(np.concatenate([xy, np.zeros((400, 4, 1))], -1), platform)
    assert not (mask & (Rule.BASE_OBSTACLE | Rule.CABLE_OBSTACLE | Rule.PLATFORM_OBSTACLE)).any()
    vf, vp = decide(floor, 1e-3), decide(pair, 1e-3)
    assert (vf == 1).any() and (vf == -1).any() and (vp == 1).any() and (vp == -1).any()
    assert np.array_equal(((mask & Rule.BASE_FLOOR) != 0)[vf != 0], vf[vf != 0] == 1)
    assert np.array_equal(((mask & Rule.BASE_BASE) != 0)[vp != 0], vp[vp != 0] == 1)
    assert not checker.cable_violations(np.zeros((3, 4, 3)), np.ones((3, 3))).any()
    assert checker.swept_free_xy([1.0, 1.0], [5.0, 4.0])
    assert not checker.swept_free_xy([1.0, 1.0], [5.9, 4.0])
    np.testing.assert_allclose(checker.clearance_xy([[1.0, 1.0], [3.0, 2.5], [-1.0, 2.5]]), [0.75, 2.25, -1.25])
    empty = np.zeros((0, 4))
    assert make_checker(obstacles=empty).explain(np.array([[1, 1, 0], [5, 1, 0], [5, 4, 0], [1, 4, 0.0]]),
                                                 [3, 2.5, 0.5]) == []


def test_touching_counts_as_free_for_bases():
    checker = CollisionChecker(BOUNDS, [(3.0, 2.5)], [0.5], [1.0], ROBOT, base_margin=0.25)
    # exclusion radius 0.5 + 0.25 + 0.25 = 1.0; floor inset 0.25; pairs >= 0.75
    assert checker.base_free_xy([[4.0, 2.5], [0.25, 0.25], [5.75, 4.75]]).all()
    assert not checker.base_free_xy([[3.999, 2.5], [0.2499, 1.0], [3.0, 4.751]]).any()
    assert checker.base_pairs_free([[1, 1], [1.75, 1], [1, 4], [5, 4]])
    assert not checker.base_pairs_free([[1, 1], [1.7499, 1], [1, 4], [5, 4]])
    np.testing.assert_allclose(checker.clearance_xy([[4.0, 2.5], [4.5, 2.5], [3.5, 2.5]]), [0.0, 0.5, -0.5], atol=1e-12)
    # centres placed on the exclusion circle in floating point (some land 1e-16 m inside): free;
    # 1e-6 m inside: not free; swept motions ending there likewise
    ang = np.linspace(0, 2 * np.pi, 1000)
    on = np.array([3.0, 2.5]) + 1.0 * unit(ang)
    assert (np.hypot(on[:, 0] - 3.0, on[:, 1] - 2.5) < 1.0).any(), "rounding must put some points inside"
    assert checker.base_free_xy(on).all()
    assert not checker.base_free_xy(np.array([3.0, 2.5]) + (1.0 - 1e-6) * unit(ang)).any()
    assert checker.swept_free_xy(on + 0.5 * unit(ang), on).all()


def test_describe_and_explain():
    assert describe(0) == []
    assert describe(Rule.BASE_OBSTACLE | Rule.CABLE_OBSTACLE) == ["base vs obstacle", "cable vs obstacle"]
    assert len(describe(63)) == 6 and len(set(describe(63))) == 6
    for bad in (-1, 64, 1.5, "3", True):
        with pytest.raises(InputError, match="mask"):
            describe(bad)
    checker = make_checker()
    bases = np.array([[2.1, 2.0, 0.0], [0.1, 4.0, 0.0], [5.0, 4.5, 0.0], [5.2, 4.5, 0.0]])
    platform = np.array([3.95, 3.0, 0.5])                   # inside the table
    msgs = checker.explain(bases, platform)
    mask = int(checker.violations(bases, platform))
    assert mask == Rule.BASE_FLOOR | Rule.BASE_OBSTACLE | Rule.BASE_BASE | Rule.CABLE_OBSTACLE | Rule.PLATFORM_OBSTACLE
    text = "\n".join(msgs)
    assert "base 0 vs obstacle 'pillar'" in text and "base 1 outside floor" in text and "base 2 vs base 3" in text
    assert "cable 0 vs obstacle 'table'" in text and "platform vs obstacle 'table'" in text
    with pytest.raises(InputError, match="one configuration"):
        checker.explain(np.stack([bases, bases]), platform)


def test_from_scene():
    obs = [SimpleNamespace(name="pillar", center=(2.0, 2.0), radius=0.3, height=2.0),
           SimpleNamespace(name="table", center=(4.0, 3.0), radius=0.5, height=0.75)]
    robot = Robot(base_radius=0.3, exit_height=1.5)
    scene = SimpleNamespace(bounds=BOUNDS, robot=robot, obstacles=tuple(obs))
    checker = CollisionChecker.from_scene(scene, base_margin=0.1)
    assert checker.names == ("pillar", "table") and checker.robot is robot and checker.base_margin == 0.1
    # exclusion radius of the table: 0.5 + 0.3 + 0.1 = 0.9; platform bounds use exit_height 1.5
    assert checker.base_free_xy([4.9, 3.0]) and not checker.base_free_xy([4.89, 3.0])
    assert checker.platform_violations([1.0, 1.0, 1.4]) == 0
    empty = CollisionChecker.from_scene(SimpleNamespace(bounds=BOUNDS, robot=robot, obstacles=()))
    assert empty.n_obstacles == 0


def test_bad_inputs_raise_input_error_naming_the_argument():
    checker = make_checker()
    b = np.zeros((4, 3))
    p = np.array([1.0, 1.0, 0.5])
    with pytest.raises(InputError, match="bases"):
        checker.violations(np.zeros((3, 3)), p)
    with pytest.raises(InputError, match="platform"):
        checker.violations(b, [1.0, 2.0])
    with pytest.raises(InputError, match="platform"):
        checker.is_free(b, [1.0, np.nan, 0.5])
    with pytest.raises(InputError, match="broadcast"):
        checker.violations(np.zeros((5, 4, 3)), np.zeros((3, 3)))
    with pytest.raises(InputError, match="xy"):
        checker.base_free_xy([1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="xy"):
        checker.clearance_xy([[1.0, np.inf]])
    with pytest.raises(InputError, match="xy"):
        checker.base_pairs_free(np.zeros((3, 2)))
    with pytest.raises(InputError, match="bases"):
        checker.base_violations(np.zeros((4, 4)))
    with pytest.raises(InputError, match="start"):
        checker.swept_violations(np.zeros((4, 1)), np.zeros((4, 2)))
    with pytest.raises(InputError, match="end"):
        checker.swept_violations(np.zeros((4, 2)), np.full((4, 2), np.nan))
    with pytest.raises(InputError, match="start/end"):
        checker.swept_violations(np.zeros((2, 4, 2)), np.zeros((3, 4, 2)))
    with pytest.raises(InputError, match="end"):
        checker.swept_free_xy([0.0, 0.0], [[1.0], [2.0]])
    with pytest.raises(InputError, match="platform"):
        checker.platform_violations([[1.0, 2.0]])
    with pytest.raises(InputError, match="platform"):
        checker.cable_violations(b, "abc")
    ctor = dict(bounds=BOUNDS, centers=[(1.0, 1.0)], radii=[0.3], heights=[1.0])
    for key, value, match in (("bounds", (0, 0, 1), "bounds"), ("bounds", (1, 0, 0, 1), "bounds"),
                              ("bounds", (0, 0, np.nan, 1), "bounds"), ("centers", [(1.0, 1.0, 1.0)], "centers"),
                              ("radii", [0.3, 0.2], "radii"), ("radii", [-0.3], "radii"), ("radii", [[0.3]], "radii"),
                              ("heights", [0.0], "heights"), ("heights", [], "heights"),
                              ("centers", [(np.inf, 1.0)], "centers")):
        kw = dict(ctor, **{key: value})
        with pytest.raises(InputError, match=match):
            CollisionChecker(kw["bounds"], kw["centers"], kw["radii"], kw["heights"])
    with pytest.raises(InputError, match="base_margin"):
        CollisionChecker(**ctor, base_margin=-0.1)
    with pytest.raises(InputError, match="names"):
        CollisionChecker(**ctor, names=["a", "b"])
    with pytest.raises(InputError, match="prune"):
        CollisionChecker(**ctor, prune="fast")
    with pytest.raises(InputError, match="robot"):
        CollisionChecker(**ctor, robot="MoPICK")
