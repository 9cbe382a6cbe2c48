"""The orchestration (``mcdpr_ompl.pipeline.plan_scene``): a scene planned end to end, reproducible
and byte-identical plan files, options checked, parked bases held still, and the segment planner
interface driven with a stand-in for the OMPL search (sub-problem halving, goal ordering)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from mcdpr_ompl import (CollisionChecker, InputError, PlanningFailed, PlanOptions, capacity_margin, load_scene,
                        parse_scene, plan_scene, read_plan, write_plan)
from mcdpr_ompl.cli import main
from mcdpr_ompl.motion import heading_errors
from mcdpr_ompl.pipeline import _hold_still
from mcdpr_ompl.sampling import GOAL_MU_WORTH, SegmentResult
from oracle import brute_gaps, check_plan

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"


@pytest.fixture(scope="module")
def open_plan():
    scene = load_scene(SCENES / "open_floor.toml")
    return scene, plan_scene(scene, PlanOptions(seed=0, timings=False))


# ------------------------------------------------------------------------------- end to end
def test_open_floor_plan_is_a_valid_plan(open_plan):
    scene, plan = open_plan
    assert plan.stats.success and plan.stats.validated and plan.planner == "greedy"
    assert check_plan(plan, scene) == []
    s = plan.samples
    # every way-point passed exactly, in order
    assert np.array_equal(s.platform[0], scene.waypoint_array[0])
    for i in range(1, len(scene.waypoints)):
        last = np.flatnonzero(s.segment == i - 1)[-1]
        assert np.array_equal(s.platform[last], scene.waypoint_array[i])
    assert [rec.index for rec in plan.segments] == list(range(len(scene.waypoints) - 1))


def test_parked_bases_do_not_drift(open_plan):
    """A base that does not move keeps its position exactly (no 1e-15 m spline drift that a strict
    verifier would read as a sideways motion); every real step is far above rounding."""
    _, plan = open_plan
    b = plan.samples.bases
    d = np.hypot(*np.moveaxis(np.diff(b[:, :, :2], axis=0), -1, 0))
    assert ((d > 0) & (d < 1e-9)).sum() == 0
    assert (d == 0).any()


def test_holding_parked_bases_keeps_a_slow_start_along_the_heading():
    # sampling planner, paper_fig4 seed 6: a base started a real motion with steps of 6e-10 m
    # growing to 2e-9 m; freezing each sub-nanometre step made one 1e-8 m jump 51° off its heading
    rng = np.random.default_rng(2)
    T = 200
    bases = np.zeros((T, 4, 3))
    bases[:, :, :2] = rng.uniform(0, 5, (4, 2))[None]
    bases[:, 0, 2] = 0.3                                     # base 0: slow start along its heading
    steps = np.geomspace(1e-11, 1e-3, T - 1)
    s = np.concatenate([[0.0], np.cumsum(steps)])
    bases[:, 0, 0] += s * math.cos(0.3)
    bases[:, 0, 1] += s * math.sin(0.3)
    bases[:, 1, :2] += rng.normal(0, 1e-15, (T, 2))           # base 1: parked, spline drift only
    bases[:, 1, 2] = np.linspace(0, 1.0, T)                  # ... while turning in place
    # base 2: a slow start while turning, tiny steps along the turning heading (the real case)
    yaw = np.linspace(0.7, 0.2, T)
    bases[:, 2, 2] = yaw
    st = np.where(np.arange(T - 1) < 60, 8e-10, 1e-4)
    bases[1:, 2, 0] = bases[0, 2, 0] + np.cumsum(st * np.cos(0.5 * (yaw[1:] + yaw[:-1])))
    bases[1:, 2, 1] = bases[0, 2, 1] + np.cumsum(st * np.sin(0.5 * (yaw[1:] + yaw[:-1])))
    assert heading_errors(bases)[0].max() <= 1e-3
    held = _hold_still(bases)
    assert heading_errors(held)[0].max() <= 1e-3
    assert np.array_equal(held[:, 1, :2], np.broadcast_to(held[0, 1, :2], (T, 2)))   # exactly still
    assert np.abs(held[:, 0, :2] - bases[:, 0, :2]).max() < 1e-9                      # never off by > tol
    assert np.array_equal(held[-1, 0], bases[-1, 0])                                  # arrives exactly


# ------------------------------------------------------------------------------- plan files
def test_plan_file_round_trip_and_atomic(tmp_path, open_plan, monkeypatch):
    _, plan = open_plan
    out = tmp_path / "p.json"
    write_plan(out, plan)
    assert json.loads(out.read_text(encoding="utf-8"))["format"] == "mcdpr-plan/1"
    back = read_plan(out)
    assert np.allclose(back.samples.bases, plan.samples.bases)
    assert np.array_equal(back.samples.segment, plan.samples.segment)
    assert back.to_json() == plan.to_json()

    def boom(*a, **k):
        raise OSError("disk full")
    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        write_plan(tmp_path / "q.json", plan)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.json"]


def test_same_seed_same_bytes(tmp_path):
    outs = []
    for k in range(2):
        out = tmp_path / f"p{k}.json"
        assert main(["plan", str(SCENES / "open_floor.toml"), "--plan-out", str(out), "--no-timings", "--quiet"]) == 0
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    assert b'"plan_time_s"' not in outs[0]                   # no wall-clock time in a reproducible file


def test_plan_scene_is_reproducible(open_plan):
    scene, plan = open_plan
    again = plan_scene(scene, PlanOptions(seed=0, timings=False))
    assert again.to_json() == plan.to_json()


# ------------------------------------------------------------------------------- options
@pytest.mark.parametrize("key, value", [("splits", -1), ("attempts", 0), ("time_limit", "soon"),
                                        ("region_margin", float("nan")), ("base_box", -0.5), ("simplify", 1), ("improve_rounds", 1.5)])
def test_ompl_option_types_are_checked(key, value):
    scene = load_scene(SCENES / "open_floor.toml")
    with pytest.raises(InputError, match=f"planner.ompl.{key}"):
        plan_scene(scene, PlanOptions(planner="ompl", ompl={key: value}))


@pytest.mark.parametrize("kw", [{"mu_min": float("nan")}, {"seed": -1}, {"seed": 2**31}, {"seed": True}, {"seed": 1.5}])
def test_plan_options_are_checked(kw):
    with pytest.raises(InputError):
        plan_scene(load_scene(SCENES / "open_floor.toml"), PlanOptions(**kw))


# ------------------------------------------------------------------ sampling-planner adapter (no OMPL search)
def _fake_sampling_planner(monkeypatch, max_length):
    """Replace the OMPL search by a stand-in: it fails on sub-problems longer than ``max_length``
    and otherwise moves the platform straight with the bases parked; returns the call log."""
    calls = []

    def fake(problem, options, *, seed, mu_min=0.0, time_limit=None, **_):
        a, b = np.asarray(problem.start_platform), np.asarray(problem.goal_platform)
        d = float(np.linalg.norm(b - a))
        calls.append((a.copy(), b.copy(), seed))
        if d > max_length + 1e-12:
            return SegmentResult.failed("stand-in: too far", "too far")
        n = max(2, int(math.ceil(d / 0.01)) + 1)
        plat = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        plat[-1] = b
        return SegmentResult(np.repeat(problem.start_bases[None], n, axis=0), plat, {"iterations": 1})

    monkeypatch.setattr("mcdpr_ompl.sampling.planner.plan_segment", fake)
    return calls


def _two_waypoint_scene(tmp_path, p0, p1, start):
    text = f"""
