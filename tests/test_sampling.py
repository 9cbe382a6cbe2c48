"""Tests of the OMPL segment planner (mcdpr_ompl.sampling).

Validity here = a simple tall-pillar collision check written in this file (bases inside the
floor inset by base_radius, bases apart, base footprints and cables' floor projections clear of
the pillars) AND capacity margin µ > 0 from mcdpr_ompl.statics. The oracles use OMPL's own
``space.interpolate`` and per-state checks, or plain numpy geometry on the returned arrays.
Budgets are iteration counts (reproducible) and small.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from ompl import base as ob   # test oracle only: OMPL's own interpolation and distances

from mcdpr_ompl import sampling as S
from mcdpr_ompl.errors import InputError
from mcdpr_ompl.options import OmplOptions
from mcdpr_ompl.robot import Robot
from mcdpr_ompl.sampling import solve
from mcdpr_ompl.statics import capacity_margin
from mcdpr_ompl.task import Status

ROBOT = Robot()
BOUNDS = (0.0, 0.0, 4.0, 4.0)
Z_RANGE = (0.3, 1.0)
# base j at platform + s * SQUARE[j], heading towards / away from the platform (µ = 6.87 N at s=0.7)
SQUARE = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
YAWS = np.array([math.pi / 4, -math.pi / 4, math.pi / 4, -math.pi / 4])
BASE_TOL = 1e-9


def ompl(**fields) -> OmplOptions:
    """OmplOptions with the former plan_segment keyword defaults for the budget fields.

    The old ``plan_segment(problem, planner=..., ...)`` defaulted to ``iterations=None`` and
    ``improve_rounds=None`` (OmplOptions: 20000 and 0); the old ``time_limit=5.0`` default is
    passed to plan_segment explicitly at each call.
    """
    return OmplOptions(**{"iterations": None, "improve_rounds": None, **fields})


def make_checks(pillars=()):
    """valid_batch / mu_batch for tall pillars given as rows (cx, cy, radius)."""
    pil = np.asarray(pillars, dtype=float).reshape(-1, 3)
    xmin, ymin, xmax, ymax = BOUNDS
    rb = ROBOT.base_radius

    def mu_batch(bases, platform):
        return np.asarray(capacity_margin(bases, platform, ROBOT), dtype=float).reshape(-1)

    def collision_free(bases, platform):
        xy = np.asarray(bases, dtype=float)[..., :2]
        p = np.asarray(platform, dtype=float)
        ok = np.all((xy[..., 0] >= xmin + rb) & (xy[..., 0] <= xmax - rb)
                    & (xy[..., 1] >= ymin + rb) & (xy[..., 1] <= ymax - rb), axis=-1)
        d = np.linalg.norm(xy[..., :, None, :] - xy[..., None, :, :], axis=-1)
        iu = np.triu_indices(4, 1)
        ok &= np.all(d[..., iu[0], iu[1]] > 2 * rb, axis=-1)
        for cx, cy, r in pil:
            c = np.array([cx, cy])
            ok &= np.all(np.linalg.norm(xy - c, axis=-1) > r + rb, axis=-1)
            a = p[..., None, :2]
            ab = xy - a
            t = np.clip(np.sum((c - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-12), 0.0, 1.0)
            ok &= np.all(np.linalg.norm(a + t[..., None] * ab - c, axis=-1) > r, axis=-1)
        return ok

    def valid_batch(bases, platform):
        return collision_free(bases, platform) & (mu_batch(bases, platform) > 0.0)

    return valid_batch, mu_batch


def around(p, s=0.7):
    b = np.zeros((4, 3))
    b[:, :2] = np.asarray(p[:2]) + s * SQUARE
    b[:, 2] = YAWS
    return b


def make_problem(start_p=(1.5, 2.0, 0.75), goal_p=(2.5, 2.0, 0.75), pillars=(), sampler=None):
    valid_batch, mu_batch = make_checks(pillars)
    start_p = np.asarray(start_p, dtype=float)
    goal_p = np.asarray(goal_p, dtype=float)

    def goal_sampler(rng, n):
        s = rng.uniform(0.55, 0.9, size=(n, 1, 1))
        b = np.zeros((n, 4, 3))
        b[:, :, :2] = goal_p[:2] + s * SQUARE[None] + rng.normal(0.0, 0.05, size=(n, 4, 2))
        b[:, :, 2] = YAWS + rng.normal(0.0, 0.2, size=(n, 4))
        return b[valid_batch(b, np.broadcast_to(goal_p, (n, 3)))]

    return S.SegmentProblem(robot=ROBOT, bounds=BOUNDS, start_bases=around(start_p), start_platform=start_p,
                            goal_platform=goal_p, z_range=Z_RANGE, valid_batch=valid_batch, mu_batch=mu_batch,
                            goal_bases_sampler=sampler or goal_sampler)


# the pillar problem: the straight platform line crosses a pillar
PILLARS = ((2.0, 2.0, 0.2), (1.3, 3.2, 0.15), (2.8, 0.8, 0.15))


def pillar_problem():
    return make_problem(start_p=(1.0, 2.0, 0.75), goal_p=(3.0, 2.0, 0.75), pillars=PILLARS)


@pytest.fixture
def few_rounds(monkeypatch):
    """Two improvement rounds instead of IMPROVE_ROUNDS: same code path, faster tests."""
    monkeypatch.setattr(solve, "IMPROVE_ROUNDS", 2)


@pytest.fixture
def setup():
    problem = make_problem(pillars=((2.0, 3.1, 0.12),))
    st = solve._Setup(problem, base_model="reeds-shepp", turning_radius=0.3, objective="mu", mu_min=0.0,
                  goal_tolerance=0.02, rng=np.random.default_rng(0))
    yield problem, st
    st.release()


def new_state(st, bases, platform):
    s = st.si.allocState()
    S.arrays_to_state(bases, platform, s)
    return s


def oracle_motion(st, problem, a, b):
    """OMPL's own space.interpolate at the checking resolution, each state checked on its own.

    Returns (all states valid, list of µ, bases (m+1, 4, 3), platform (m+1, 3)).
    """
    space = st.space
    lengths = [space.getSubspace(j).distance(a[j], b[j]) for j in range(4)]
    dp = math.dist(a[4][0:3], b[4][0:3])
    m = max(1, math.ceil(max(max(lengths) / 0.05, dp / 0.02) * (1 + 1e-12)))
    tmp = st.si.allocState()
    bs, ps = [], []
    for k in range(m + 1):
        space.interpolate(a, b, k / m, tmp)
        bb, pp = S.states_to_arrays([tmp])
        bs.append(bb[0])
        ps.append(pp[0])
    bs, ps = np.array(bs), np.array(ps)
    each = [bool(problem.valid_batch(bs[k:k + 1], ps[k:k + 1])[0]) for k in range(m + 1)]
    mus = [float(problem.mu_batch(bs[k:k + 1], ps[k:k + 1])[0]) for k in range(m + 1)]
    return all(each), mus, bs, ps


# ------------------------------------------------------------------------------ conversion
def test_state_round_trip_exact_and_matches_ompl_accessors(setup):
    _, st = setup
    rng = np.random.default_rng(1)
    for _ in range(20):
        bases = np.column_stack([rng.uniform(0.3, 3.7, (4, 2)), rng.uniform(-3.1, 3.1, 4)])
        plat = rng.uniform([0.1, 0.1, 0.3], [3.9, 3.9, 1.0])
        s = new_state(st, bases, plat)
        b2, p2 = S.states_to_arrays([s])
        assert b2.shape == (1, 4, 3) and p2.shape == (1, 3)
        np.testing.assert_array_equal(b2[0], bases)
        np.testing.assert_array_equal(p2[0], plat)
        # independent read-back through OMPL's accessors
        assert s[2].getX() == bases[2, 0] and s[3].getYaw() == bases[3, 2] and s[4][2] == plat[2]
        assert st.si.distance(s, s) == 0.0


def test_round_trip_wraps_yaw_and_rejects_bad_shapes(setup):
    _, st = setup
    bases = around((2.0, 2.0))
    bases[1, 2] = 1.5 * math.pi
    s = new_state(st, bases, [2.0, 2.0, 0.7])
    b2, _ = S.states_to_arrays([s])
    assert b2[0, 1, 2] == pytest.approx(-0.5 * math.pi, abs=1e-12)
    with pytest.raises(InputError, match="expected bases"):
        S.arrays_to_state(np.zeros((3, 3)), [0, 0, 0], s)
    with pytest.raises(InputError, match="finite"):
        S.arrays_to_state(np.full((4, 3), np.nan), [0, 0, 0], s)


def test_space_distance_is_mean_base_length_plus_platform(setup):
    _, st = setup
    a = new_state(st, around((1.5, 2.0)), [1.5, 2.0, 0.75])
    bases = around((1.5, 2.0))
    bases[:, 0] += 0.4 * np.cos(YAWS)        # every base drives 0.4 m straight along its heading
    bases[:, 1] += 0.4 * np.sin(YAWS)
    b = new_state(st, bases, [1.5, 2.3, 0.75])
    assert st.si.distance(a, b) == pytest.approx(0.4 + 0.3, abs=1e-9)


# ------------------------------------------------------------------------------ motion validation
def random_motion_pairs(st, n, rng):
    base = around((1.5, 2.0))
    plat = np.array([1.5, 2.0, 0.75])
    out = []
    for _ in range(n):
        b1 = base + np.column_stack([rng.normal(0, 0.1, (4, 2)), rng.normal(0, 0.2, 4)])
        b2 = base + np.column_stack([rng.normal(0, 0.4, (4, 2)), rng.normal(0, 0.8, 4)])
        p1 = plat + rng.normal(0, [0.1, 0.1, 0.05])
        p2 = plat + rng.normal(0, [0.4, 0.4, 0.1])
        p1[2] = np.clip(p1[2], *Z_RANGE)
        p2[2] = np.clip(p2[2], *Z_RANGE)
        out.append((new_state(st, b1, p1), new_state(st, b2, p2)))
    return out


def test_batched_motion_validator_agrees_with_per_state_interpolation(setup):
    problem, st = setup
    rng = np.random.default_rng(7)
    outcomes = []
    for a, b in random_motion_pairs(st, 150, rng):
        if not (st.checker.isValid(a) and st.checker.isValid(b)):
            continue
        expected, _, _, _ = oracle_motion(st, problem, a, b)
        assert st.validator.checkMotion(a, b) is expected
        assert st.si.checkMotion(a, b) is expected         # the C++ side uses the Python validator
        outcomes.append(expected)
    assert len(outcomes) >= 10 and any(outcomes) and not all(outcomes)


def test_motion_crossing_an_obstacle_is_rejected_though_both_ends_are_valid():
    # base 0 (heading across its cable) reverses 0.6 m straight; a thin pillar stands half way
    start = around((1.5, 2.0))
    start[0, 2] = 3 * math.pi / 4            # square footprint: same tipping caps as pi/4
    end = start.copy()
    end[0, :2] -= 0.6 * np.array([math.cos(start[0, 2]), math.sin(start[0, 2])])
    mid = 0.5 * (start[0, :2] + end[0, :2])
    problem = dataclasses.replace(make_problem(pillars=((mid[0], mid[1], 0.03),)), start_bases=start)
    st = solve._Setup(problem, base_model="reeds-shepp", turning_radius=0.3, objective="mu", mu_min=0.0,
                  goal_tolerance=0.02, rng=np.random.default_rng(0))
    try:
        plat = np.array([1.5, 2.0, 0.75])
        # both end poses clear the pillar (0.3 m > 0.03 + 0.25 m) and have µ > 0
        assert problem.valid_batch(np.stack([start, end]), np.stack([plat, plat])).all()
        a, b = new_state(st, start, plat), new_state(st, end, plat)
        expected, _, bs, _ = oracle_motion(st, problem, a, b)
        assert expected is False
        assert st.validator.checkMotion(a, b) is False
        # the interpolation really is the straight reverse drive through the pillar
        assert np.min(np.linalg.norm(bs[:, 0, :2] - mid, axis=1)) < 0.03
        rel = bs[:, 0, :2] - start[0, :2]
        line = end[0, :2] - start[0, :2]
        assert np.abs(rel[:, 0] * line[1] - rel[:, 1] * line[0]).max() < 1e-9
    finally:
        st.release()


# ------------------------------------------------------------------------------ objectives
def test_min_mu_objective_arithmetic(setup):
    problem, st = setup
    obj = st.obj
    C = ob.Cost
    assert obj.combineCosts(C(3.0), C(5.0)).value() == 3.0
    assert obj.combineCosts(C(-1.0), C(2.0)).value() == -1.0
    assert obj.isCostBetterThan(C(5.0), C(3.0)) is True
    assert obj.isCostBetterThan(C(3.0), C(5.0)) is False
    assert obj.isCostBetterThan(C(3.0), C(3.0)) is False
    assert obj.identityCost().value() == math.inf
    assert obj.infiniteCost().value() == -math.inf
    assert obj.combineCosts(obj.identityCost(), C(2.5)).value() == 2.5
    assert obj.isCostBetterThan(C(0.1), obj.infiniteCost()) is True
    assert obj.isSatisfied(C(1e6)) is False                  # optimising planners use the whole budget
    s = st.start
    assert obj.stateCost(s).value() == pytest.approx(float(problem.mu_batch(problem.start_bases[None],
                                                                             problem.start_platform[None])[0]))


def test_min_mu_motion_cost_is_min_over_interpolated_states(setup):
    problem, st = setup
    rng = np.random.default_rng(3)
    n_valid = n_invalid = 0
    for a, b in random_motion_pairs(st, 30, rng):
        valid, mus, _, _ = oracle_motion(st, problem, a, b)
        cost = st.obj.motionCost(a, b).value()
        if valid:
            assert cost == pytest.approx(min(mus), abs=1e-12)
            assert cost <= min(mus[0], mus[-1]) + 1e-12
            n_valid += 1
        else:
            assert cost == -math.inf
            n_invalid += 1
    assert n_valid >= 3 and n_invalid >= 3


@pytest.mark.parametrize("objective", ["length", "mu+length"])
def test_additive_objectives_motion_cost(objective):
    problem = make_problem()
    st = solve._Setup(problem, base_model="reeds-shepp", turning_radius=0.3, objective=objective, mu_min=0.5,
                  goal_tolerance=0.02, rng=np.random.default_rng(0))
    try:
        bases = around((1.5, 2.0))
        bases[:, 0] += 0.1
        b = new_state(st, bases, [1.6, 2.0, 0.75])
        a = st.start
        valid, mus, _, _ = oracle_motion(st, problem, a, b)
        assert valid
        d = st.si.distance(a, b)
        expected = d if objective == "length" else d * (1.0 + math.exp(-(min(mus) - 0.5) / 2.0))
        assert st.obj.motionCost(a, b).value() == pytest.approx(expected, rel=1e-12)
        assert st.obj.combineCosts(ob.Cost(1.0), ob.Cost(2.0)).value() == 3.0
        assert st.obj.isCostBetterThan(ob.Cost(1.0), ob.Cost(2.0)) is True
    finally:
        st.release()


# ------------------------------------------------------------------------------ goal
def test_goal_sampler_only_produces_valid_goal_states(setup):
    problem, st = setup
    gp = problem.goal_platform
    assert 1 <= len(st.pool) <= S.GOAL_POOL_SIZE
    assert st.goal.maxSampleCount() == len(st.pool)
    s = st.si.allocState()
    for _ in range(2 * len(st.pool)):
        st.goal.sampleGoal(s)
        bases, plat = S.states_to_arrays([s])
        np.testing.assert_array_equal(plat[0], gp)
        assert problem.valid_batch(bases, plat)[0]
        assert st.checker.isValid(s)
        assert st.goal.distanceGoal(s) == 0.0 and st.goal.isSatisfied(s)
    far = new_state(st, around((2.5, 2.0)), gp + [0.0, 0.03, 0.0])
    assert st.goal.distanceGoal(far) == pytest.approx(0.03)
    assert not st.goal.isSatisfied(far)


def test_goal_pool_drops_invalid_placements_from_the_sampler():
    valid_batch, _ = make_checks()
    gp = np.array([2.5, 2.0, 0.75])

    def sloppy(rng, n):          # every second placement is invalid (all bases on one spot)
        good = np.repeat(around(gp)[None], n, axis=0)
        good[:, :, :2] += rng.normal(0.0, 0.03, size=(n, 4, 2))
        good[1::2] = [[2.5, 2.0, 0.0]] * 4
        return good

    problem = make_problem(sampler=sloppy)
    st = solve._Setup(problem, base_model="reeds-shepp", turning_radius=0.3, objective="mu", mu_min=0.0,
                  goal_tolerance=0.02, rng=np.random.default_rng(0))
    try:
        assert len(st.pool) == S.GOAL_POOL_SIZE
        assert valid_batch(st.pool, np.broadcast_to(gp, (len(st.pool), 3))).all()
    finally:
        st.release()


def test_no_goal_placement_is_a_failed_result():
    problem = make_problem(sampler=lambda rng, n: np.zeros((0, 4, 3)))
    r = S.plan_segment(problem, ompl(planner="RRTConnect", iterations=10), time_limit=5.0)
    assert isinstance(r, S.SegmentResult)
    assert r.status is Status.FAILED and not r.solved
    assert r.bases is None and r.platform is None
    assert "goal base placement" in r.message
    assert "goal_bases_sampler" in r.reason


def test_setup_without_a_goal_placement_raises_no_goal_and_keeps_nothing():
    problem = make_problem(sampler=lambda rng, n: np.zeros((0, 4, 3)))
    with pytest.raises(solve._NoGoal):
        solve._Setup(problem, base_model="reeds-shepp", turning_radius=0.3, objective="mu", mu_min=0.0,
                     goal_tolerance=0.02, rng=np.random.default_rng(0))


# ------------------------------------------------------------------------------ refusals
@pytest.mark.parametrize("planner, base_model, objective, match", [
    ("AORRTC", "dubins", "mu", "AORRTC"),
    ("AORRTC", "reeds-shepp", "length", "zero-length"),
    ("PRM", "reeds-shepp", "mu", "thread"),
    ("PRMstar", "reeds-shepp", "mu", "thread"),
    ("KPIECE1", "reeds-shepp", "mu", "last valid state"),
    ("FMT", "reeds-shepp", "mu", "time limit"),
    ("ABITstar", "reeds-shepp", "mu", "not in the ompl"),
    ("NoSuchPlanner", "reeds-shepp", "mu", "unknown planner"),
    ("RRTstar", "holonomic", "mu", "unknown base_model"),
    ("RRTstar", "dubins", "clearance", "unknown objective"),
])
def test_unsupported_combinations_are_refused(planner, base_model, objective, match):
    with pytest.raises(InputError, match=match):
        S.check_combination(planner, base_model, objective)
    # the options refuse before anything is built (AORRTC on Dubins would segfault the process):
    # plan_segment only takes a checked OmplOptions
    with pytest.raises(InputError, match=match):
        OmplOptions(planner=planner, base_model=base_model, objective=objective, iterations=5)


def test_plan_segment_takes_only_checked_options():
    for bad in ({"planner": "AORRTC", "base_model": "dubins"}, "RRTConnect", None):
        with pytest.raises(InputError, match="OmplOptions"):
            S.plan_segment(make_problem(), bad, time_limit=5.0)


@pytest.mark.parametrize("fields, match", [
    (dict(iterations=0), "iterations"),
    (dict(iterations=2.5), "iterations"),
    (dict(turning_radius=0.0), "turning_radius"),
    (dict(turning_radius=0.01), "turning_radius"),
    (dict(goal_tolerance=-1.0), "goal_tolerance"),
    (dict(goal_tolerance=0.0), "goal_tolerance"),
    (dict(time_limit=-1.0), "time_limit"),
    (dict(time_limit=0.0), "time_limit"),
    (dict(improve_rounds=-1), "improve_rounds"),
    (dict(simplify="yes"), "simplify"),
    (dict(direct=1), "direct"),
])
def test_bad_option_fields_raise_input_error(fields, match):
    with pytest.raises(InputError, match=rf"planner\.ompl\.{match}"):
        ompl(planner="RRTConnect", **fields)


@pytest.mark.parametrize("fields, kwargs, match", [
    (dict(iterations=None), dict(time_limit=None), "budget"),
    (dict(iterations=10), dict(time_limit=-1.0), "time_limit"),
    (dict(iterations=10), dict(time_limit=math.inf), "time_limit"),
    (dict(iterations=10), dict(seed=-1), "seed"),
    (dict(iterations=10), dict(seed=1.5), "seed"),
    (dict(iterations=10), dict(mu_min=math.nan), "mu_min"),
    (dict(iterations=10), dict(first_solution_share=0.0), "first_solution_share"),
    (dict(iterations=10), dict(first_solution_share=1.5), "first_solution_share"),
    (dict(iterations=10), dict(first_solution_share=True), "first_solution_share"),
])
def test_bad_plan_segment_arguments_raise_input_error(fields, kwargs, match):
    with pytest.raises(InputError, match=match):
        S.plan_segment(make_problem(), ompl(planner="RRTConnect", **fields), **{"time_limit": 5.0, **kwargs})


def test_invalid_start_or_bad_shapes_raise_input_error():
    problem = make_problem()
    opts = ompl(planner="RRTConnect", iterations=5)
    bad = dataclasses.replace(problem, start_bases=around((1.5, 2.0), 0.1))   # bases overlap
    with pytest.raises(InputError, match="not a valid state"):
        S.plan_segment(bad, opts, time_limit=5.0)
    for margin in (-0.1, math.nan, "1 m"):
        with pytest.raises(InputError, match="base_margin"):
            S.plan_segment(dataclasses.replace(problem, base_margin=margin), opts, time_limit=5.0)
    bad = dataclasses.replace(problem, start_bases=np.zeros((3, 3)))
    with pytest.raises(InputError, match=r"\(4, 3\)"):
        S.plan_segment(bad, opts, time_limit=5.0)
    bad = dataclasses.replace(problem, goal_platform=np.array([2.5, 2.0, 1.5]))
    with pytest.raises(InputError, match="outside"):
        S.plan_segment(bad, opts, time_limit=5.0)


def test_budget_too_small_is_a_failed_result():
    r = S.plan_segment(pillar_problem(), ompl(planner="RRTstar", iterations=3), time_limit=30.0)
    assert r.status is Status.FAILED and not r.solved
    assert r.bases is None and r.platform is None
    assert "no exact solution" in r.message and "3 iterations" in r.message
    assert "RRTstar" in r.reason


# ------------------------------------------------------------------------------ solving
def heading_rule_violations(bases, max_deg=10.0):
    """Steps whose motion direction is more than max_deg off the base's mean heading line."""
    d = np.diff(bases[:, :, :2], axis=0)                                    # (K-1, 4, 2)
    dist = np.linalg.norm(d, axis=-1)
    mean_yaw = bases[:-1, :, 2] + 0.5 * np.diff(bases[:, :, 2], axis=0)    # yaw is continuous
    ang = np.arctan2(d[..., 1], d[..., 0]) - mean_yaw
    off = np.abs((ang + math.pi / 2) % math.pi - math.pi / 2)               # line, either direction
    return int(np.sum((dist > 1e-9) & (off > math.radians(max_deg))))


