"""Tests of mcdpr_ompl.trajectory: time parameterisation, checks, export, timed plans.

Oracles used here share no code with the module: closed-form trapezoid / triangle velocity
profiles of a straight move, exact scaling laws (halving speed limits doubles the duration),
finite differences of the exported CSV rows, and the force balance recomputed from the exported
positions and tensions.

The synthetic plans are plan-format dicts (the consumers read mappings with ``Plan.from_dict``);
``timed_plan`` returns a typed :class:`~mcdpr_ompl.plan.Plan`.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os

import numpy as np
import pytest

from mcdpr_ompl.errors import InputError
from mcdpr_ompl.plan import Plan
from mcdpr_ompl.robot import GRAVITY, Robot
from mcdpr_ompl.statics import capacity_margin
from mcdpr_ompl.trajectory import (
    TRAJECTORY_COLUMNS,
    TRAJECTORY_FORMAT,
    Trajectory,
    check_trajectory,
    export_plan_file,
    export_trajectory,
    time_parameterise,
    timed_plan,
)

HALF = 0.75
OFFSETS = np.array([[-HALF, -HALF], [HALF, -HALF], [HALF, HALF], [-HALF, HALF]])


# ----------------------------------------------------------------------------- synthetic plans
def _assemble(segments, waypoints, tasks, robot, duplicate_waypoints=False):
    """Plan dict from per-segment lists of (bases (4, 3), platform (3,)) that share end points."""
    bases, platform, segment = [], [], []
    for i, (bl, pl) in enumerate(segments):
        start = 0 if (i == 0 or duplicate_waypoints) else 1
        bases += bl[start:]
        platform += pl[start:]
        segment += [i] * (len(bl) - start)
    bases = np.array(bases, dtype=float)
    platform = np.array(platform, dtype=float)
    mu = np.asarray(capacity_margin(bases, platform, robot))
    return {
        "format": "mcdpr-plan/1", "scene": "synthetic", "planner": "test",
        "robot": robot.to_dict(),
        "waypoints": [list(map(float, w)) for w in waypoints], "tasks": list(tasks),
        "samples": {"t": [float(i) for i in range(len(bases))], "segment": segment,
                    "bases": bases.tolist(), "platform": platform.tolist(), "mu": mu.tolist()},
        "segments": [{"from": i, "to": i + 1} for i in range(len(segments))],
        "stats": {"success": True},
    }


def synthetic_plan(robot=None, *, duplicate_waypoints=False, tasks=(None, "pick", "place", "via")):
    """Bases driving forwards and backwards along their headings, turning in place, platform moving.

    Segment 0: the formation drives 1 m along +x (bases 1 and 3 forwards with yaw 0, bases 2 and
    4 backwards with yaw pi) while the platform rises 0.1 m. Segment 1: every base turns in place
    by +pi/2 while the platform descends 0.15 m, then the formation drives 0.8 m along +y while
    the platform drifts 0.2 m in x. Segment 2: bases 1 and 2 alone back up 0.2 m.
    Way-points 1 and 2 are the pick and the place.
    """
    robot = robot or Robot()
    yaw0 = np.array([0.0, np.pi, 0.0, np.pi])
    bl, pl = [], []
    for k in range(51):
        c = np.array([0.02 * k, 0.0])
        bl.append(np.column_stack([OFFSETS + c, yaw0]))
        pl.append(np.array([c[0], c[1], 0.75 + 0.1 * k / 50]))
    seg0 = (bl, pl)
    b_end, p_end = bl[-1].copy(), pl[-1].copy()
    bl, pl = [b_end.copy()], [p_end.copy()]
    for k in range(1, 31):
        b = b_end.copy()
        b[:, 2] = yaw0 + 0.5 * np.pi * k / 30
        bl.append(b)
        pl.append(p_end + [0.0, 0.0, -0.15 * k / 30])
    b_mid, p_mid = bl[-1].copy(), pl[-1].copy()
    for k in range(1, 41):
        b = b_mid.copy()
        b[:, 1] += 0.02 * k
        bl.append(b)
        pl.append(p_mid + [0.2 * k / 40, 0.02 * k, 0.0])
    seg1 = (bl, pl)
    b_e, p_e = bl[-1].copy(), pl[-1].copy()
    bl, pl = [b_e.copy()], [p_e.copy()]
    for k in range(1, 11):
        b = b_e.copy()
        b[0, 1] -= 0.02 * k      # yaw pi/2, moving -y: backwards
        b[1, 1] -= 0.02 * k      # yaw 3pi/2, moving -y: forwards
        bl.append(b)
        pl.append(p_e + [0.0, -0.01 * k, 0.0])
    seg2 = (bl, pl)
    waypoints = [seg0[1][0], seg0[1][-1], seg1[1][-1], seg2[1][-1]]
    plan = _assemble([seg0, seg1, seg2], waypoints, tasks, robot, duplicate_waypoints)
    assert min(plan["samples"]["mu"]) > 0.0          # the synthetic path is wrench-feasible
    return plan


def line_plan(robot, *, length=2.0, n=200, tasks=(None, None), mid_waypoint=None):
    """The whole robot translating along +x by ``length`` in ``n`` equal steps (yaw 0)."""
    bl, pl = [], []
    for k in range(n + 1):
        c = np.array([length * k / n, 0.0])
        bl.append(np.column_stack([OFFSETS + c, np.zeros(4)]))
        pl.append(np.array([c[0], 0.0, 0.75]))
    if mid_waypoint is None:
        return _assemble([(bl, pl)], [pl[0], pl[-1]], tasks, robot)
    m = mid_waypoint
    return _assemble([(bl[:m + 1], pl[:m + 1]), (bl[m:], pl[m:])], [pl[0], pl[m], pl[-1]], tasks, robot)


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header, data = rows[0], np.array([[float(v) for v in r] for r in rows[1:]])
    return header, {name: data[:, i] for i, name in enumerate(header)}


def fd_limits_from_rows(cols, robot):
    """Finite-difference speeds and accelerations of the exported rows, against the limits.

    Returns the largest ratio value / limit of each quantity (<= 1 means the limit holds).
    """
    t = cols["t_s"]
    dt = np.diff(t)
    assert np.all(dt > 0.0)
    ratios = {}
    base_v = []
    for j in range(1, 5):
        x, y, yaw = cols[f"base{j}_x_m"], cols[f"base{j}_y_m"], cols[f"base{j}_yaw_rad"]
        dx, dy = np.diff(x), np.diff(y)
        dyaw = np.angle(np.exp(1j * np.diff(yaw)))
        dist = np.hypot(dx, dy)
        mean_heading = yaw[:-1] + 0.5 * dyaw
        sign = np.where(dx * np.cos(mean_heading) + dy * np.sin(mean_heading) < 0.0, -1.0, 1.0)
        base_v.append(sign * dist / dt)
        ratios[f"base{j} speed"] = np.max(dist / dt) / robot.base_speed_max
        ratios[f"base{j} yaw rate"] = np.max(np.abs(dyaw) / dt) / robot.base_yaw_rate_max
        ratios[f"cable{j} winch speed"] = np.max(np.abs(np.diff(cols[f"cable{j}_length_m"])) / dt) / robot.winch_speed_max
    p = np.column_stack([cols["platform_x_m"], cols["platform_y_m"], cols["platform_z_m"]])
    vp = np.diff(p, axis=0) / dt[:, None]
    ratios["platform speed"] = np.max(np.linalg.norm(vp, axis=1)) / robot.platform_speed_max
    mid = 0.5 * (dt[:-1] + dt[1:])
    for j, v in enumerate(base_v, start=1):
        ratios[f"base{j} acceleration"] = np.max(np.abs(np.diff(v)) / mid) / robot.base_accel_max
    ratios["platform acceleration"] = np.max(np.linalg.norm(np.diff(vp, axis=0), axis=1) / mid) / robot.platform_accel_max
    return ratios


# --------------------------------------------------------------------------------- oracles
@pytest.mark.parametrize("v, a", [(0.5, 0.5), (0.2, 0.5), (0.5, 1.25), (0.5, 0.05)])
def test_straight_move_matches_trapezoid_or_triangle_profile(v, a):
    # 2 m in 200 steps of 0.01 m; the acceleration distance v²/2a (or the midpoint) falls on a sample
    robot = Robot(base_speed_max=v, base_accel_max=a, platform_speed_max=10.0, platform_accel_max=100.0)
    traj = time_parameterise(line_plan(robot), robot, mu_dyn_min=-math.inf)      # the kinematic law alone
    L = 2.0
    if v * v / a <= L:
        expected = L / v + v / a
    else:
        expected = 2.0 * math.sqrt(L / a)
    assert traj.duration == pytest.approx(expected, rel=1e-9)
    assert check_trajectory(traj, robot) == []


def test_stop_at_a_pick_in_the_middle_costs_one_extra_ramp():
    robot = Robot(base_speed_max=0.5, base_accel_max=0.5, platform_speed_max=10.0, platform_accel_max=100.0)
    kin = {"mu_dyn_min": -math.inf}                     # the kinematic law alone
    through = time_parameterise(line_plan(robot, tasks=(None, "via", None), mid_waypoint=100), robot, **kin)
    stopping = time_parameterise(line_plan(robot, tasks=(None, "pick", None), mid_waypoint=100), robot, **kin)
    # two 1 m trapezoids (1/0.5 + 0.5/0.5 each) instead of one 2 m trapezoid (2/0.5 + 0.5/0.5)
    assert through.duration == pytest.approx(5.0, rel=1e-9)
    assert stopping.duration == pytest.approx(6.0, rel=1e-9)
    dwelling = time_parameterise(line_plan(robot, tasks=(None, "pick", None), mid_waypoint=100), robot, dwell=1.5, **kin)
    assert dwelling.duration == pytest.approx(7.5, rel=1e-9)


def test_halving_every_speed_limit_with_huge_accelerations_doubles_the_duration():
    fast = Robot(base_accel_max=1e6, platform_accel_max=1e6)
    slow = Robot(base_accel_max=1e6, platform_accel_max=1e6, base_speed_max=fast.base_speed_max / 2,
                 base_yaw_rate_max=fast.base_yaw_rate_max / 2, winch_speed_max=fast.winch_speed_max / 2,
                 platform_speed_max=fast.platform_speed_max / 2)
    plan = synthetic_plan()
    # the kinematic law alone: no dynamic-µ floor on the accelerations
    t_fast = time_parameterise(plan, fast, mu_dyn_min=-math.inf).duration
    t_slow = time_parameterise(plan, slow, mu_dyn_min=-math.inf).duration
    assert t_slow == pytest.approx(2.0 * t_fast, rel=1e-12)


def test_halving_every_acceleration_limit_with_huge_speeds_scales_the_duration_by_sqrt2():
    big = dict(base_speed_max=1e3, base_yaw_rate_max=1e3, winch_speed_max=1e3, platform_speed_max=1e3)
    plan = synthetic_plan()
    t1 = time_parameterise(plan, Robot(**big), mu_dyn_min=-math.inf).duration
    t2 = time_parameterise(plan, Robot(**big, base_accel_max=0.25, platform_accel_max=0.5), mu_dyn_min=-math.inf).duration
    assert t2 == pytest.approx(math.sqrt(2.0) * t1, rel=1e-5)


def test_halving_one_binding_limit_lengthens_the_duration():
    robot = Robot()
    plan = synthetic_plan(robot)
    base = time_parameterise(plan, robot).duration
    for name in ("base_speed_max", "base_yaw_rate_max", "platform_speed_max", "base_accel_max", "platform_accel_max"):
        slower = dataclasses.replace(robot, **{name: getattr(robot, name) / 2})
        assert time_parameterise(plan, slower).duration > base * 1.01, name
    # the winch is never binding on this plan (cable speeds well below 0.66 m/s): no change
    relaxed = dataclasses.replace(robot, winch_speed_max=robot.winch_speed_max * 10)
    assert time_parameterise(plan, relaxed).duration == pytest.approx(base, rel=1e-9)


def test_compiled_and_numpy_profiles_agree_and_start_as_fast_as_a_linear_programme_allows():
    # the backward/forward passes of the time law run compiled (mcdpr_ompl._kernels) or with numpy:
    # the same profile, feasible, and its first row is the largest x_0 of any feasible profile (an LP)
    from scipy.optimize import linprog

    from mcdpr_ompl import _kernels, timing
    assert _kernels.reachability() is not None, "numba is a dependency: the compiled passes must be used"
    rng = np.random.default_rng(4)
    for _ in range(60):
        K, M = int(rng.integers(1, 12)), int(rng.integers(1, 8))
        a, b = rng.normal(size=(K, M)), rng.normal(size=(K, M))
        b[rng.random((K, M)) < 0.2] = 0.0
        cap = rng.uniform(0.1, 2.0, K + 1)
        cap[rng.random(K + 1) < 0.15] = 0.0
        x = timing._reachability(a, b, cap)
        np.testing.assert_array_equal(x, timing._reachability_numpy(a, b, cap))
        assert (x >= 0.0).all() and (x <= cap + 1e-12).all()
        assert (a * x[:-1, None] + b * x[1:, None] <= 1.0 + 1e-9).all()
        A = np.zeros((K * M, K + 1))
        for k in range(K):
            A[k * M:(k + 1) * M, k], A[k * M:(k + 1) * M, k + 1] = a[k], b[k]
        c = np.zeros(K + 1)
        c[0] = -1.0
        lp = linprog(c, A_ub=A, b_ub=np.ones(K * M), bounds=list(zip(np.zeros(K + 1), cap)), method="highs")
        assert lp.status == 0 and x[0] == pytest.approx(-lp.fun, rel=1e-7, abs=1e-9)
    # and on the constraint rows of real paths (20 per row, where the compiled pass skips most of the
    # crossings by a bound): the same profile to the bit
    robot = Robot()
    d = synthetic_plan(robot)
    bases, plat = np.asarray(d["samples"]["bases"], float), np.asarray(d["samples"]["platform"], float)
    kernel = _kernels.duration_constraints()
    lim = np.array([robot.exit_height, robot.base_speed_max, robot.base_yaw_rate_max, robot.winch_speed_max,
                    robot.platform_speed_max, robot.base_accel_max, robot.platform_accel_max, timing.STILL_S])
    for _ in range(40):
        i = int(rng.integers(0, bases.shape[0] - 3))
        j = int(rng.integers(i + 3, min(bases.shape[0], i + 400) + 1))
        b = np.ascontiguousarray(bases[i:j] + rng.normal(scale=0.002, size=bases[i:j].shape))
        p = np.ascontiguousarray(plat[i:j] + rng.normal(scale=0.002, size=plat[i:j].shape))
        ds, a, bb = np.empty(j - i - 1), np.empty((j - i - 1, 20)), np.empty((j - i - 1, 20))
        n = kernel(b, p, lim, ds, a, bb)
        cap = np.where(np.arange(n + 1) % (n or 1) == 0, 0.0, 1.0)
        x = timing._reachability(a[:n], bb[:n], cap)
        assert x.tobytes() == timing._reachability_numpy(a[:n], bb[:n], cap).tobytes()


def test_the_fast_duration_compiled_equals_numpy_and_ignores_repeated_rows():
    # path_duration builds its constraints with a compiled loop (mcdpr_ompl._kernels) for paths of up
    # to SMALL_BATCH samples: the same figure as the numpy path, on driving forwards and backwards,
    # turns in place and platform motion; a row repeated (a pause of no length) changes nothing
    from mcdpr_ompl import _kernels, timing
    assert _kernels.duration_constraints() is not None, "numba is a dependency: the compiled loop must be used"
    robot = Robot()
    d = synthetic_plan(robot)
    bases, plat = np.asarray(d["samples"]["bases"], float), np.asarray(d["samples"]["platform"], float)
    rng = np.random.default_rng(8)
    for _ in range(40):
        i = int(rng.integers(0, bases.shape[0] - 2))
        j = int(rng.integers(i + 2, bases.shape[0] + 1))
        b = bases[i:j] + rng.normal(scale=0.003, size=bases[i:j].shape)
        p = plat[i:j] + rng.normal(scale=0.003, size=plat[i:j].shape)
        fast = timing.path_duration(b, p, robot)
        assert fast == pytest.approx(timing._path_duration_numpy(b, p, robot), rel=1e-12, abs=1e-12)
        rep = np.sort(np.concatenate([np.arange(b.shape[0]), rng.integers(0, b.shape[0], 5)]))
        assert timing.path_duration(b[rep], p[rep], robot) == pytest.approx(fast, rel=1e-12)
    assert fast > 0.0
    assert timing.path_duration(bases[:1].repeat(5, axis=0), plat[:1].repeat(5, axis=0), robot) == 0.0
    # the estimate lies above the optimum of the time law (no stop between the ends), not far above
    optimum = time_parameterise(synthetic_plan(robot, tasks=(None, "via", "via", "via")), robot,
                                mu_dyn_min=-math.inf).duration
    assert optimum <= timing.path_duration(bases, plat, robot) <= 1.15 * optimum


# ----------------------------------------------------------- brute force on the exported rows
@pytest.mark.parametrize("dwell", [0.0, 0.4])
def test_exported_rows_respect_every_limit_by_finite_differences(tmp_path, dwell):
    robot = Robot()
    plan = synthetic_plan(robot)
    traj = time_parameterise(plan, robot, dwell=dwell)
    out = tmp_path / "traj.csv"
    export_trajectory(traj, out, fmt="csv")
    header, cols = read_csv(out)
    assert tuple(header) == TRAJECTORY_COLUMNS
    ratios = fd_limits_from_rows(cols, robot)
    assert all(r <= 1.0 + 1e-9 for r in ratios.values()), ratios
    # the limits are reached: the timing is not needlessly slow
    assert ratios["base1 speed"] > 0.99 and ratios["platform speed"] > 0.99
    assert max(ratios[f"base{j} acceleration"] for j in range(1, 5)) > 0.99
    # exported row velocities within the limits too
    for j in range(1, 5):
        assert np.abs(cols[f"base{j}_v_mps"]).max() <= robot.base_speed_max * (1 + 1e-12)
        assert np.abs(cols[f"base{j}_omega_radps"]).max() <= robot.base_yaw_rate_max * (1 + 1e-12)
        assert np.abs(cols[f"cable{j}_length_rate_mps"]).max() <= robot.winch_speed_max * (1 + 1e-12)


def test_exported_lengths_and_tensions_are_consistent_with_the_positions(tmp_path):
    robot = Robot()
    traj = time_parameterise(synthetic_plan(robot), robot)
    out = tmp_path / "traj.csv"
    export_trajectory(traj, out)
    _, cols = read_csv(out)
    p = np.column_stack([cols["platform_x_m"], cols["platform_y_m"], cols["platform_z_m"]])
    # the platform's acceleration from the exported positions and times (rest before and after)
    t = cols["t_s"]
    v = np.zeros((len(p) + 1, 3))
    v[1:-1] = np.diff(p, axis=0) / np.diff(t)[:, None]
    dtz = np.concatenate([[0.0], np.diff(t), [0.0]])
    acc = (v[1:] - v[:-1]) / (0.5 * (dtz[:-1] + dtz[1:]))[:, None]
    np.testing.assert_allclose(np.column_stack([cols["platform_ax_mps2"], cols["platform_ay_mps2"],
                                                cols["platform_az_mps2"]]), acc, rtol=1e-9, atol=1e-9)
    assert np.abs(acc).max() > 0.1                      # the test sees a real acceleration
    force = np.zeros_like(p)
    for j in range(1, 5):
        a = np.column_stack([cols[f"base{j}_x_m"], cols[f"base{j}_y_m"], np.full(len(p), robot.exit_height)])
        length = np.linalg.norm(a - p, axis=1)
        np.testing.assert_allclose(cols[f"cable{j}_length_m"], length, rtol=0, atol=1e-12)
        tension = cols[f"cable{j}_tension_N"]
        assert tension.min() >= robot.tension_min - 1e-9 and tension.max() <= robot.tension_max + 1e-9
        force += (a - p) / length[:, None] * tension[:, None]
    want = robot.platform_mass * (acc + np.array([0.0, 0.0, GRAVITY]))
    np.testing.assert_allclose(force, want, atol=1e-6)
    assert cols["tension_margin_N"].min() > 0.0


def test_backward_driving_bases_have_negative_speed():
    robot = Robot()
    traj = time_parameterise(synthetic_plan(robot), robot)
    first_leg = traj.sample <= 50        # segment 0: bases 2 and 4 (yaw pi) drive backwards along +x
    moving = first_leg & ~traj.stop
    assert np.all(traj.base_speed[moving][:, [0, 2]] > 0.0)
    assert np.all(traj.base_speed[moving][:, [1, 3]] < 0.0)
    turning = (traj.sample > 50) & (traj.sample < 80)    # turning in place: no linear speed, yaw > 0
    assert np.all(np.abs(traj.base_speed[turning]) < 1e-12)
    assert np.all(traj.yaw_rate[turning & ~traj.stop] > 0.0)


# ---------------------------------------------------------------------------- pick and place
def test_velocity_is_zero_at_pick_and_place_waypoints(tmp_path):
    robot = Robot()
    plan = synthetic_plan(robot)
    traj = time_parameterise(plan, robot, dwell=0.5)
    out = tmp_path / "traj.csv"
    export_trajectory(traj, out)
    _, cols = read_csv(out)
    p = np.column_stack([cols["platform_x_m"], cols["platform_y_m"], cols["platform_z_m"]])
    velocity_cols = [c for c in TRAJECTORY_COLUMNS if c.endswith(("_v_mps", "_omega_radps", "_rate_mps"))
                     or c.startswith("platform_v")]
    for w in (1, 2):     # pick, place
        at = np.flatnonzero(np.linalg.norm(p - plan["waypoints"][w], axis=1) < 1e-12)
        assert at.size == 2                       # arrival and departure rows (dwell)
        assert cols["t_s"][at[1]] - cols["t_s"][at[0]] == pytest.approx(0.5, abs=1e-12)
        for c in velocity_cols:
            assert np.all(cols[c][at] == 0.0), c
        assert np.all(cols["stop"][at] == 1)
    for c in velocity_cols:                       # start and end at rest
        assert cols[c][0] == 0.0 and cols[c][-1] == 0.0
    # the rows just before arriving and just after leaving are moving (the check above is not vacuous)
    speeds = np.abs(np.column_stack([cols[c] for c in velocity_cols])).max(axis=1)
    for w in (1, 2):
        at = np.flatnonzero(np.linalg.norm(p - plan["waypoints"][w], axis=1) < 1e-12)
        assert speeds[at[0] - 1] > 0.0 and speeds[at[-1] + 1] > 0.0


def test_dropping_stops_never_makes_the_motion_slower():
    # a via way-point relaxes the pick/place rest constraint: the fastest timing cannot get slower
    # (0.1 % slack: corners are refined to a local optimum); the greedy passes alone are 7 % slower here
    robot = Robot()
    stopping = time_parameterise(synthetic_plan(robot), robot).duration
    passing = time_parameterise(synthetic_plan(robot, tasks=(None, "via", "via", "via")), robot).duration
    assert passing <= stopping * 1.001


def test_duplicated_waypoint_samples_are_one_row_and_carry_the_dwell():
    robot = Robot()
    plan = synthetic_plan(robot, duplicate_waypoints=True)
    n = len(plan["samples"]["t"])
    traj = time_parameterise(plan, robot, dwell=0.3)
    assert check_trajectory(traj, robot) == []
    timed = timed_plan(plan, traj)
    t = timed.samples.t
    assert t.shape == (n,) and np.all(np.diff(t) > 0.0)
    seg = np.array(plan["samples"]["segment"])
    for w in (1, 2):          # the last sample of segment w-1 and the first of segment w are the way-point
        i = int(np.flatnonzero(seg == w - 1)[-1])
        assert plan["samples"]["platform"][i] == plan["samples"]["platform"][i + 1]
        assert t[i + 1] - t[i] == pytest.approx(0.3, abs=1e-12)
    # same timing as the plan without duplicates
    single = time_parameterise(synthetic_plan(robot), robot, dwell=0.3)
    assert traj.duration == pytest.approx(single.duration, rel=1e-12)


# ------------------------------------------------------------------------------------ checks
@pytest.fixture(scope="module")
def timed():
    robot = Robot()
    traj = time_parameterise(synthetic_plan(robot), robot, dwell=0.2)
    return robot, traj


def test_check_accepts_the_computed_trajectory(timed):
    robot, traj = timed
    assert check_trajectory(traj, robot) == []
    assert check_trajectory(traj, robot, tol=1e-10) == []


def _with(traj, **changes):
    return dataclasses.replace(traj, **changes)


def test_check_flags_a_stretch_that_is_sped_up(timed):
    robot, traj = timed
    dt = np.diff(traj.t)
    dt[20:40] *= 0.8
    problems = check_trajectory(_with(traj, t=np.concatenate([[0.0], np.cumsum(dt)])), robot)
    assert any("speed (finite difference)" in p for p in problems), problems
    assert any("acceleration (finite difference)" in p for p in problems), problems


def test_check_flags_a_small_speed_up_of_an_acceleration_phase(timed):
    robot, traj = timed
    dt = np.diff(traj.t)
    dt[1:6] *= 0.97               # leaving the start: accelerations at the limit, speeds below it
    problems = check_trajectory(_with(traj, t=np.concatenate([[0.0], np.cumsum(dt)])), robot)
    assert any("acceleration (finite difference)" in p for p in problems), problems


def test_check_flags_a_perturbed_cable_length(timed):
    robot, traj = timed
    length = traj.cable_length.copy()
    length[30, 2] += 1e-4
    problems = check_trajectory(_with(traj, cable_length=length), robot)
    assert any(p.startswith("cable 3 length") for p in problems), problems


def test_check_flags_a_perturbed_tension(timed):
    robot, traj = timed
    tension = traj.tension.copy()
    tension[30, 1] += 1e-3
    problems = check_trajectory(_with(traj, tension=tension), robot)
    assert any("do not balance the dynamic wrench at row 30" in p for p in problems), problems


def test_check_flags_balanced_tensions_outside_their_bounds(timed):
    robot, traj = timed
    i = 30
    a = np.column_stack([traj.bases[i, :, :2], np.full(4, robot.exit_height)])
    W = ((a - traj.platform[i]) / np.linalg.norm(a - traj.platform[i], axis=1)[:, None]).T    # (3, 4)
    null = np.linalg.svd(W)[2][-1]                      # W @ null = 0
    tension = traj.tension.copy()
    tension[i] += 50.0 * null / np.abs(null).max()      # still balanced, some cable far beyond a bound
    want = robot.platform_mass * (traj.platform_acceleration[i] + [0.0, 0.0, GRAVITY])   # the dynamic wrench
    assert np.abs(W @ tension[i] - want).max() < 1e-9
    problems = check_trajectory(_with(traj, tension=tension), robot)
    assert any("is outside" in p for p in problems), problems
    assert not any("balance" in p for p in problems), problems


def test_check_flags_time_going_backwards_and_motion_at_rest(timed):
    robot, traj = timed
    t = traj.t.copy()
    t[10], t[11] = t[11], t[10]
    assert any("not strictly increasing" in p for p in check_trajectory(_with(traj, t=t), robot))
    v = traj.base_speed.copy()
    v[0, 0] = 0.01
    assert any("rest row" in p for p in check_trajectory(_with(traj, base_speed=v), robot))
    v = traj.base_speed.copy()
    v[40, 1] = -0.6
    assert any(p.startswith("base_speed (index 2)") for p in check_trajectory(_with(traj, base_speed=v), robot))


def test_check_flags_a_robot_with_other_limits(timed):
    robot, traj = timed
    slower = dataclasses.replace(robot, platform_speed_max=0.4)
    problems = check_trajectory(traj, slower)
    assert any("platform speed (finite difference)" in p for p in problems), problems


def test_check_rejects_bad_arguments(timed):
    robot, traj = timed
    with pytest.raises(InputError, match="tol"):
        check_trajectory(traj, robot, tol=0.0)
    with pytest.raises(InputError, match="Trajectory"):
        check_trajectory({"t": [0.0]}, robot)


# ------------------------------------------------------------------------- plan and export
def test_timed_plan_holds_seconds_and_leaves_the_input_alone():
    robot = Robot()
    plan = synthetic_plan(robot)
    before = json.dumps(plan, sort_keys=True)
    traj = time_parameterise(plan, robot, dwell=0.25)
    out = timed_plan(plan, traj)
    assert json.dumps(plan, sort_keys=True) == before
    assert isinstance(out, Plan)
    t = out.samples.t
    assert t.shape == (len(plan["samples"]["t"]),)
    assert t[0] == 0.0 and np.all(np.diff(t) > 0.0)
    np.testing.assert_array_equal(t, traj.sample_times)
    # only the times change: the configurations are the plan's
    np.testing.assert_array_equal(out.samples.bases, np.array(plan["samples"]["bases"]))
    np.testing.assert_array_equal(out.samples.platform, np.array(plan["samples"]["platform"]))
    np.testing.assert_array_equal(out.samples.segment, plan["samples"]["segment"])
    assert out.stats.timed is True and out.timed and out.stats.success is True
    assert out.stats.extra["duration_s"] == pytest.approx(traj.t[-1])
    assert out.stats.extra["dwell_s"] == 0.25
    # the first and last samples, the pick (end of segment 0: sample 50) and the place (end of
    # segment 1: 50 + 30 + 40 = 120) of the synthetic plan (131 samples)
    assert out.stats.extra["stop_samples"] == [0, 50, 120, 130]
    # the pick sample is reached at its arrival time; the next sample follows after the dwell
    assert t[51] - t[50] > 0.25
    # the file form: plain JSON, the timing in "stats"
    doc = json.loads(out.to_json())
    assert doc["stats"]["timed"] is True and doc["stats"]["dwell_s"] == 0.25
    assert doc["stats"]["stop_samples"] == [0, 50, 120, 130]
    assert doc["samples"]["t"] == t.tolist()
    with pytest.raises(InputError, match=r"^traj: made for a plan of 131 samples, this plan has 201$"):
        timed_plan(line_plan(robot), traj)


def test_timed_plan_of_a_typed_plan_leaves_it_alone_and_reads_back(tmp_path):
    robot = Robot()
    plan = Plan.from_dict(synthetic_plan(robot))
    t_before = plan.samples.t.copy()
    traj = time_parameterise(plan, robot, dwell=0.25)
    out = timed_plan(plan, traj)
    np.testing.assert_array_equal(plan.samples.t, t_before)             # the input keeps its path parameter
    assert plan.stats.timed is False and "duration_s" not in plan.stats.extra
    assert out.stats.timed is True
    back = Plan.read(out.write(tmp_path / "timed.json"))
    np.testing.assert_array_equal(back.samples.t, traj.sample_times)
    assert back.stats.timed is True and back.stats.extra["stop_samples"] == [0, 50, 120, 130]
    # a timed plan has the same geometry: timing it again gives the same trajectory
    again = time_parameterise(back, robot, dwell=0.25)
    np.testing.assert_array_equal(again.t, traj.t)
    np.testing.assert_array_equal(again.sample_times, traj.sample_times)


def test_a_typed_plan_and_its_mapping_time_alike():
    robot = Robot()
    plan = synthetic_plan(robot)
    a = time_parameterise(plan, robot, dwell=0.1)
    b = time_parameterise(Plan.from_dict(plan), robot, dwell=0.1)
    c = time_parameterise(Plan.from_json(json.dumps(plan)), robot, dwell=0.1)
    for name in ("t", "bases", "platform", "base_speed", "tension", "sample_times"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        np.testing.assert_array_equal(getattr(a, name), getattr(c, name), err_msg=name)


def test_json_export_holds_the_same_rows_as_csv(tmp_path):
    robot = Robot()
    traj = time_parameterise(synthetic_plan(robot), robot, dwell=0.1)
    export_trajectory(traj, tmp_path / "a.csv", fmt="csv")
    export_trajectory(traj, tmp_path / "a.json", fmt="json")
    _, cols = read_csv(tmp_path / "a.csv")
    doc = json.loads((tmp_path / "a.json").read_text())
    assert doc["format"] == TRAJECTORY_FORMAT and tuple(doc["columns"]) == TRAJECTORY_COLUMNS
    rows = np.array(doc["rows"], dtype=float)
    assert rows.shape == (len(traj), len(TRAJECTORY_COLUMNS))
    for i, name in enumerate(TRAJECTORY_COLUMNS):
        np.testing.assert_array_equal(rows[:, i], cols[name])
    np.testing.assert_array_equal(cols["t_s"], traj.t)           # floats round-trip exactly
    np.testing.assert_array_equal(cols["base3_yaw_rad"], traj.bases[:, 2, 2])
    assert doc["duration_s"] == pytest.approx(traj.duration)


def test_export_is_atomic(tmp_path, monkeypatch):
    robot = Robot()
    traj = time_parameterise(line_plan(robot), robot)
    out = tmp_path / "traj.json"
    out.write_text("old")

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(json, "dump", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        export_trajectory(traj, out, fmt="json")
    assert out.read_text() == "old"
    assert os.listdir(tmp_path) == ["traj.json"]            # no temporary file left behind
    monkeypatch.undo()
    export_trajectory(traj, out, fmt="json")
    assert json.loads(out.read_text())["format"] == TRAJECTORY_FORMAT
    assert os.listdir(tmp_path) == ["traj.json"]


def test_export_plan_file_writes_a_checked_trajectory(tmp_path):
    robot = Robot()
    data = synthetic_plan(robot)
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(data))
    plan = Plan.read(path)                                     # as read back from a plan file
    out = tmp_path / "traj.csv"
    traj = export_plan_file(plan, robot, out, fmt="csv", dwell=0.5)
    assert isinstance(traj, Trajectory) and check_trajectory(traj, robot) == []
    _, cols = read_csv(out)
    assert len(cols["t_s"]) == len(traj) and cols["t_s"][-1] == traj.t[-1]
    np.testing.assert_allclose(cols["platform_x_m"][[0, -1]], [data["samples"]["platform"][0][0],
                                                                 data["samples"]["platform"][-1][0]], rtol=0,
                               atol=1e-12)
    # the plan-format mapping gives the same rows
    out2 = tmp_path / "traj2.csv"
    export_plan_file(data, robot, out2, fmt="csv", dwell=0.5)
    assert out2.read_bytes() == out.read_bytes()


def test_export_plan_file_refuses_a_plan_whose_tensions_are_infeasible(tmp_path):
    robot = Robot()
    plan = line_plan(robot, n=20)
    # lift the platform to the exit height for one sample: flat cables cannot hold the weight
    s = plan["samples"]
    s["platform"][10][2] = robot.exit_height
    s["mu"] = np.asarray(capacity_margin(np.array(s["bases"]), np.array(s["platform"]), robot)).tolist()
    out = tmp_path / "traj.csv"
    with pytest.raises(InputError, match="tension"):
        export_plan_file(plan, robot, out)
    assert not out.exists()


# ---------------------------------------------------------------------------------- errors
def test_bad_inputs_raise_clear_errors(tmp_path):
    robot = Robot()
    plan = synthetic_plan(robot)
    with pytest.raises(InputError, match="dwell"):
        time_parameterise(plan, robot, dwell=-1.0)
    with pytest.raises(InputError, match="dwell"):
        time_parameterise(plan, robot, dwell=float("nan"))
    with pytest.raises(InputError, match="fmt"):
        export_plan_file(plan, robot, tmp_path / "x.txt", fmt="xml")
    traj = time_parameterise(line_plan(robot, n=10), robot)
    with pytest.raises(InputError, match="fmt"):
        export_trajectory(traj, tmp_path / "x.txt", fmt="xml")
    with pytest.raises(InputError, match="does not exist"):
        export_trajectory(traj, tmp_path / "missing" / "x.csv")
    n = len(plan["samples"]["mu"])
    bad = json.loads(json.dumps(plan))
    bad["samples"]["bases"] = bad["samples"]["bases"][:-1]
    with pytest.raises(InputError,
                       match=rf"^plan\.samples\.bases: expected shape \({n}, 4, 3\), got \({n - 1}, 4, 3\)$"):
        time_parameterise(bad, robot)
    bad = json.loads(json.dumps(plan))
    bad["waypoints"][1] = [9.0, 9.0, 0.5]
    with pytest.raises(InputError, match=r"way-point 1 \(pick\)"):
        time_parameterise(bad, robot)
    bad = json.loads(json.dumps(plan))
    bad["tasks"] = ["pick"]
    with pytest.raises(InputError, match=r"^plan\.tasks: expected 4 entries"):
        time_parameterise(bad, robot)
    with pytest.raises(InputError, match="another robot"):
        time_parameterise(plan, Robot(tension_max=12.0))
    # the plan's own robot, a sample changed after planning: not blamed on the robot
    moved = json.loads(json.dumps(plan))
    moved["samples"]["bases"][len(moved["samples"]["bases"]) // 2][0][0] += 0.2
    with pytest.raises(InputError, match="changed after planning") as exc:
        time_parameterise(moved, Robot.from_dict(plan["robot"]))
    assert "another robot" not in str(exc.value)
    with pytest.raises(InputError, match=r"^plan\.samples: missing or not a mapping"):
        time_parameterise({"samples": "none"}, robot)
    with pytest.raises(InputError, match=r"^plan\.samples: no samples"):
        time_parameterise({**plan, "samples": {}}, robot)


def test_limits_are_the_only_robot_change_that_keeps_a_plan_valid():
    # a robot differing only in motion limits is accepted (µ is unchanged) and changes the timing
    robot = Robot()
    plan = synthetic_plan(robot)
    quick = Robot(base_speed_max=1.0, platform_speed_max=1.0, base_accel_max=1.0)
    assert time_parameterise(plan, quick).duration < time_parameterise(plan, robot).duration


def test_a_plan_that_does_not_move_is_one_row():
    robot = Robot()
    plan = line_plan(robot, n=4)
    s = plan["samples"]
    for key in ("bases", "platform", "mu"):
        s[key] = [s[key][0]] * 5
    plan["waypoints"] = [s["platform"][0], s["platform"][0]]
    traj = time_parameterise(plan, robot)
    assert len(traj) == 1 and traj.duration == 0.0
    assert check_trajectory(traj, robot) == []
    assert timed_plan(plan, traj).samples.t.tolist() == [0.0] * 5
    plan["tasks"] = ["pick", None]
    dwelling = time_parameterise(plan, robot, dwell=0.7)
    assert len(dwelling) == 2 and dwelling.duration == pytest.approx(0.7)