name = "halving"
[floor]
bounds = [0.0, 0.0, 6.0, 6.0]
[start]
bases = {[list(map(float, b)) for b in start]}
[[waypoints]]
position = {list(map(float, p0))}
[[waypoints]]
position = {list(map(float, p1))}
"""
    path = tmp_path / "halving.toml"
    path.write_text(text)
    return load_scene(path)


# a square of bases holds the platform along the whole 0.4 m line without moving (µ >= 5.5 N)
SQUARE_START = [[2.4, 2.4, 0.785], [3.6, 2.4, 2.356], [3.6, 3.6, -2.356], [2.4, 3.6, -0.785]]


def test_failing_sub_problems_are_halved_up_to_splits_times(tmp_path, monkeypatch):
    p0, p1 = np.array([2.8, 3.0, 0.8]), np.array([3.2, 3.0, 0.8])
    scene = _two_waypoint_scene(tmp_path, p0, p1, SQUARE_START)
    # 0.4 m in one sub-problem; the stand-in only solves 0.1 m: needs two halvings
    calls = _fake_sampling_planner(monkeypatch, 0.1)
    plan = plan_scene(scene, PlanOptions(planner="ompl", ompl={"sub_length": 0.5, "splits": 2}, timings=False))
    lengths = [round(float(np.linalg.norm(b - a)), 6) for a, b, _ in calls]
    assert lengths[:3] == [0.4, 0.2, 0.1]
    solved = [(a, b) for a, b, _ in calls if np.linalg.norm(b - a) <= 0.1 + 1e-12]
    assert len(solved) == 4 and np.allclose(solved[0][0], p0) and np.array_equal(solved[-1][1], p1)
    for (a0, b0), (a1, b1) in zip(solved, solved[1:]):          # consecutive pieces join
        assert np.allclose(b0, a1)
    assert len({s for _, _, s in calls}) == len(calls)          # a new seed for every search
    assert plan.segments[0].planner == "ompl:RRTConnect" and plan.segments[0].history.sub_problems == 4
    assert check_plan(plan, scene) == []
    # with one halving allowed the 0.2 m pieces stay too long: a clean failure of the segment
    calls.clear()
    with pytest.raises(PlanningFailed, match="segment 0"):
        plan_scene(scene, PlanOptions(planner="ompl", ompl={"sub_length": 0.5, "splits": 1, "attempts": 1}))
    assert min(round(float(np.linalg.norm(b - a)), 6) for a, b, _ in calls) == 0.2


def test_goal_placements_are_offered_easiest_to_reach_first(tmp_path, monkeypatch):
    scene = _two_waypoint_scene(tmp_path, [2.8, 3.0, 0.8], [3.2, 3.0, 0.8], SQUARE_START)
    seen = {}

    def fake(problem, options, *, seed, mu_min=0.0, time_limit=None, **_):
        seen["goals"] = problem.goal_bases_sampler(np.random.default_rng(0), 20)
        seen["start"] = np.asarray(problem.start_bases)
        seen["q"] = np.asarray(problem.goal_platform)
        return SegmentResult.failed("stand-in", "stand-in")

    monkeypatch.setattr("mcdpr_ompl.sampling.planner.plan_segment", fake)
    with pytest.raises(PlanningFailed, match="stand-in"):
        plan_scene(scene, PlanOptions(planner="ompl", ompl={"splits": 0, "attempts": 1}))
    g, b = seen["goals"], seen["start"]
    assert g.shape[0] == 20
    checker = CollisionChecker.from_scene(scene)
    q = seen["q"]
    moved = np.hypot(g[..., 0] - b[None, :, 0], g[..., 1] - b[None, :, 1]).sum(axis=1)
    # misses of the straight move (8 interior states, platform moving from the start along)
    p0 = scene.waypoint_array[0]
    misses, score = [], []
    for goal, m in zip(g, moved):
        bad, worst = 0, math.inf
        for f in np.arange(1, 9) / 9:
            st = b + f * (goal - b)
            st[:, 2] = b[:, 2] + f * ((goal[:, 2] - b[:, 2] + math.pi) % (2 * math.pi) - math.pi)
            pf = p0 + f * (q - p0)
            mu = float(capacity_margin(st, pf, scene.robot))
            bad += int(checker.violations(st, pf) != 0 or mu <= 0)
            worst = min(worst, mu)
        misses.append(bad)
        score.append(m - GOAL_MU_WORTH * min(worst, 10.0))
    keys = list(zip(misses, score))
    assert all(k0[0] < k1[0] or (k0[0] == k1[0] and k0[1] <= k1[1] + 1e-12) for k0, k1 in zip(keys, keys[1:]))
    assert (checker.violations(g, np.broadcast_to(q, (20, 3))) == 0).all()
    assert (capacity_margin(g, np.broadcast_to(q, (20, 3)), scene.robot) > 0).all()


@pytest.mark.parametrize("name, shared", [("RRTstar", True), ("BITstar", True), ("RRTConnect", False)])
def test_optimising_planners_share_the_segment_budget_among_its_sub_problems(tmp_path, monkeypatch, name, shared):
    """An optimising planner uses all the time it is given: the first sub-problem must not take the whole
    segment's budget (before, RRT* solved none of the case study in 60 s per segment)."""
    p0, p1 = np.array([2.8, 3.0, 0.8]), np.array([3.2, 3.0, 0.8])
    scene = _two_waypoint_scene(tmp_path, p0, p1, SQUARE_START)
    budgets = []

    def fake(problem, options, *, seed, mu_min=0.0, time_limit=None, **_):
        budgets.append(time_limit)
        a, b = np.asarray(problem.start_platform), np.asarray(problem.goal_platform)
        n = max(2, int(math.ceil(float(np.linalg.norm(b - a)) / 0.01)) + 1)
        plat = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        plat[-1] = b
        return SegmentResult(np.repeat(problem.start_bases[None], n, axis=0), plat, {"iterations": 1})

    monkeypatch.setattr("mcdpr_ompl.sampling.planner.plan_segment", fake)
    plan_scene(scene, PlanOptions(planner="ompl", timings=False, margin={"enabled": False},
                                  ompl={"planner": name, "sub_length": 0.1, "time_limit": 40.0}))
    n = len(budgets)
    assert n >= 4                                             # 0.4 m in sub-problems about 0.1 m apart
    if shared:        # 40 s / n, then 40 s / (n - 1), ... of what is left (the stand-in takes no time)
        assert budgets == pytest.approx([40.0 / (n - k) for k in range(n)], abs=0.5)
    else:             # a first-solution planner stops when solved: it may use all that is left
        assert all(b == pytest.approx(40.0, abs=2.0) for b in budgets)