def check_result(problem, result):
    assert result.solved and result.status is Status.SOLVED, result.message
    b, p = result.bases, result.platform
    assert b.ndim == 3 and b.shape[1:] == (4, 3) and p.shape == (len(b), 3) and len(b) >= 2
    np.testing.assert_array_equal(b[0], problem.start_bases)
    np.testing.assert_array_equal(p[0], problem.start_platform)
    np.testing.assert_array_equal(p[-1], problem.goal_platform)
    assert problem.valid_batch(b, p).all()
    assert np.linalg.norm(np.diff(b[:, :, :2], axis=0), axis=-1).max() <= S.BASE_STEP + BASE_TOL
    assert np.linalg.norm(np.diff(p, axis=0), axis=-1).max() <= S.PLATFORM_STEP + BASE_TOL
    # yaw continuous: no step larger than BASE_STEP / turning radius
    assert np.abs(np.diff(b[:, :, 2], axis=0)).max() <= S.BASE_STEP / 0.3 + 1e-6
    assert heading_rule_violations(b) == 0
    assert result.stats["mu_min"] == pytest.approx(problem.mu_batch(b, p).min())
    edges = result.stats["tree_edges"]
    assert len(edges) <= S.MAX_TREE_EDGES
    assert all(len(e) == 2 and len(e[0]) == 3 for e in edges)


