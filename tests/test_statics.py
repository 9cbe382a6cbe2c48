"""Tests of ``mcdpr_ompl.statics`` against oracles that share no code with it.

Oracles (in ``tests/oracle.py``, written from the paper's definitions, eqs. 1-8, and ``statics.md``):

* tipping caps from eq. 5 literally: world-frame contact points, centre of gravity, weight and
  cable direction, 3-D cross products; the cap is -alpha/beta where beta > 0;
* a linear programme (``scipy.optimize.linprog``) that maximises the common tension margin s of
  tensions balancing every RWS vertex: s > 0 iff every vertex is inside the AWS (µ > 0);
* the convex hull (``scipy.spatial.ConvexHull``) of the 16 zonotope vertices: the signed distance
  min over RWS vertices and hull facets of the facet offsets, which is µ itself;
* a brute-force active-set enumeration of the minimum-distance-to-the-box-middle QP.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mcdpr_ompl import _kernels
from mcdpr_ompl.errors import InputError
from mcdpr_ompl.robot import Robot
from mcdpr_ompl.statics import (
    SMALL_BATCH,
    cable_vectors,
    capacity_margin,
    capacity_margin_dynamic,
    capacity_margin_wrench,
    capacity_margin_one,
    tension_caps_from_tipping,
    tension_distribution,
)
from oracle import (G, oracle_caps, oracle_closest_tensions, oracle_directions, oracle_hull_mu,
                    oracle_lp_margin, oracle_lp_support_mu, rws_vertices)

SQUARE = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])

DEFAULT = Robot()
# a robot that exercises every parameter: t_min > 0, unequal RWS half-widths, a triangular
# footprint with unequal edge distances, a heavier platform, another exit height
VARIANT = Robot(tension_min=1.0, tension_max=25.0, rws_half_width=(2.0, 0.5, 1.5),
                wheel_contacts=((0.25, -0.05), (-0.1, 0.2), (-0.15, -0.2)), platform_mass=1.5,
                base_mass=10.0, exit_height=1.4, base_com_height=0.4)
ROBOTS = {"default": DEFAULT, "variant": VARIANT}


# ---------------------------------------------------------------------------------- samples
def random_poses(rng, n):
    """Bases on a perturbed, scaled, turned square around the platform; random yaws and heights."""
    p = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(0.15, 1.1, n)])
    centre = p[:, :2] + rng.normal(0.0, 0.25, (n, 2))
    shape = SQUARE + rng.normal(0.0, 0.2, (n, 4, 2))
    ang = rng.uniform(-np.pi, np.pi, n)
    rot = np.stack([np.stack([np.cos(ang), -np.sin(ang)], -1), np.stack([np.sin(ang), np.cos(ang)], -1)], -2)
    shape = np.einsum("nij,nkj->nki", rot, shape)
    scale = rng.uniform(0.3, 2.5, n)
    b = np.empty((n, 4, 3))
    b[..., :2] = centre[:, None, :] + scale[:, None, None] * shape
    b[..., 2] = rng.uniform(-np.pi, np.pi, (n, 4))
    return b, p, centre, shape


def near_boundary_poses(rng, n, robot):
    """Poses close to µ = 0: bisect the scale of the base square, then step off by 1e-8..1e-2."""
    b, p, centre, shape = random_poses(rng, n)
    scales = np.linspace(0.2, 3.5, 23)

    def mu_at(scale):
        bb = b.copy()
        bb[..., :2] = centre[:, None, :] + scale[:, None, None] * shape
        return capacity_margin(bb, p, robot), bb

    grid = np.stack([mu_at(np.full(n, s))[0] for s in scales], axis=1)      # (n, S)
    change = np.sign(grid[:, :-1]) != np.sign(grid[:, 1:])
    has = change.any(axis=1)
    first = change.argmax(axis=1)
    lo, hi = scales[first][has], scales[first + 1][has]
    b, p, centre, shape = b[has], p[has], centre[has], shape[has]
    sign_lo = np.sign(grid[has][np.arange(len(p)), first[has]])
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        m, _ = mu_at(mid)
        same = np.sign(m) == sign_lo
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    step = rng.choice([-1.0, 1.0], len(p)) * 10.0 ** rng.uniform(-8, -2, len(p))
    _, bb = mu_at(0.5 * (lo + hi) * (1.0 + step))
    return bb, p


@pytest.fixture(scope="module", params=list(ROBOTS))
def lp_set(request):
    """About 3500 poses per robot (half near µ = 0) with µ and the LP margin."""
    robot = ROBOTS[request.param]
    rng = np.random.default_rng(20190701 + len(request.param))
    b1, p1, _, _ = random_poses(rng, 1500)
    b2, p2 = near_boundary_poses(rng, 2000, robot)
    b, p = np.concatenate([b1, b2]), np.concatenate([p1, p2])
    return robot, b, p, capacity_margin(b, p, robot), oracle_lp_margin(b, p, robot)


# ---------------------------------------------------------------------------------- µ vs LP
def test_mu_sign_agrees_with_lp(lp_set):
    robot, b, p, mu, s_lp = lp_set
    decided = np.abs(mu) > 1e-6
    assert decided.sum() > 2700
    assert (mu > 0).mean() > 0.3, "the sample must hold a good share of feasible poses"
    near = (np.abs(mu) < 1e-2) & decided
    assert near.sum() > 1000, "many poses must lie close to the boundary µ = 0"
    assert ((mu > 0) & near).sum() > 300 and ((mu < 0) & near).sum() > 300
    bad = decided & ((mu > 0) != (s_lp > 0))
    assert not bad.any(), (f"sign of µ disagrees with the LP at {np.flatnonzero(bad)[:5]}: "
                           f"µ={mu[bad][:5]}, s={s_lp[bad][:5]}")


def test_lp_margin_bounds_mu(lp_set):
    # Quantitative link between µ and the LP margin s*.  Shrinking (s > 0) or growing (s < 0) the
    # tension box by s moves the facet of normal n = u_j x u_k / |.| by s (|n.u_l| + |n.u_m|),
    # at most 2 |s|.  Hence µ > 0 gives s* >= min(µ / 2, min_j (c_j - t_min) / 2), and, when every
    # cap is above t_min, µ < 0 gives s* <= µ / 2.
    robot, b, p, mu, s_lp = lp_set
    half = 0.5 * (oracle_caps(b, p, robot) - robot.tension_min)
    pos = mu > 0
    assert (s_lp[pos] >= np.minimum(mu[pos] / 2.0, half[pos].min(1)) - 1e-8).all()
    neg = (mu < 0) & (half.min(1) >= 0)
    assert neg.sum() > 500
    assert (s_lp[neg] <= mu[neg] / 2.0 + 1e-8).all()


@pytest.mark.parametrize("name", list(ROBOTS))
def test_caps_match_eq5(name):
    robot = ROBOTS[name]
    rng = np.random.default_rng(5)
    b, p, _, _ = random_poses(rng, 2000)
    p[:100, 2] = robot.exit_height + rng.uniform(0.01, 1.0, 100)   # cables pointing down too
    got = tension_caps_from_tipping(b, p, robot)
    want = oracle_caps(b, p, robot)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10)
    assert (got < robot.tension_max).any(), "the sample must contain tipping-limited cables"
    # heading matters: turning a base changes its cap but not its cable
    b2 = b.copy()
    b2[:, 0, 2] += 0.5
    assert not np.allclose(tension_caps_from_tipping(b2, p, robot)[:, 0], got[:, 0])
    np.testing.assert_allclose(cable_vectors(b2, p, robot)[0], cable_vectors(b, p, robot)[0])


def test_cable_vectors_match_eq1():
    rng = np.random.default_rng(6)
    b, p, _, _ = random_poses(rng, 200)
    u, length = cable_vectors(b, p, VARIANT)
    a = np.concatenate([b[..., :2], np.full((200, 4, 1), VARIANT.exit_height)], axis=-1)
    np.testing.assert_allclose(length, np.linalg.norm(a - p[:, None], axis=-1), rtol=1e-14)
    np.testing.assert_allclose(u * length[..., None], a - p[:, None], atol=1e-13)


# ---------------------------------------------------------------------------------- µ vs hull
@pytest.mark.parametrize("name", list(ROBOTS))
def test_mu_equals_hull_distance(name):
    robot = ROBOTS[name]
    rng = np.random.default_rng(11)
    b, p, _, _ = random_poses(rng, 1200)
    caps = oracle_caps(b, p, robot)
    u = oracle_directions(b, p, robot)
    cross = np.stack([np.linalg.norm(np.cross(u[:, j], u[:, k]), axis=-1)
                      for j, k in itertools.combinations(range(4), 2)], 1)
    keep = ((caps - robot.tension_min).min(1) > 1e-2) & (cross.min(1) > 1e-2)
    mu = capacity_margin(b[keep], p[keep], robot)
    hull = np.array([oracle_hull_mu(bb, pp, robot) for bb, pp in zip(b[keep], p[keep])])
    assert keep.sum() > 800 and (mu > 0).sum() > 100 and (mu < 0).sum() > 100
    np.testing.assert_allclose(mu, hull, atol=1e-6, rtol=0)


# ---------------------------------------------------------------------------------- dynamic µ
def _dynamic_set(robot, n, seed):
    rng = np.random.default_rng(seed)
    b, p, _, _ = random_poses(rng, n)
    a = rng.normal(0.0, 1.5, (n, 3))                     # up to about 5 m/s^2 per axis
    caps = oracle_caps(b, p, robot)
    u = oracle_directions(b, p, robot)
    cross = np.stack([np.linalg.norm(np.cross(u[:, j], u[:, k]), axis=-1)
                      for j, k in itertools.combinations(range(4), 2)], 1)
    keep = ((caps - robot.tension_min).min(1) > 1e-2) & (cross.min(1) > 1e-2)
    return b[keep], p[keep], a[keep]


@pytest.mark.parametrize("name", list(ROBOTS))
def test_dynamic_mu_equals_the_hull_distance_of_the_shifted_wrench_set(name):
    robot = ROBOTS[name]
    b, p, a = _dynamic_set(robot, 3000, 17)
    mu = capacity_margin_dynamic(b, p, a, robot)
    hull = np.array([oracle_hull_mu(bb, pp, robot, accel=aa) for bb, pp, aa in zip(b, p, a)])
    assert len(b) >= 2000 and (mu > 0).sum() > 200 and (mu < 0).sum() > 200
    np.testing.assert_allclose(mu, hull, atol=1e-6, rtol=0)
    # the acceleration matters: µ at rest differs by more than the tolerance at most poses
    assert (np.abs(capacity_margin(b, p, robot) - mu) > 1e-3).mean() > 0.9


@pytest.mark.parametrize("name", list(ROBOTS))
def test_dynamic_mu_equals_the_lp_support_margin_of_the_shifted_wrench_set(name):
    robot = ROBOTS[name]
    b, p, a = _dynamic_set(robot, 3000, 29)
    mu = capacity_margin_dynamic(b, p, a, robot)
    assert len(b) >= 2000 and (mu > 0).sum() > 500 and (mu < 0).sum() > 500
    np.testing.assert_allclose(mu, oracle_lp_support_mu(b, p, robot, a), atol=1e-6, rtol=0)


def test_dynamic_mu_sign_agrees_with_the_lp_of_the_shifted_wrenches():
    b, p, a = _dynamic_set(DEFAULT, 1200, 23)
    mu = capacity_margin_dynamic(b, p, a, DEFAULT)
    s_lp = np.array([oracle_lp_margin(bb[None], pp[None], DEFAULT, wrenches=rws_vertices(DEFAULT, aa))[0]
                     for bb, pp, aa in zip(b[:400], p[:400], a[:400])])
    decided = np.abs(mu[:400]) > 1e-6
    assert ((mu[:400] > 0) == (s_lp > 0))[decided].all()


def test_dynamic_mu_at_rest_is_the_static_mu():
    rng = np.random.default_rng(5)
    b, p, _, _ = random_poses(rng, 2000)
    for robot in ROBOTS.values():
        np.testing.assert_array_equal(capacity_margin_dynamic(b, p, np.zeros(3), robot), capacity_margin(b, p, robot))
    # one pose: capacity_margin takes its scalar path (same maths, rounding may differ in the last bit)
    assert capacity_margin_dynamic(b[0], p[0], [0.0, 0.0, 0.0]) == pytest.approx(capacity_margin(b[0], p[0]), abs=1e-12)
    # a vertical acceleration a_z is the weight of a platform of mass m_p (1 + a_z / g)
    heavier = dataclasses.replace(DEFAULT, platform_mass=DEFAULT.platform_mass * (1.0 + 2.0 / G))
    np.testing.assert_allclose(capacity_margin_dynamic(b, p, [0.0, 0.0, 2.0], DEFAULT),
                               capacity_margin(b, p, heavier), atol=1e-9)


def test_mu_of_any_required_force_is_the_mu_of_that_platform_mass():
    rng = np.random.default_rng(8)
    b, p, _, _ = random_poses(rng, 1500)
    masses = rng.choice([0.5, 1.0, 2.5], size=len(b))
    force = np.zeros((len(b), 3))
    force[:, 2] = masses * G
    mu = capacity_margin_wrench(b, p, force, DEFAULT)
    for m in (0.5, 1.0, 2.5):
        rows = masses == m
        np.testing.assert_allclose(mu[rows], capacity_margin(b[rows], p[rows], dataclasses.replace(DEFAULT, platform_mass=m)),
                                   atol=1e-12, rtol=0)
    with pytest.raises(InputError, match="force"):
        capacity_margin_wrench(b, p, np.zeros((2, 3)))
    with pytest.raises(InputError, match="finite"):
        capacity_margin_wrench(b, p, [0.0, 0.0, np.inf])


def test_dynamic_mu_rejects_bad_accelerations():
    b, p, _, _ = random_poses(np.random.default_rng(1), 3)
    with pytest.raises(InputError, match="accel"):
        capacity_margin_dynamic(b, p, np.zeros((2, 3)))
    with pytest.raises(InputError, match="finite"):
        capacity_margin_dynamic(b, p, [0.0, np.nan, 0.0])


def test_reference_values():
    # statics.md, default robot, platform (0, 0, 0.75), bases at (-s,-s), (s,-s), (s,s), (-s,s)
    cases = [(0.75, (np.pi / 4, -np.pi / 4, np.pi / 4, -np.pi / 4), 7.040),
             (0.75, (0, 0, 0, 0), 4.384),
             (1.5, (0, 0, 0, 0), -2.932),
             (1.5, (np.pi / 4, -np.pi / 4, np.pi / 4, -np.pi / 4), 0.379)]
    for s, yaws, want in cases:
        bases = np.column_stack([s * SQUARE, yaws])
        assert capacity_margin(bases, [0, 0, 0.75]) == pytest.approx(want, abs=1e-3)
        assert capacity_margin_one(bases.tolist(), [0, 0, 0.75]) == pytest.approx(want, abs=1e-3)
    flat = np.column_stack([0.75 * SQUARE, np.zeros(4)])
    assert capacity_margin(flat, [0, 0, 1.2]) == pytest.approx(-10.81, abs=1e-3)


# ---------------------------------------------------------------------------------- batch / single
@pytest.mark.parametrize("name", list(ROBOTS))
def test_batch_equals_single(name):
    robot = ROBOTS[name]
    rng = np.random.default_rng(12)
    b, p, _, _ = random_poses(rng, 500)
    p[:20, 2] = robot.exit_height           # flat
    b[20:30, 1, :2] = b[20:30, 0, :2]       # two parallel cables
    b[30:35, :, :2] = b[30:35, :1, :2]      # all cables parallel
    p[35:40] = np.column_stack([b[35:40, 2, :2], np.full(5, robot.exit_height)])  # zero cable
    mu = capacity_margin(b, p, robot)
    one = np.array([capacity_margin_one(bb.tolist(), pp.tolist(), robot) for bb, pp in zip(b, p)])
    single = np.array([capacity_margin(bb, pp, robot) for bb, pp in zip(b, p)])
    assert mu.shape == (500,) and np.isfinite(mu).all()
    np.testing.assert_allclose(one, mu, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(single, one)
    assert isinstance(capacity_margin(b[0], p[0], robot), float)
    # any chunk boundary: a large batch (the numpy path) equals its pieces (the compiled kernel of
    # small batches, the same formula pose by pose: equal to rounding)
    big_b = np.concatenate([b] * 41)
    big_p = np.concatenate([p] * 41)
    assert big_p.shape[0] > SMALL_BATCH >= mu.shape[0]
    big = capacity_margin(big_b, big_p, robot)
    np.testing.assert_allclose(big, np.tile(mu, 41), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(big[:500], big[500:1000])


def test_the_compiled_small_batch_kernel_is_used():
    # numba is a dependency: small batches must not silently fall back to the numpy path
    assert _kernels.mu_small() is not None


@pytest.mark.parametrize("chunk", [1, 7, 100])
def test_small_batches_agree_with_the_lp_and_the_large_batch_path(lp_set, chunk):
    # lp_set's µ came from the numpy path (one batch of ~3500 poses); the same poses in small
    # batches go to the compiled kernel: same values to rounding, same signs as the LP oracle
    robot, b, p, mu, s_lp = lp_set
    assert p.shape[0] > SMALL_BATCH
    small = np.array([capacity_margin(b[i:i + chunk], p[i:i + chunk], robot)
                      for i in range(0, p.shape[0], chunk)], dtype=object)
    small = np.concatenate([np.atleast_1d(np.asarray(x, dtype=float)) for x in small])
    np.testing.assert_allclose(small, mu, rtol=0, atol=1e-9)
    decided = np.abs(small) > 1e-6
    assert not (decided & ((small > 0) != (s_lp > 0))).any()


@pytest.mark.parametrize("name", list(ROBOTS))
def test_small_batches_of_the_dynamic_margin_agree_with_the_large_batch_path(name):
    robot = ROBOTS[name]
    rng = np.random.default_rng(31)
    b, p, _, _ = random_poses(rng, 3000)
    acc = rng.normal(0.0, 1.5, (3000, 3))
    big = capacity_margin_dynamic(b, p, acc, robot)
    small = np.concatenate([capacity_margin_dynamic(b[i:i + 50], p[i:i + 50], acc[i:i + 50], robot)
                            for i in range(0, 3000, 50)])
    np.testing.assert_allclose(small, big, rtol=0, atol=1e-9)
    assert (big > 0).mean() > 0.1 and (big < 0).mean() > 0.1


def test_broadcasting_of_batch_axes():
    rng = np.random.default_rng(13)
    b, p, _, _ = random_poses(rng, 6)
    many_p = np.column_stack([rng.uniform(-0.5, 0.5, (5, 2)), rng.uniform(0.3, 1.0, 5)])
    got = capacity_margin(b[:, None], many_p[None, :])            # (6, 1, 4, 3) with (1, 5, 3)
    assert got.shape == (6, 5)
    for i in range(6):
        for k in range(5):
            assert got[i, k] == pytest.approx(capacity_margin_one(b[i].tolist(), many_p[k].tolist()), abs=1e-12)
    got2 = capacity_margin(b[0], many_p)                           # (4, 3) with (5, 3)
    np.testing.assert_allclose(got2, got[0], atol=1e-12)
    assert tension_caps_from_tipping(b[0], many_p).shape == (5, 4)
    u, length = cable_vectors(b[:, None], many_p)
    assert u.shape == (6, 5, 4, 3) and length.shape == (6, 5, 4)
    td = tension_distribution(b[:, None], many_p)
    assert td.tensions.shape == (6, 5, 4) and td.feasible.shape == (6, 5) and td.margin.shape == (6, 5)
    assert capacity_margin(np.empty((0, 4, 3)), np.empty((0, 3))).shape == (0,)


# ---------------------------------------------------------------------------------- symmetry
def _rotate_about_platform(bases, platform, angle):
    c, s = math.cos(angle), math.sin(angle)
    out = np.array(bases, float)
    dx, dy = out[:, 0] - platform[0], out[:, 1] - platform[1]
    out[:, 0] = platform[0] + c * dx - s * dy
    out[:, 1] = platform[1] + s * dx + c * dy
    out[:, 2] += angle
    return out


pose_strategy = st.tuples(
    st.lists(st.tuples(st.floats(-2.5, 2.5), st.floats(-2.5, 2.5), st.floats(-4.0, 4.0)), min_size=4, max_size=4),
    st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(0.1, 1.19)),
)


def _well_conditioned(bases, platform):
    """Every pair of cables exactly parallel or at least 1e-5 rad apart.

    Nearly parallel cables (|u_j x u_k| between PARALLEL_TOL = 1e-9 and ~1e-6) define facets whose
    normals carry a relative rounding error eps / |u_j x u_k|, so µ is only reproducible to about
    1e-16 * 10 N / |u_j x u_k| there; the invariances are checked where that is below 1e-9 N.
    """
    u = oracle_directions(bases[None], platform[None], DEFAULT)[0]
    cross = [np.linalg.norm(np.cross(u[j], u[k])) for j, k in itertools.combinations(range(4), 2)]
    return all(c == 0.0 or c > 1e-5 for c in cross)


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(pose_strategy, st.floats(-math.pi, math.pi), st.permutations(range(4)))
def test_rotation_about_vertical_axis_and_base_order(pose, angle, order):
    bases, platform = np.array(pose[0]), np.array(pose[1])
    assume(_well_conditioned(bases, platform))
    # a vertical RWS (no x, y half-width) is invariant under any rotation about z
    robot = Robot(rws_half_width=(0.0, 0.0, 1.0))
    mu = capacity_margin(bases, platform, robot)
    assert capacity_margin(_rotate_about_platform(bases, platform, angle), platform, robot) == pytest.approx(
        mu, abs=1e-9)
    # the default square RWS box is invariant under quarter turns
    mu0 = capacity_margin(bases, platform)
    quarter = round(angle / (math.pi / 2)) * (math.pi / 2)
    assert capacity_margin(_rotate_about_platform(bases, platform, quarter), platform) == pytest.approx(
        mu0, abs=1e-9)
    assert capacity_margin(bases[list(order)], platform) == pytest.approx(mu0, abs=1e-9)
    assert capacity_margin(bases[list(order)], platform, VARIANT) == pytest.approx(
        capacity_margin(bases, platform, VARIANT), abs=1e-9)


def test_rotation_changes_mu_with_a_square_rws():
    # guards the test above: the default box RWS is not invariant under a generic rotation
    bases = np.column_stack([0.75 * SQUARE, [0.3, -0.2, 1.0, 0.1]])
    platform = np.array([0.1, -0.05, 0.75])
    mu = capacity_margin(bases, platform)
    assert abs(capacity_margin(_rotate_about_platform(bases, platform, 0.3), platform) - mu) > 1e-3


# ---------------------------------------------------------------------------------- degenerate input
def test_parallel_cables_pair_is_skipped():
    rng = np.random.default_rng(21)
    b, p, _, _ = random_poses(rng, 400)
    b[:, 1, :2] = b[:, 0, :2]           # bases 0 and 1 on the same spot: identical cables
    mu = capacity_margin(b, p)
    assert np.isfinite(mu).all()
    caps = oracle_caps(b, p, DEFAULT)
    keep = (caps.min(1) > 1e-2) & (np.abs(mu) > 1e-3)
    hull = np.array([oracle_hull_mu(bb, pp, DEFAULT) for bb, pp in zip(b[keep], p[keep])])
    assert keep.sum() > 200 and (mu[keep] > 0).sum() > 20
    np.testing.assert_allclose(mu[keep], hull, atol=1e-6, rtol=0)
    # the exactly parallel pair must not produce a spurious 0 either
    bases = np.column_stack([0.75 * SQUARE, np.zeros(4)])
    bases[1, :2] = bases[0, :2]
    value = capacity_margin(bases, [0.0, 0.0, 0.75])
    assert abs(value) > 0.1
    assert value == pytest.approx(oracle_hull_mu(bases, np.array([0.0, 0.0, 0.75]), DEFAULT), abs=1e-6)


def test_cap_below_tension_min_is_infeasible():
    # light bases tip early: some caps fall below t_min, the tension box is empty for that cable
    robot = Robot(base_mass=2.0, tension_min=3.0, tension_max=20.0)
    rng = np.random.default_rng(24)
    b, p, _, _ = random_poses(rng, 1500)
    caps = oracle_caps(b, p, robot)
    worst = (caps - robot.tension_min).min(axis=1)
    bad = worst < 0
    assert 100 < bad.sum() < 1400
    mu = capacity_margin(b, p, robot)
    assert (mu[bad] <= worst[bad] + 1e-12).all() and (mu[bad] < 0).all()
    assert (oracle_lp_margin(b[bad][:100], p[bad][:100], robot) < 0).all()
    one = np.array([capacity_margin_one(bb.tolist(), pp.tolist(), robot) for bb, pp in zip(b, p)])
    np.testing.assert_allclose(mu, one, rtol=1e-12, atol=1e-12)
    td = tension_distribution(b[bad], p[bad], robot)
    assert not td.feasible.any() and (td.margin < 0).all()


@pytest.mark.parametrize("half_side, height, yaw0", [(0.5, 0.5, 0.0), (0.75, 0.75, 0.3), (0.4, 0.3, 0.6)])
def test_cap_below_tension_min_bounds_mu_even_when_the_rest_is_roomy(half_side, height, yaw0):
    # One base turned off the diagonal has a lower tipping cap than the other three; t_min is put
    # 0.1 N above it and the platform mass at the middle of the remaining box, so that the AWS of
    # the clipped box [t_min, max(c_j, t_min)] misses the RWS by less than 0.1 N. µ must still be
    # <= c_0 - t_min = -0.1 N (statics.md: a cap below t_min makes the pose infeasible).
    bases = np.column_stack([half_side * SQUARE, [yaw0, -np.pi / 4, np.pi / 4, -np.pi / 4]])
    platform = np.array([0.0, 0.0, height])
    caps = oracle_caps(bases[None], platform[None], Robot(tension_max=1000.0))[0]
    assert (caps[1:] - caps[0] > 3.0).all()
    tmin = caps[0] + 0.1
    clipped = np.maximum(caps, tmin)
    u = oracle_directions(bases[None], platform[None], DEFAULT)[0]
    mass = (u[:, 2] * 0.5 * (tmin + clipped)).sum() / G
    robot = Robot(tension_min=tmin, tension_max=1000.0, platform_mass=mass, rws_half_width=(0.05, 0.05, 0.05))
    assert oracle_hull_mu(bases, platform, robot, caps=clipped) > -0.1 + 1e-3
    assert capacity_margin(bases, platform, robot) <= -0.1 + 1e-9                  # single pose
    assert (capacity_margin(np.stack([bases] * 3), platform, robot) <= -0.1 + 1e-9).all()   # batch
    assert oracle_lp_margin(bases[None], platform[None], robot)[0] < 0


def test_all_cables_parallel_is_negative_and_finite():
    bases = np.array([[0.5, 0.5, 0.0], [0.5, 0.5, 1.0], [0.5, 0.5, 2.0], [0.5, 0.5, -1.0]])
    for platform in ([0.0, 0.0, 0.6], [0.5, 0.5, 0.3], [0.5, 0.5, 1.2], [0.0, 0.0, 1.2]):
        mu = capacity_margin(bases, platform)
        assert math.isfinite(mu) and mu < -0.5
        assert capacity_margin_one(bases.tolist(), platform) == pytest.approx(mu, abs=1e-12)


def test_platform_at_exit_height():
    # every cable horizontal: A lies in z = 0, the RWS needs m_p g +- dz upwards
    rng = np.random.default_rng(22)
    b, p, _, _ = random_poses(rng, 300)
    p[:, 2] = DEFAULT.exit_height
    np.testing.assert_allclose(capacity_margin(b, p), -(1.0 * G + 1.0), atol=1e-9)
    p[:, 2] = VARIANT.exit_height
    np.testing.assert_allclose(capacity_margin(b, p, VARIANT), -(1.5 * G + 1.5), atol=1e-9)


def test_platform_above_exit_points():
    rng = np.random.default_rng(23)
    b, p, _, _ = random_poses(rng, 300)
    p[:, 2] = DEFAULT.exit_height + rng.uniform(0.05, 1.0, 300)
    mu = capacity_margin(b, p)
    assert (mu < 0).all() and np.isfinite(mu).all()
    assert (oracle_lp_margin(b[:60], p[:60], DEFAULT) < 0).all()
    caps = oracle_caps(b, p, DEFAULT)
    u = oracle_directions(b, p, DEFAULT)
    cross = np.stack([np.linalg.norm(np.cross(u[:, j], u[:, k]), axis=-1)
                      for j, k in itertools.combinations(range(4), 2)], 1)
    keep = np.flatnonzero((caps.min(1) > 1e-2) & (cross.min(1) > 1e-2))[:100]
    hull = np.array([oracle_hull_mu(b[i], p[i], DEFAULT) for i in keep])
    np.testing.assert_allclose(mu[keep], hull, atol=1e-6, rtol=0)


def test_platform_on_an_exit_point():
    bases = np.column_stack([0.75 * SQUARE, [0.2, 0.0, -0.4, 1.0]])
    for j in range(4):
        platform = [bases[j, 0], bases[j, 1], 1.2]
        mu = capacity_margin(bases, platform)
        # the other three cables are horizontal: A is flat, as at exit height
        assert math.isfinite(mu) and mu == pytest.approx(-10.81, abs=1e-9)
        assert capacity_margin_one(bases.tolist(), platform) == pytest.approx(mu, abs=1e-12)
        u, length = cable_vectors(bases, platform)
        assert length[j] == 0.0 and (u[j] == 0.0).all() and np.isfinite(u).all()
        assert np.isfinite(tension_caps_from_tipping(bases, platform)).all()
        td = tension_distribution(bases, platform)
        assert not td.feasible and np.isfinite(td.tensions).all()


@pytest.mark.parametrize("func", [capacity_margin, tension_caps_from_tipping, cable_vectors, tension_distribution])
def test_bad_input_raises_input_error(func):
    good_b = np.column_stack([0.75 * SQUARE, np.zeros(4)])
    good_p = np.array([0.0, 0.0, 0.75])
    for bad, match in [(np.nan, "finite"), (np.inf, "finite"), (-np.inf, "finite")]:
        b = good_b.copy()
        b[2, 1] = bad
        with pytest.raises(InputError, match=f"bases.*{match}"):
            func(b, good_p)
        p = good_p.copy()
        p[2] = bad
        with pytest.raises(InputError, match=f"platform.*{match}"):
            func(good_b, p)
    for b, p, match in [(good_b[:3], good_p, r"bases: expected shape \(\.\.\., 4, 3\), got \(3, 3\)"),
                        (good_b[:, :2], good_p, r"bases: expected shape .*got \(4, 2\)"),
                        (good_b.ravel(), good_p, "bases: expected shape"),
                        (good_b, good_p[:2], r"platform: expected shape \(\.\.\., 3\), got \(2,\)"),
                        (good_b, 0.5, "platform: expected shape"),
                        (np.stack([good_b] * 5), np.stack([good_p] * 3), "do not broadcast"),
                        ("abc", good_p, "numeric"),
                        ([[1, 2, 3]] * 3 + [[1, 2]], good_p, "bases")]:
        with pytest.raises(InputError, match=match):
            func(b, p)
    assert issubclass(InputError, ValueError)


def test_bad_wrench_raises_input_error():
    good_b = np.column_stack([0.75 * SQUARE, np.zeros(4)])
    with pytest.raises(InputError, match="wrench.*finite"):
        tension_distribution(good_b, [0, 0, 0.75], wrench=[0.0, np.nan, 9.81])
    with pytest.raises(InputError, match="wrench: expected shape"):
        tension_distribution(good_b, [0, 0, 0.75], wrench=[0.0, 9.81])


def test_mu_is_never_nan_on_degenerate_grids():
    # platform exactly on base axes, at and around the exit height, bases coinciding
    xs = np.array([-0.75, 0.0, 0.75])
    rows = []
    for px, py, pz in itertools.product(xs, xs, [0.0, 0.6, 1.2 - 1e-12, 1.2, 1.2 + 1e-12, 2.0]):
        rows.append((px, py, pz))
    plat = np.array(rows)
    for bases in (np.column_stack([0.75 * SQUARE, np.zeros(4)]),
                  np.zeros((4, 3)),
                  np.array([[0.75, 0.75, 0.0]] * 2 + [[-0.75, -0.75, 1.0]] * 2)):
        mu = capacity_margin(bases, plat)
        assert np.isfinite(mu).all()
        one = [capacity_margin_one(bases.tolist(), pp.tolist()) for pp in plat]
        np.testing.assert_allclose(one, mu, atol=1e-9)


# ---------------------------------------------------------------------------------- tensions
@pytest.mark.parametrize("name", list(ROBOTS))
def test_tension_distribution_against_lp_and_qp(name):
    robot = ROBOTS[name]
    rng = np.random.default_rng(31)
    b, p, _, _ = random_poses(rng, 400)
    td = tension_distribution(b, p, robot)
    f0 = np.array([0.0, 0.0, robot.platform_mass * G])
    W = np.swapaxes(oracle_directions(b, p, robot), 1, 2)
    caps = oracle_caps(b, p, robot)
    np.testing.assert_allclose(td.caps, caps, rtol=1e-10, atol=1e-10)
    s_lp = oracle_lp_margin(b, p, robot, wrenches=f0)
    decided = np.abs(s_lp) > 1e-7
    assert decided.sum() > 380 and 50 < td.feasible.sum() < 390
    assert (td.feasible[decided] == (s_lp[decided] > 0)).all()
    # rank-3 W: the tensions balance the wrench exactly, feasible or not
    np.testing.assert_allclose(np.einsum("nij,nj->ni", W, td.tensions), np.broadcast_to(f0, (400, 3)), atol=1e-9)
    lo = np.full(4, robot.tension_min)
    for i in np.flatnonzero(td.feasible):
        t = td.tensions[i]
        assert (t >= robot.tension_min - 1e-9).all() and (t <= caps[i] + 1e-9).all()
        assert td.margin[i] == pytest.approx(np.minimum(t - robot.tension_min, caps[i] - t).min(), abs=1e-12)
        want = oracle_closest_tensions(W[i], f0, lo, caps[i])
        np.testing.assert_allclose(t, want, atol=1e-7)
    assert (td.margin[~td.feasible] < 0).all()


def test_tension_distribution_with_a_given_wrench():
    rng = np.random.default_rng(32)
    b, p, _, _ = random_poses(rng, 150)
    f = np.column_stack([rng.normal(0, 2, 150), rng.normal(0, 2, 150), rng.uniform(5, 15, 150)])
    td = tension_distribution(b, p, DEFAULT, wrench=f)
    W = np.swapaxes(oracle_directions(b, p, DEFAULT), 1, 2)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", W, td.tensions), f, atol=1e-9)
    s_lp = np.array([oracle_lp_margin(b[i:i + 1], p[i:i + 1], DEFAULT, wrenches=f[i])[0] for i in range(150)])
    decided = np.abs(s_lp) > 1e-7
    assert (td.feasible[decided] == (s_lp[decided] > 0)).all()
    assert 10 < td.feasible.sum() < 140
    caps = oracle_caps(b, p, DEFAULT)
    for i in np.flatnonzero(td.feasible)[:60]:
        want = oracle_closest_tensions(W[i], f[i], np.zeros(4), caps[i])
        np.testing.assert_allclose(td.tensions[i], want, atol=1e-7)


def test_tension_distribution_symmetric_pose_by_hand():
    # square of half-side s = 0.75, platform centred at z = 0.75: the four cables share the load,
    # t_j = m_p g / (4 u_z), u_z = 0.45 / sqrt(2 * 0.75^2 + 0.45^2)
    bases = np.column_stack([0.75 * SQUARE, np.full(4, np.pi / 4)])
    td = tension_distribution(bases, [0.0, 0.0, 0.75])
    uz = 0.45 / math.sqrt(2 * 0.75 ** 2 + 0.45 ** 2)
    np.testing.assert_allclose(td.tensions, np.full(4, 9.81 / (4 * uz)), atol=1e-9)
    assert bool(td.feasible)