# ---------------------------------------------------------------------------- fast, honest failure
CORNER = """
name = "corner"
[floor]
bounds = [0.0, 0.0, 6.0, 5.0]
[[waypoints]]
position = [3.0, 2.5, 0.8]
[[waypoints]]
position = [0.05, 0.05, 0.8]
"""


@pytest.mark.parametrize("planner", ["greedy", "ompl"])
def test_an_unreachable_way_point_fails_before_any_segment_is_planned(planner):
    """A way-point in a floor corner: no base placement holds the platform there. The placement
    search finds none and the run fails before the first segment starts, naming the way-point."""
    scene = parse_scene(CORNER)
    events = []
    with pytest.raises(PlanningFailed, match=r"way-point 1 \[0\.05, 0\.05, 0\.8\] is unreachable") as exc:
        plan_scene(scene, PlanOptions(planner=planner, seed=0), progress=events.append)
    assert exc.value.reason == "way-point unreachable" and exc.value.segment == 0
    assert not [e for e in events if e.kind == "segment"]          # no planner ran


def test_the_boxed_in_way_point_fails_fast_too():
    scene = load_scene(ROOT / "tests" / "fixtures" / "infeasible" / "boxed_in.toml")
    with pytest.raises(PlanningFailed, match="way-point 1 .* is unreachable"):
        plan_scene(scene, PlanOptions(seed=0))