@pytest.mark.parametrize("planner, iterations", [("RRTConnect", 2000), ("RRTstar", 150)])
def test_open_floor_problem_is_solved_densely_and_validly(planner, iterations, few_rounds):
    problem = make_problem()
    r = S.plan_segment(problem, ompl(planner=planner, iterations=iterations), time_limit=60.0, seed=2)
    check_result(problem, r)
    st = r.stats
    assert st["planner"] == planner and st["exact"] is True
    assert st["mu_min"] > 0.0
    if planner == "RRTstar":
        assert st["stopped_by"] == "iterations" and st["iterations"] == iterations
        assert st["best_cost"] and all(c > 0.0 for _, c in st["best_cost"])
        # the recorded best cost (min µ) never gets worse
        costs = [c for _, c in st["best_cost"]]
        assert all(c2 >= c1 - 1e-9 for c1, c2 in zip(costs, costs[1:]))


def test_dubins_bases_only_drive_forward(few_rounds):
    problem = make_problem()
    r = S.plan_segment(problem, ompl(planner="RRTConnect", base_model="dubins", iterations=3000), time_limit=60.0,
                       seed=1)
    check_result(problem, r)
    d = np.diff(r.bases[:, :, :2], axis=0)
    heading = np.stack([np.cos(r.bases[:-1, :, 2]), np.sin(r.bases[:-1, :, 2])], axis=-1)
    along = np.sum(d * heading, axis=-1)
    assert along.min() >= -1e-9                     # never backwards
    assert np.sum(along > 1e-6) > 0