@pytest.mark.parametrize("name", ["paper_fig4", "open_floor", "narrow_gap", "warehouse_posts", "custom_robot"])
def test_the_reachability_check_accepts_every_way_point_the_planners_reach(name):
    """Both planners solve every shipped scene (tests/test_compare.py): the check must find a valid
    placement at each of their way-points, with room to spare."""
    from mcdpr_ompl.placement import waypoint_margins
    scene = load_scene(SCENES / f"{name}.toml")
    m = waypoint_margins(scene)
    assert m.shape == (len(scene.waypoints),) and (m > 0.5).all(), m


@pytest.mark.parametrize("segment_planner", ["RRTConnect", "BITstar"])
def test_the_lift_plans_the_low_stretch_of_a_solved_segment_again_above_the_threshold(tmp_path, monkeypatch,
                                                                                    segment_planner):
    # a segment that dips: the bases stay parked on a square while the platform detours from p0 past
    # (3.0, 2.6) (µ 3 N there) to p1; its ends hold 5.5 N. Lifted to 4 N, the dip must go
    import time
    from mcdpr_ompl.motion import BASE_SPACING, PLATFORM_SPACING
    from mcdpr_ompl.sampling import planner as planner_module
    from mcdpr_ompl.sampling.planner import OmplSegmentPlanner
    from mcdpr_ompl.task import SegmentPlan, SegmentTask, Status
    from oracle import brute_base_depths, oracle_lp_margin
    p0, via, p1 = np.array([2.8, 3.0, 0.8]), np.array([3.0, 2.6, 0.8]), np.array([3.2, 3.0, 0.8])
    scene = _two_waypoint_scene(tmp_path, p0, p1, SQUARE_START)
    opts = PlanOptions(planner="ompl", seed=3, timings=False, clearance=0.03,
                       ompl={"iterations": 3000, "planner": segment_planner})
    planner = OmplSegmentPlanner(scene, opts, CollisionChecker.from_scene(scene))
    used, real = [], planner_module.plan_segment

    def spy(problem, options, **kw):
        used.append(options.planner)
        return real(problem, options, **kw)
    monkeypatch.setattr(planner_module, "plan_segment", spy)
    budgets, real_lifted = [], planner_module._lifted

    def lifted_spy(*args, **kw):
        budgets.append(args[6] - args[7]())          # deadline - clock(): this threshold's time
        return real_lifted(*args, **kw)
    monkeypatch.setattr(planner_module, "_lifted", lifted_spy)
    leg = lambda a, b: a + np.linspace(0.0, 1.0, 60)[:, None] * (b - a)        # noqa: E731 (steps < 1 cm)
    plat = np.concatenate([leg(p0, via), leg(via, p1)[1:]])
    bases = np.repeat(np.asarray(SQUARE_START)[None], plat.shape[0], axis=0)
    mu = capacity_margin(bases, plat, scene.robot)
    assert mu.min() < 3.5 and min(mu[0], mu[-1]) > 5.0                      # the set-up: a dip, high ends
    task = SegmentTask(0, bases[0], p0, p1, scene, opts, time.perf_counter, lift_to=(4.0,))
    out = planner._lift(task, SegmentPlan(Status.SOLVED, bases.copy(), plat.copy(), mu.copy()),
                        planner.strict)
    assert out.details["lift"]["reached"] == 4.0
    # each threshold gets LIFT_TIME_FACTOR times the raised tries' time
    assert budgets and budgets[0] == pytest.approx(planner_module.LIFT_TIME_FACTOR * opts.margin.trial_time_limit,
                                                   abs=0.2) and planner_module.LIFT_TIME_FACTOR > 1
    assert used and set(used) == {"RRTConnect"}           # a repair: the first solution, whatever the planner
    b, p = out.bases, out.platform
    assert np.array_equal(b[0], bases[0]) and np.array_equal(p[0], p0) and np.array_equal(p[-1], p1)
    assert (capacity_margin(b, p, scene.robot) > 4.0).all() and np.allclose(out.mu, capacity_margin(b, p, scene.robot))
    k = int(np.argmin(out.mu))
    assert oracle_lp_margin(b[k:k + 1], p[k:k + 1], scene.robot)[0] > 2.0    # the LP's own margin, s >= µ/2
    assert np.linalg.norm(np.diff(p, axis=0), axis=1).max() <= PLATFORM_SPACING + 1e-12
    assert np.hypot(*np.diff(b[..., :2], axis=0).transpose(2, 0, 1)).max() <= BASE_SPACING + 1e-12
    floor, _, pair = brute_base_depths(b[..., :2], [], 0.03, base_radius=scene.robot.base_radius,
                                       bounds=scene.bounds)
    assert floor.max() <= 0.0 and pair.max() <= 1e-5         # on the floor; bases apart by the clearance
    # a threshold above the start's own µ (5.52 N) fails; then bisection: half-way between the path's
    # smallest µ and it succeeds; each next step, half-way between the lifted path's smallest µ and the
    # last failed threshold, lies above the start's µ and fails, until LIFT_FAILURES have failed or
    # the step is too small
    task = SegmentTask(0, bases[0], p0, p1, scene, opts, time.perf_counter, lift_to=(7.0,))
    half = planner._lift(task, SegmentPlan(Status.SOLVED, bases.copy(), plat.copy(), mu.copy()), planner.strict)
    mid = 0.5 * (mu.min() + 7.0)
    tries = half.details["lift"]["tries"]
    lifted_mu = capacity_margin(half.bases, half.platform, scene.robot)
    steps, low = [7.0], lifted_mu.min()         # the documented rule, from the lifted path's smallest µ
    while len(steps) < planner_module.LIFT_FAILURES:
        nxt = 0.5 * (low + steps[-1])
        if nxt - low < planner_module.LIFT_HALF_GAP * steps[-1]:
            break
        steps.append(nxt)
    assert len(steps) >= 2                                      # at least one step after the success
    assert [t["reason"] == "lifted" for t in tries] == [False, True] + [False] * (len(steps) - 1)
    assert [t["mu_floor"] for t in tries] == [7.0, pytest.approx(mid)] + [pytest.approx(v) for v in steps[1:]]
    assert half.details["lift"]["reached"] == pytest.approx(mid) and (lifted_mu > mid).all()
    # a threshold the path already keeps: nothing to lift, the path is kept as it was
    task = SegmentTask(0, bases[0], p0, p1, scene, opts, time.perf_counter, lift_to=(2.0,))
    kept = planner._lift(task, SegmentPlan(Status.SOLVED, bases.copy(), plat.copy(), mu.copy()), planner.strict)
    assert "lift" not in kept.details and np.array_equal(kept.platform, plat)


def test_only_the_plans_last_segment_is_planned_and_lifted_as_final(tmp_path, monkeypatch, intercept_segment_plans):
    """SegmentTask.final (a new end placement there may come from the pooled search) reaches the
    sampling planner for the plan's last segment only, in its tries and in its lift (the lift's
    ``pooled``)."""
    import time
    from mcdpr_ompl.sampling import planner as planner_module
    from mcdpr_ompl.sampling.planner import OmplSegmentPlanner
    from mcdpr_ompl.task import SegmentPlan, SegmentTask, Status
    scene = load_scene(SCENES / "open_floor.toml")
    seen, pooled, real_lifted = [], [], planner_module._lifted

    def lifted_spy(*args, **kw):
        pooled.append(kw.get("pooled"))
        return real_lifted(*args, **kw)
    monkeypatch.setattr(planner_module, "_lifted", lifted_spy)
    intercept_segment_plans(lambda task: seen.append((task.index, task.final)))
    plan_scene(scene, PlanOptions.from_scene(scene, planner="ompl", seed=1, timings=False,
                                             ompl={"iterations": 3000}))
    n = len(scene.waypoints) - 1
    assert {i for i, _ in seen} == set(range(n)) and n >= 2
    assert {i for i, final in seen if final} == {n - 1}
    # the lift hands task.final on as pooled, both ways
    p0, p1 = np.array([2.8, 3.0, 0.8]), np.array([3.2, 3.0, 0.8])
    two = _two_waypoint_scene(tmp_path, p0, p1, SQUARE_START)
    opts = PlanOptions(planner="ompl", seed=3, timings=False, ompl={"iterations": 300})
    planner = OmplSegmentPlanner(two, opts, CollisionChecker.from_scene(two))
    plat = p0 + np.linspace(0.0, 1.0, 40)[:, None] * (p1 - p0)
    bases = np.repeat(np.asarray(SQUARE_START)[None], plat.shape[0], axis=0)
    mu = capacity_margin(bases, plat, two.robot)
    pooled.clear()
    for final in (True, False):
        task = SegmentTask(0, bases[0], p0, p1, two, opts, time.perf_counter, lift_to=(float(mu.min()) + 0.5,),
                           final=final)
        planner.lift(task, SegmentPlan(Status.SOLVED, bases.copy(), plat.copy(), mu.copy()))
    assert pooled[:1] == [True] and pooled[-1] is False and set(pooled) == {True, False}