def test_same_seed_same_arrays_different_seed_different_arrays(few_rounds):
    problem = make_problem()
    opts = ompl(planner="RRTstar", iterations=120)
    r1 = S.plan_segment(problem, opts, seed=5, time_limit=60.0)
    r2 = S.plan_segment(problem, opts, seed=5, time_limit=60.0)
    r3 = S.plan_segment(problem, opts, seed=6, time_limit=60.0)
    assert r1.solved and r2.solved and r3.solved
    np.testing.assert_array_equal(r1.bases, r2.bases)
    np.testing.assert_array_equal(r1.platform, r2.platform)
    assert r1.stats["iterations"] == r2.stats["iterations"] == 120
    assert r1.bases.shape != r3.bases.shape or not np.array_equal(r1.bases, r3.bases)


def test_simplification_never_lowers_the_minimum_mu(few_rounds):
    problem = make_problem(pillars=((2.0, 3.1, 0.12),))
    kw = dict(time_limit=60.0, seed=3)
    raw = S.plan_segment(problem, ompl(planner="RRTConnect", iterations=2000, simplify=False), **kw)
    improved = S.plan_segment(problem, ompl(planner="RRTConnect", iterations=2000, simplify=True), **kw)
    check_result(problem, raw)
    check_result(problem, improved)
    assert raw.stats["simplified"] is False
    assert improved.stats["mu_min"] >= raw.stats["mu_min"] - 1e-9