def test_the_lift_tries_a_failed_threshold_again_once_the_path_has_risen_towards_it(tmp_path, monkeypatch):
    """A threshold that failed from a low path (here: a stretch planner out of time at 4 N) is tried once
    more after the bisection below it raised the path at least half-way to it: fewer, shorter stretches
    lie below it then. The dip of the test above, with the first try at 4 N made to fail."""
    import time
    from mcdpr_ompl.sampling import planner as planner_module
    from mcdpr_ompl.sampling.planner import OmplSegmentPlanner
    from mcdpr_ompl.task import SegmentPlan, SegmentTask, Status
    p0, via, p1 = np.array([2.8, 3.0, 0.8]), np.array([3.0, 2.6, 0.8]), np.array([3.2, 3.0, 0.8])
    scene = _two_waypoint_scene(tmp_path, p0, p1, SQUARE_START)
    opts = PlanOptions(planner="ompl", seed=3, timings=False, clearance=0.03, ompl={"iterations": 3000})
    planner = OmplSegmentPlanner(scene, opts, CollisionChecker.from_scene(scene))
    real_lifted, calls = planner_module._lifted, []

    def first_four_fails(bases, plat, mu, at_tau, *args, **kw):
        calls.append(at_tau.mu_min)
        if at_tau.mu_min == 4.0 and calls.count(4.0) == 1:
            return None, "time limit"
        return real_lifted(bases, plat, mu, at_tau, *args, **kw)
    monkeypatch.setattr(planner_module, "_lifted", first_four_fails)
    leg = lambda a, b: a + np.linspace(0.0, 1.0, 60)[:, None] * (b - a)        # noqa: E731
    plat = np.concatenate([leg(p0, via), leg(via, p1)[1:]])
    bases = np.repeat(np.asarray(SQUARE_START)[None], plat.shape[0], axis=0)
    mu = capacity_margin(bases, plat, scene.robot)
    task = SegmentTask(0, bases[0], p0, p1, scene, opts, time.perf_counter, lift_to=(4.0,))
    out = planner._lift(task, SegmentPlan(Status.SOLVED, bases.copy(), plat.copy(), mu.copy()), planner.strict)
    tries = out.details["lift"]["tries"]
    assert calls[0] == 4.0 and calls[-1] == 4.0 and calls.count(4.0) == 2
    assert tries[0] == {"mu_floor": 4.0, "reason": "time limit"} and tries[-1] == {"mu_floor": 4.0, "reason": "lifted"}
    assert tries[1]["mu_floor"] == pytest.approx(0.5 * (mu.min() + 4.0)) and tries[1]["reason"] == "lifted"
    assert out.details["lift"]["reached"] == 4.0 and (capacity_margin(out.bases, out.platform, scene.robot) > 4.0).all()


def _parked_path(a, b, n=60):
    """The square of bases parked while the platform moves straight from a to b in n samples."""
    plat = np.asarray(a) + np.linspace(0.0, 1.0, n)[:, None] * (np.asarray(b) - np.asarray(a))
    return np.repeat(np.asarray(SQUARE_START, float)[None], n, axis=0), plat


def test_the_sampling_planner_lifts_what_it_solved_and_a_low_end_gets_a_new_placement(tmp_path, monkeypatch):
    # the segment ends where the parked square holds only 3 N: lifted to 4 N, the bases must move to
    # a new end placement
    import time
    from mcdpr_ompl.sampling.planner import OmplSegmentPlanner
    from mcdpr_ompl.task import SegmentPlan, SegmentTask, Status
    p0, end = np.array([2.8, 3.0, 0.8]), np.array([3.0, 2.6, 0.8])
    scene = _two_waypoint_scene(tmp_path, p0, end, SQUARE_START)
    opts = PlanOptions(planner="ompl", seed=3, timings=False, clearance=0.03, ompl={"iterations": 3000})
    planner = OmplSegmentPlanner(scene, opts, CollisionChecker.from_scene(scene))
    bases, plat = _parked_path(p0, end)
    mu = capacity_margin(bases, plat, scene.robot)
    assert mu[-1] < 3.5 < 5.0 < mu[0]
    # plan() hands what it solved to the lift: its own search is replaced by the parked path
    monkeypatch.setattr(planner, "_once", lambda task, attempt, left, strict:
                        SegmentPlan(Status.SOLVED, bases.copy(), plat.copy(), mu.copy()))
    out = planner.plan(SegmentTask(0, bases[0], p0, end, scene, opts, time.perf_counter, lift_to=(4.0,)))
    assert out.solved and out.details["lift"]["reached"] == 4.0
    assert np.array_equal(out.platform[-1], end) and np.array_equal(out.bases[0], bases[0])
    assert not np.allclose(out.bases[-1], bases[-1])                          # a new end placement
    assert (capacity_margin(out.bases, out.platform, scene.robot) > 4.0).all()
    assert "lift" in out.times
    # without lift_to nothing is lifted
    out = planner.plan(SegmentTask(0, bases[0], p0, end, scene, opts, time.perf_counter))
    assert "lift" not in out.details and np.array_equal(out.bases, bases)


def test_the_pipeline_hands_each_try_the_thresholds_that_failed_before_it(intercept_segment_plans):
    from mcdpr_ompl.task import SegmentPlan
    seen = []

    def failing_raised_tries(task):
        seen.append((task.index, task.options.mu_min, task.lift_to))
        if task.options.mu_min > 0:
            return SegmentPlan.failed("stand-in: raised tries fail", "stand-in")
        return None

    intercept_segment_plans(failing_raised_tries)
    scene = load_scene(SCENES / "open_floor.toml")
    plan_scene(scene, PlanOptions(seed=0, timings=False, margin={"schedule": (0.5, 0.25)}))
    for i in sorted({i for i, _, _ in seen}):
        calls = [(tau, lift) for k, tau, lift in seen if k == i]
        assert calls[-1][0] == 0.0 and len(calls) >= 2
        taus = [tau for tau, _ in calls]
        assert [lift for _, lift in calls] == [tuple(taus[:j]) for j in range(len(calls))]