def test_wall_clock_budget_solves_and_keeps_the_output_rules():
    problem = make_problem()
    r = S.plan_segment(problem, ompl(planner="RRTConnect"), time_limit=1.0, seed=4)
    check_result(problem, r)
    assert r.stats["stopped_by"] == "planner"       # RRTConnect ends at its first solution


@pytest.mark.parametrize("seed", [0, 1])
def test_loose_goal_tolerance_path_is_closed_exactly_on_the_goal(seed, few_rounds):
    # with a 0.15 m tolerance RRT stops short of the goal platform: the end must be closed
    problem = make_problem()
    r = S.plan_segment(problem, ompl(planner="RRT", iterations=300, goal_tolerance=0.15, direct=False),
                       time_limit=60.0, seed=seed)
    assert r.stats["goal_closing"] != "none" and not r.stats["direct"]
    check_result(problem, r)


def test_direct_motion_is_taken_when_valid_and_only_by_first_solution_planners(few_rounds):
    # open floor, 1 m: the single motion from the start to a pooled goal state is valid
    problem = make_problem()
    r = S.plan_segment(problem, ompl(planner="RRTConnect", iterations=2000), seed=3, time_limit=5.0)
    assert r.stats["direct"] and r.stats["iterations"] == 0
    check_result(problem, r)
    searched = S.plan_segment(problem, ompl(planner="RRTConnect", iterations=2000, direct=False), seed=3,
                              time_limit=5.0)
    assert not searched.stats["direct"] and searched.stats["iterations"] > 0
    check_result(problem, searched)
    # an optimising planner spends its budget: it never takes the shortcut
    opt = S.plan_segment(problem, ompl(planner="RRTstar", iterations=300), seed=3, time_limit=5.0)
    assert not opt.stats["direct"] and opt.stats["iterations"] >= 300