def test_progress_steps_name_the_threshold_they_count_attempts_at():
    """The greedy planner counts its attempts afresh at each raised threshold; the progress events say
    which threshold, so that a count never runs backwards under one label."""
    events = []
    scene = load_scene(Path(__file__).parent / "fixtures" / "post_on_the_line.toml")
    plan_scene(scene, PlanOptions(seed=0), progress=events.append)
    steps = [e for e in events if e.kind == "step"]
    assert steps and all(e.what.startswith("µ > ") and e.what.endswith("attempt") for e in steps)
    last = {}
    for e in steps:
        key = (e.segment, e.what)
        assert e.done >= last.get(key, -1), key
        last[key] = e.done
    # several thresholds on some segment (µ as the objective tries them largest first)
    per_segment = {}
    for seg, what in last:
        per_segment.setdefault(seg, set()).add(what)
    assert max(len(v) for v in per_segment.values()) >= 2


def test_segments_planned_with_different_clearances_each_keep_their_own_through_the_whole_plan_passes(monkeypatch):
    """Where the preferred clearance is dropped on one segment (here the last way-point is 1 cm above a
    table), the whole-plan passes (turns relaxed, rounds of partial shortcuts) check every segment at
    its own clearance, segment by segment, not at the plan's smallest: on random scene 401 they had
    brought two bases of a segment planned at 3 cm into contact. The final plan keeps each segment's
    recorded clearance, by brute-force geometry."""
    from mcdpr_ompl import pipeline
    scene = load_scene(ROOT / "tests" / "fixtures" / "mixed_clearance.toml")
    calls, real = [], pipeline._shortcut_rounds

    def spy(bases, plat, seg, base_ev, seg_ev, *args, by_segment=False, **kw):
        calls.append((base_ev, seg_ev, by_segment))
        return real(bases, plat, seg, base_ev, seg_ev, *args, by_segment=by_segment, **kw)
    monkeypatch.setattr(pipeline, "_shortcut_rounds", spy)
    plan = plan_scene(scene, PlanOptions.from_scene(scene, seed=0, timings=False))
    levels = [r.details["clearance"] for r in plan.segments]
    assert levels == [0.03, 0.0] and plan.stats.clearance == 0.0
    whole = [c for c in calls if isinstance(c[1], list)]           # the assembled plan's call
    assert len(whole) == 1
    base_ev, seg_ev, by_segment = whole[0]
    assert by_segment and base_ev is seg_ev
    assert [(ev.checker.base_margin, ev.checker.cable_margin) for ev in seg_ev] == [(c, c) for c in levels]
    S = plan.samples
    for k, c in enumerate(levels):
        m = S.segment == k
        gaps = brute_gaps(S.bases[m], S.platform[m], scene)
        assert min(gaps) >= c - 1e-6, (k, gaps)


def test_a_segment_after_one_planned_without_the_preferred_clearance_starts_clear_and_keeps_it():
    """Random scene 502: the first segment is planned without the preferred 3 cm and ends within it.
    The next one is planned with 3 cm from a nearby placement that keeps it, the move there (the
    platform held at way-point 1) appended to the first; so the next segments keep 3 cm (they were not: the smaller clearance passed from
    segment to segment, bases 1-4 mm from the obstacles all the way). Checked by brute-force
    geometry and by the oracle."""
    scene = load_scene(ROOT / "tests" / "fixtures" / "clearance_cascade.toml")
    plan = plan_scene(scene, PlanOptions.from_scene(scene, seed=0, timings=False, margin={"enabled": False}))
    levels = [r.details["clearance"] for r in plan.segments]
    assert levels == [0.0, 0.03, 0.03]
    moved = plan.segments[0].details["cleared"]
    assert moved["clearance"] == 0.03 and moved["mu"] >= 0.97 * plan.segments[0].mu_min - 1e-9
    S = plan.samples
    end = int(np.flatnonzero(S.segment == 0)[-1])            # way-point 1, where segment 1 starts
    assert np.allclose(S.platform[end], scene.waypoints[1].position)
    assert min(brute_gaps(S.bases[end:end + 1], S.platform[end:end + 1], scene)) >= 0.03 - 1e-6
    for k, c in enumerate(levels):
        m = S.segment == k
        gaps = brute_gaps(S.bases[m], S.platform[m], scene)
        assert min(gaps) >= c - 1e-6, (k, gaps)
    assert check_plan(plan, scene) == []