def test_an_anytime_planner_stops_when_its_best_cost_stalls_reproducibly(few_rounds):
    problem = make_problem()
    stalled = S.plan_segment(problem, ompl(planner="RRTstar", iterations=1500, stall_iterations=100), seed=2,
                             time_limit=60.0)
    again = S.plan_segment(problem, ompl(planner="RRTstar", iterations=1500, stall_iterations=100), seed=2,
                           time_limit=60.0)
    full = S.plan_segment(problem, ompl(planner="RRTstar", iterations=1500, stall_iterations=0), seed=2,
                          time_limit=60.0)
    check_result(problem, stalled)
    assert stalled.stats["stopped_by"] == "stall" and 100 <= stalled.stats["iterations"] < 1500
    assert full.stats["stopped_by"] == "iterations" and full.stats["iterations"] == 1500
    np.testing.assert_array_equal(stalled.bases, again.bases)
    # it stopped 100 iterations after its last improvement: the whole budget finds a cost at least as good
    assert full.stats["mu_min"] >= stalled.stats["mu_min"] - 1e-9 or full.stats["best_cost"][-1][1] >= \
        stalled.stats["best_cost"][-1][1] - 1e-9


def test_an_anytime_planner_without_a_solution_gives_up_at_its_first_solution_deadline(few_rounds):
    """With ``first_solution_share``, an optimising planner that has no solution after that share of
    its iteration budget stops there (failed, reproducibly); one that has a solution by then runs on
    exactly as without the deadline."""
    wall = [(2.05, 0.15 * k, 0.08) for k in range(28)]        # pillars across the floor at x = 2.05
    walled = make_problem(start_p=(1.0, 2.0, 0.75), goal_p=(3.05, 2.0, 0.75), pillars=wall)
    opts = ompl(planner="RRTstar", iterations=1200, stall_iterations=0)
    full = S.plan_segment(walled, opts, seed=4, time_limit=60.0)
    early = S.plan_segment(walled, opts, seed=4, time_limit=60.0, first_solution_share=0.25)
    assert not full.solved and not early.solved
    assert full.stats["iterations"] == 1200 and "1200 iterations" in full.message
    assert early.stats["iterations"] == 300 and "first-solution deadline" in early.message
    # an open floor: the first solution comes well before the deadline, which then changes nothing
    problem = make_problem()
    opts = ompl(planner="RRTstar", iterations=1500, stall_iterations=0)
    free = S.plan_segment(problem, opts, seed=2, time_limit=60.0)
    held = S.plan_segment(problem, opts, seed=2, time_limit=60.0, first_solution_share=0.25)
    assert held.stats["stopped_by"] == "iterations" and held.stats["iterations"] == 1500
    np.testing.assert_array_equal(free.bases, held.bases)


def test_a_segment_start_inside_the_sampling_margin_is_planned_without_it():
    """The sampling planner keeps 5 mm more base clearance than the segment's own; a segment that
    starts closer (where greedy or a try at another clearance left the bases) is sampled without
    those 5 mm, on every segment (the check used to run on a planner's first segment only: the
    sampling planner with seed 2 on hard/large_robot_b stopped with an InputError there). A start that
    breaks the try's own clearance fails the try with its reason."""
    import time
    from mcdpr_ompl import CollisionChecker, PlanOptions, parse_scene
    from mcdpr_ompl.sampling.planner import OMPL_BASE_MARGIN, OmplSegmentPlanner
    from mcdpr_ompl.task import SegmentTask

    rb, c = ROBOT.base_radius, 0.03

    def scene_with_gap(gap):
        return parse_scene(f"""
name = "gap"
[floor]
bounds = [0.0, 0.0, 6.0, 6.0]
[[obstacles]]
name = "block"
center = [{1.0 - rb - 0.3 - gap}, 1.0]
radius = 0.3
height = 0.5
[[waypoints]]
position = [2.0, 2.0, 0.8]
[[waypoints]]
position = [2.5, 2.0, 0.8]
""")

    def square(p):
        b = np.zeros((4, 3))
        b[:, :2] = np.asarray(p[:2]) + SQUARE
        b[:, 2] = YAWS
        return b

    far, p_far = np.array([4.0, 4.0, 0.8]), np.array([4.3, 4.0, 0.8])
    p0, p1 = np.array([2.0, 2.0, 0.8]), np.array([2.5, 2.0, 0.8])
    opts = PlanOptions(planner="ompl", clearance=c, seed=1, timings=False, ompl={"iterations": 3000})
    for gap, solvable in ((c + OMPL_BASE_MARGIN / 2, True), (c - 0.01, False)):
        scene = scene_with_gap(gap)
        planner = OmplSegmentPlanner(scene, opts, CollisionChecker.from_scene(scene))
        first = planner.plan(SegmentTask(0, square(far), far, p_far, scene, opts, time.perf_counter))
        assert first.solved
        out = planner.plan(SegmentTask(1, square(p0), p0, p1, scene, opts, time.perf_counter))
        if solvable:
            assert out.solved
            centre = np.array([1.0 - rb - 0.3 - gap, 1.0])
            gaps = np.linalg.norm(out.bases[:, :, :2] - centre, axis=-1) - 0.3 - rb
            assert gaps.min() >= c - 1e-9                         # the segment's own clearance holds
        else:
            assert not out.solved and out.reason == "start not valid for the try"
            assert "clearance of 0.03 m" in out.message


def open_segment(x1: float):
    """An open 6 m x 6 m scene with one segment from (2, 2, 0.8) to (x1, 2, 0.8) -> (scene, the bases
    (4, 3) at 0.7 m around the start, p0, p1)."""
    from mcdpr_ompl import parse_scene
    scene = parse_scene(f"""
name = "open"
[floor]
bounds = [0.0, 0.0, 6.0, 6.0]
[[waypoints]]
position = [2.0, 2.0, 0.8]
[[waypoints]]
position = [{x1}, 2.0, 0.8]
""")
    return scene, around(np.array([2.0, 2.0])), np.array([2.0, 2.0, 0.8]), np.array([x1, 2.0, 0.8])


def test_an_optimising_planner_without_a_first_solution_in_its_share_hands_the_sub_problem_to_rrtconnect(monkeypatch):
    """Where an anytime planner finds no solution for a sub-problem within its share of the segment's
    time, RRTConnect plans that sub-problem (stopping at its first solution) and the segment goes on
    with the anytime planner; the record counts the hand-overs. A first-solution planner that fails
    is not handed over (its sub-problem is halved, as before)."""
    import time
    from mcdpr_ompl import CollisionChecker, PlanOptions
    from mcdpr_ompl.sampling import planner as P
    from mcdpr_ompl.sampling.solve import SegmentResult
    from mcdpr_ompl.task import SegmentTask

    scene, b, p0, p1 = open_segment(3.2)
    real, calls = P.plan_segment, []

    def anytime_never_solves(problem, o, *, seed, mu_min, time_limit=None, first_solution_share=None):
        calls.append((o.planner, time_limit, first_solution_share))
        if o.planner == "RRTstar":
            return SegmentResult.failed("stand-in: no exact solution", "stand-in")
        return real(problem, o, seed=seed, mu_min=mu_min, time_limit=time_limit,
                    first_solution_share=first_solution_share)

    monkeypatch.setattr(P, "plan_segment", anytime_never_solves)
    opts = PlanOptions(planner="ompl", seed=1, timings=False, clearance=0.0,
                       ompl={"planner": "RRTstar", "iterations": 2000, "time_limit": 20.0, "sub_length": 0.5})
    out = P.OmplSegmentPlanner(scene, opts, CollisionChecker.from_scene(scene)).plan(
        SegmentTask(0, b, p0, p1, scene, opts, time.perf_counter))
    assert out.solved and np.array_equal(out.platform[-1], p1)
    n_sub = out.details["sub_problems"]
    assert n_sub >= 2 and out.details["first_solution_fallbacks"] == n_sub
    assert [c[0] for c in calls] == ["RRTstar", "RRTConnect"] * n_sub
    # the anytime planner had a share of what was left, the hand-over the rest of the segment's time
    assert calls[0][1] == pytest.approx(20.0 / n_sub, rel=0.05) and calls[1][1] > calls[0][1]
    # the anytime planner is told to give up early without a first solution, the hand-over is not
    assert {c[2] for c in calls[::2]} == {P.FIRST_SOLUTION_SHARE} and {c[2] for c in calls[1::2]} == {None}
    # a first-solution planner is not handed over
    calls.clear()
    monkeypatch.setattr(P, "plan_segment", lambda problem, o, **kw: calls.append(o.planner) or
                        SegmentResult.failed("stand-in: no exact solution", "stand-in"))
    rrtc = dataclasses.replace(opts, ompl=dataclasses.replace(opts.ompl, planner="RRTConnect"))
    out = P.OmplSegmentPlanner(scene, rrtc, CollisionChecker.from_scene(scene)).plan(
        SegmentTask(0, b, p0, p1, scene, rrtc, time.perf_counter))
    assert not out.solved and set(calls) == {"RRTConnect"}


def test_each_base_is_sampled_only_in_its_own_box_around_its_start_and_goal_placements(few_rounds):
    # three fixed goal placements, no direct motion: with base_margin, every base stays in the box
    # around its start and its goal positions grown by the margin (computed here by hand)
    goal_p = np.array([2.5, 2.0, 0.75])
    valid_batch, _ = make_checks()
    fixed = np.stack([around(goal_p, s) for s in (0.6, 0.7, 0.8)])
    fixed = fixed[valid_batch(fixed, np.broadcast_to(goal_p, (3, 3)))]
    assert len(fixed) >= 2
    base = dataclasses.replace(make_problem(goal_p=goal_p), goal_bases_sampler=lambda rng, n: fixed)
    m = 0.25
    pts = np.concatenate([base.start_bases[None, :, :2], fixed[:, :, :2]])
    lo, hi = pts.min(axis=0) - m - 1e-9, pts.max(axis=0) + m + 1e-9              # (4, 2) each
    opts = ompl(planner="RRTConnect", iterations=4000, direct=False)
    boxed = S.plan_segment(dataclasses.replace(base, base_margin=m), opts, seed=2, time_limit=60.0)
    check_result(base, boxed)
    xy = boxed.bases[:, :, :2]
    assert np.all((xy >= lo) & (xy <= hi))
    # the whole floor (no box): the same search leaves that box (the box is what kept it in)
    free = S.plan_segment(base, opts, seed=2, time_limit=60.0)
    assert free.solved
    assert not np.all((free.bases[:, :, :2] >= lo) & (free.bases[:, :, :2] <= hi))


def test_the_boxes_are_for_every_attempt_but_the_last_which_samples_the_whole_region(monkeypatch):
    """A segment's attempts sample each base in its own box (``base_box``), but the last of them
    samples every base anywhere in the region (room for a detour the boxes do not give)."""
    import time
    from mcdpr_ompl import CollisionChecker, PlanOptions
    from mcdpr_ompl.sampling import planner as P
    from mcdpr_ompl.sampling.solve import SegmentResult
    from mcdpr_ompl.task import SegmentTask

    scene, b, p0, p1 = open_segment(2.6)
    seen = []

    def never_solves(problem, o, *, seed, mu_min, time_limit=None, first_solution_share=None):
        seen.append((seed, problem.base_margin))
        return SegmentResult.failed("stand-in: no exact solution", "stand-in")

    monkeypatch.setattr(P, "plan_segment", never_solves)
    opts = PlanOptions(planner="ompl", seed=1, timings=False, clearance=0.0,
                       ompl={"iterations": 100, "attempts": 3, "base_box": 0.8})
    out = P.OmplSegmentPlanner(scene, opts, CollisionChecker.from_scene(scene)).plan(
        SegmentTask(0, b, p0, p1, scene, opts, time.perf_counter))
    assert not out.solved
    # the sub-problem seeds are seed + 100 * attempt + k: attempts 0 and 1 boxed, the last one (2) not
    attempts = [(s - 1) // 100 for s, _ in seen]
    assert sorted(set(attempts)) == [0, 1, 2]
    assert all((m == 0.8) == (a < 2) and (m is None) == (a == 2) for a, (_, m) in zip(attempts, seen))


def test_an_intermediate_target_that_no_placement_holds_is_skipped():
    """The route from a pick on a table near a wall (fixtures/table_by_the_wall.toml) flees the
    table along the wall: its first intermediate targets have no valid base placement at all (the bases
    cannot stand around the platform there). The sampling planner used to fail the segment ("no valid
    goal base placement"); it now aims at the next target, and the plan passes the oracle."""
    from pathlib import Path
    from mcdpr_ompl import PlanOptions, load_scene, plan_scene
    from mcdpr_ompl.geometry import CollisionChecker
    from mcdpr_ompl.placement import valid_placements
    from mcdpr_ompl.sampling.planner import _targets
    from oracle import check_plan

    scene = load_scene(Path(__file__).parent / "fixtures" / "table_by_the_wall.toml")
    opts = PlanOptions.from_scene(scene, planner="ompl", seed=1)
    wps = scene.waypoint_array
    checker = CollisionChecker.from_scene(scene, base_margin=opts.clearance, cable_margin=opts.clearance)
    held = [valid_placements(checker, q, np.random.default_rng(0), n=4000)[0].shape[0] > 0
            for q in _targets(scene, wps[0], wps[1], opts.ompl.sub_length)[:-1]]
    assert not held[0]                                   # the first target cannot be held at all
    plan = plan_scene(scene, opts)
    assert plan.segments[0].details["targets_skipped"] >= 1
    assert check_plan(plan, scene) == []


@pytest.mark.parametrize("zs, H", [((0.03, 0.8), 1.2), ((0.9, 1.19), 1.2), ((0.5, 0.5), 1.2), ((0.02, 0.02), 1.2),
                                   ((1.195, 1.195), 1.2), ((0.4, 1.0), 1.8), ((0.03, 0.05), 0.08)])
def test_platform_height_range_always_holds_the_end_points(zs, H):
    """The sub-problems' height range: never beyond the floor or the exits, never excluding an end
    point (a scene's way-point may lie anywhere in 0 < z < H), a margin around them where there is
    room."""
    from mcdpr_ompl.sampling.planner import Z_MARGIN, platform_z_range
    lo, hi = platform_z_range(zs, H, below=0.3, above=0.2)
    assert 0.0 < lo < hi < H
    assert lo <= min(zs) and hi >= max(zs)
    if min(zs) - 0.3 >= Z_MARGIN:
        assert lo == pytest.approx(min(zs) - 0.3)
    if max(zs) + 0.2 <= H - Z_MARGIN:
        assert hi == pytest.approx(max(zs) + 0.2)


def test_a_pick_near_the_floor_is_planned_by_the_sampling_planner():
    """floor_pick: a pick at z = 0.03 m, valid input; the sampling planner refused it as invalid
    input (its height range started 5 cm above the floor). The plan passes the oracle."""
    from pathlib import Path

    from mcdpr_ompl import PlanOptions, load_scene, plan_scene
    from oracle import check_plan
    scene = load_scene(Path(__file__).parent / "fixtures" / "floor_pick.toml")
    plan = plan_scene(scene, PlanOptions(planner="ompl", seed=1))
    assert check_plan(plan, scene) == []
    assert plan.samples.platform[:, 2].min() == pytest.approx(0.03)


def test_goal_placements_held_only_with_a_base_almost_under_the_platform():
    """near_exits: way-points 8-10 cm below the exits. The goal pool (random placements, bases at
    least 0.45 m out, then pooled ones) found none, and the sampling planner failed the scene that
    the reachability check passes; on the try at the run's floor it now also takes the check's own
    search (refined by the greedy base search), and the plan passes the oracle."""
    from pathlib import Path

    from mcdpr_ompl import PlanOptions, load_scene, plan_scene
    from mcdpr_ompl.placement import waypoint_placements
    from oracle import check_plan
    scene = load_scene(Path(__file__).parent / "fixtures" / "near_exits.toml")
    for bases, mu in waypoint_placements(scene):
        assert mu > 0
    plan = plan_scene(scene, PlanOptions(planner="ompl", seed=1))
    assert check_plan(plan, scene) == []
