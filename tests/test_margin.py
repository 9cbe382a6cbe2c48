"""µ as the objective: segments are planned with the validity threshold raised to fractions of the
scene's µ bound first, the user's --mu-min last; --first-solution keeps the first-solution planner."""

from __future__ import annotations

import time

import numpy as np
import pytest

from mcdpr_ompl import InputError, PlanOptions, load_scene, plan_scene
from mcdpr_ompl.options import MarginOptions, iteration_bound
from mcdpr_ompl.pipeline import ladder, raised_options, thresholds
from mcdpr_ompl.scenes import path
from oracle import check_plan, oracle_lp_margin


def test_thresholds_lie_between_the_floor_and_the_start_and_end_on_the_floor():
    opts = PlanOptions(planner="ompl", mu_min=0.5, margin={"schedule": (0.6, 0.4, 0.2, 0.1)})
    # bound 4 N: 2.4, 1.6, 0.8, 0.4 -> 0.4 is under the floor; a start at 2.0 N drops 2.4
    assert thresholds(opts, 4.0, 2.0) == pytest.approx([1.6, 0.8, 0.5])
    assert thresholds(opts, 4.0, 10.0) == pytest.approx([2.4, 1.6, 0.8, 0.5])
    assert thresholds(opts, None, 10.0) == [0.5]
    assert thresholds(PlanOptions(margin={"enabled": False}), 4.0, 10.0) == [0.0]


def test_a_start_below_a_level_adds_a_threshold_just_below_its_margin():
    # a segment that starts where the previous one left little margin would drop to the next level
    m = {"schedule": (0.6, 0.4, 0.2)}                        # bound 10 N: 6, 4, 2
    opts = PlanOptions(planner="ompl", margin=m)
    assert thresholds(opts, 10.0, 3.5) == pytest.approx([0.85 * 3.5, 2.0, 0.0])
    assert thresholds(opts, 10.0, 4.4) == pytest.approx([4.0, 2.0, 0.0])        # 3.74 is not above 4 + 0.5
    assert thresholds(opts, 10.0, 5.5) == pytest.approx([0.85 * 5.5, 4.0, 2.0, 0.0])
    assert thresholds(opts, 10.0, 2.1) == pytest.approx([2.0, 0.0])
    assert thresholds(opts, 10.0, 1.0) == pytest.approx([0.85, 0.0])            # above the floor by 0.85
    assert thresholds(opts, 10.0, 100.0) == pytest.approx([6.0, 4.0, 2.0, 0.0])  # the start caps nothing
    # a start without margin: nothing above the start's µ; a negative floor is refused (µ > 0 is the rule)
    assert thresholds(opts, 10.0, -1.0) == pytest.approx([0.0])
    with pytest.raises(InputError, match="mu_min"):
        PlanOptions(planner="ompl", mu_min=-5.0, margin=m)
    off = PlanOptions(planner="ompl", margin={**m, "start_share": 0.0})
    assert thresholds(off, 10.0, 3.5) == pytest.approx([2.0, 0.0])
    greedy = PlanOptions(planner="greedy", margin={**m, "greedy_extra": (0.3,)})  # 6, 4, 3, 2
    assert thresholds(greedy, 10.0, 5.9) == pytest.approx([0.85 * 5.9, 4.0, 3.0, 2.0, 0.0])
    assert thresholds(greedy, 10.0, 3.9) == pytest.approx([3.0, 2.0, 0.0])     # 3.3 is close to 3


def test_the_greedy_planner_also_tries_the_steps_in_between():
    """It cannot lift a solved segment towards the thresholds that failed, as the sampling planner does."""
    m = {"schedule": (0.6, 0.4, 0.2), "greedy_extra": (0.5, 0.3, 0.4)}
    assert thresholds(PlanOptions(planner="greedy", margin=m), 10.0, 100.0) == pytest.approx([6, 5, 4, 3, 2, 0])
    assert thresholds(PlanOptions(planner="ompl", margin=m), 10.0, 100.0) == pytest.approx([6, 4, 2, 0])
    assert thresholds(PlanOptions(planner="auto", margin=m), 10.0, 100.0) == pytest.approx([6, 4, 2, 0])
    rungs = ladder(PlanOptions(planner="auto", margin=m))          # the ladder's greedy rung is greedy
    assert thresholds(rungs[0].options, 10.0, 100.0) == pytest.approx([6, 5, 4, 3, 2, 0])
    assert thresholds(rungs[1].options, 10.0, 100.0) == pytest.approx([6, 4, 2, 0])
    default = thresholds(PlanOptions(planner="greedy"), 10.0, 100.0)
    assert default == pytest.approx([6, 5, 4, 3, 2, 1, 0.5, 0])


def test_raised_tries_get_the_quick_sampling_budget_and_the_floor_the_full_one():
    opts = PlanOptions(planner="ompl", ompl={"iterations": 20000, "time_limit": 60.0, "attempts": 3},
                       margin={"trial_iterations": 1000, "trial_time_limit": 4.0})
    quick = raised_options(opts, 2.0)
    assert (quick.mu_min, quick.ompl.iterations, quick.ompl.time_limit, quick.ompl.attempts) == (2.0, 1000, 4.0, 1)
    assert raised_options(opts, 0.0) is opts


@pytest.mark.parametrize("bad", [{"schedule": (0.2, 0.6)}, {"schedule": (1.5,)}, {"schedule": "high"},
                                 {"trial_iterations": 0}, {"trial_time_limit": -1.0}, {"enabled": "yes"},
                                 {"greedy_extra": (0.5, 1.0)}, {"greedy_extra": 0.5}, {"start_share": 1.0},
                                 {"start_share": -0.1}, {"start_share": "high"}])
def test_margin_options_are_checked(bad):
    with pytest.raises(InputError, match="margin"):
        MarginOptions(**bad)


@pytest.fixture(scope="module")
def fig4():
    return load_scene(path("paper_fig4"))


@pytest.fixture(scope="module")
def plans(fig4):
    return {m: plan_scene(fig4, PlanOptions(seed=0, timings=False, margin={"enabled": m})) for m in (True, False)}


def test_each_segment_record_gives_the_final_plans_mu_before_and_after(plans):
    # mu_after is µ at the segment's last sample, mu_before the start placement's (the sample before the
    # segment's first) with the platform at the target way-point, as the final plan has them: the
    # post-optimisation turns the bases at the way-points after the planners reported theirs
    from mcdpr_ompl.statics import capacity_margin
    for plan in plans.values():
        s = plan.samples
        for r in plan.segments:
            assert r.mu_after == s.mu[r.sample_stop - 1], r.index
            start = s.bases[max(r.sample_start - 1, 0)]
            assert r.mu_before == pytest.approx(capacity_margin(start, plan.waypoints[r.to], plan.robot), abs=1e-12)
            assert np.allclose(s.platform[r.sample_stop - 1], plan.waypoints[r.to], atol=1e-9)


def test_the_margin_raises_the_smallest_mu_of_the_case_study(fig4, plans):
    raised, first = plans[True], plans[False]
    bound = raised.stats.mu_bound
    assert first.stats.mu_bound is None
    # independent check of µ: the LP oracle at the sample the plan reports as its smallest µ
    s = raised.samples
    k = int(np.argmin(s.mu))
    lp = oracle_lp_margin(s.bases[k:k + 1], s.platform[k:k + 1], raised.robot)[0]
    assert raised.stats.mu_min > 0.4 * bound      # the margin the raised plan keeps, at its worst sample,
    assert lp > 0.25 * bound                      # and the LP's own margin there (s >= µ/2, see test_statics)
    # the raised plan holds every segment above a floor that the first-solution plan dips below
    floor = min(rec.details["mu_floor"] for rec in raised.segments)
    assert raised.stats.mu_min > floor > first.stats.mu_min and floor >= 0.4 * bound
    assert check_plan(raised, fig4) == []
    for rec in raised.segments:                   # every segment kept the floor it was planned with
        assert rec.mu_min > rec.details["mu_floor"]
        assert all(t["mu_floor"] > rec.details["mu_floor"] for t in rec.details["margin_trials"])


def test_the_mu_floor_stays_a_hard_floor(fig4):
    plan = plan_scene(fig4, PlanOptions(seed=0, timings=False, mu_min=1.0))
    assert plan.stats.mu_min > 1.0
    assert all(rec.details["mu_floor"] >= 1.0 for rec in plan.segments)


def test_autos_greedy_rung_tries_the_steps_in_between_and_its_sampling_rung_does_not(intercept_segment_plans):
    from mcdpr_ompl.task import SegmentPlan
    seen = []

    def greedy_fails_raised(task):
        seen.append((task.index, task.options.planner, task.options.mu_min))
        if task.options.planner == "greedy" and (task.options.mu_min > 0 or task.index == 0):
            return SegmentPlan.failed("stand-in: greedy fails", "stand-in")     # segment 0 goes on to sampling
        return None

    intercept_segment_plans(greedy_fails_raised)
    scene = load_scene(path("open_floor"))
    plan = plan_scene(scene, PlanOptions(planner="auto", seed=0, timings=False, clearance=0.0,
                                         margin={"schedule": (0.6, 0.4), "greedy_extra": (0.5,)}))
    bound = plan.stats.mu_bound
    first = [(planner, tau) for i, planner, tau in seen if i == 0]
    assert [tau for planner, tau in first if planner == "greedy"] == pytest.approx([0.6 * bound, 0.5 * bound,
                                                                                   0.4 * bound, 0.0])
    sampling = [tau for planner, tau in first if planner == "ompl"]
    assert sampling and sampling[0] == pytest.approx(0.6 * bound)
    assert all(tau == pytest.approx(0.6 * bound) or tau == pytest.approx(0.4 * bound) or tau == 0.0
               for tau in sampling)


def test_each_segment_but_the_last_wishes_for_an_end_placement_above_the_next_ones_top_threshold(
        intercept_segment_plans):
    seen = []
    intercept_segment_plans(lambda task: seen.append((task.index, task.end_mu)))
    scene = load_scene(path("open_floor"))
    plan = plan_scene(scene, PlanOptions(seed=0, timings=False, margin={"schedule": (0.5, 0.25)}))
    n = len(scene.waypoints) - 1
    assert sorted({i for i, _ in seen}) == list(range(n))
    for i, wish in seen:
        assert wish == (0.0 if i == n - 1 else pytest.approx(0.5 * plan.stats.mu_bound))
    seen.clear()
    plan_scene(scene, PlanOptions(seed=0, timings=False, mu_min=0.5, margin={"enabled": False}))
    assert {wish for _, wish in seen} == {0.0}              # --first-solution: no wish, whatever the floor


def test_the_sampling_planner_ends_a_segment_where_the_next_one_can_keep_the_wished_margin():
    # custom_robot's first segment: the random placements at way-point 1 hold ~1.5 N at best; the
    # greedy climb of the end placements (asked for by end_mu) finds far more there
    import time
    from mcdpr_ompl.geometry import CollisionChecker
    from mcdpr_ompl.pipeline import initial_placement
    from mcdpr_ompl.sampling.planner import GOAL_END_MARGIN, OmplSegmentPlanner
    from mcdpr_ompl.statics import capacity_margin
    from mcdpr_ompl.task import SegmentTask
    scene = load_scene(path("custom_robot"))
    opts = PlanOptions(planner="ompl", seed=2, timings=False, ompl={"iterations": 3000})
    planner = OmplSegmentPlanner(scene, opts, CollisionChecker.from_scene(scene))
    wps = scene.waypoint_array
    start, _ = initial_placement(scene, planner.checker, np.random.default_rng(2))
    wish = 4.0
    ends = {}
    for end_mu in (0.0, wish):
        out = planner.plan(SegmentTask(0, start, wps[0], wps[1], scene, opts, time.perf_counter, end_mu=end_mu))
        assert out.solved
        assert np.array_equal(out.platform[-1], wps[1])
        ends[end_mu] = float(capacity_margin(out.bases[-1], wps[1], scene.robot))   # µ there, recomputed
    assert ends[0.0] < wish                 # without the wish the end placement holds less ...
    assert ends[wish] > GOAL_END_MARGIN * wish > ends[0.0]     # ... with it, more than asked for


def _first_solutions_only(monkeypatch):
    """Every raised try fails and the floor's path comes without the planner's own lift: a plan
    keeps its first solutions' low µ, unless the assembled plan's lowest segments are lifted."""
    from dataclasses import replace as dc_replace
    from mcdpr_ompl import pipeline
    from mcdpr_ompl.task import SegmentPlan
    real = pipeline.segment_planner

    def first_solutions(scene, opts, checker):
        inner = real(scene, opts, checker)

        class FloorOnly:
            label, checker = inner.label, inner.checker

            def plan(self, task):
                if task.options.mu_min > 0:
                    return SegmentPlan.failed("stand-in: raised tries fail", "stand-in")
                return inner.plan(dc_replace(task, lift_to=()))

            def __getattr__(self, name):
                return getattr(inner, name)
        return FloorOnly()

    monkeypatch.setattr(pipeline, "segment_planner", first_solutions)


def test_the_plans_lowest_segment_is_lifted_once_assembled(monkeypatch):
    _first_solutions_only(monkeypatch)
    scene = load_scene(path("open_floor"))
    plans = {n: plan_scene(scene, PlanOptions(planner="ompl", seed=1, timings=False, margin={"bottleneck_lifts": n}))
             for n in (0, 3)}
    low, lifted = plans[0], plans[3]
    assert all("bottleneck_lift" not in r.details for r in low.segments)
    notes = [r.details["bottleneck_lift"] for r in lifted.segments if "bottleneck_lift" in r.details]
    assert notes and notes[0]["kept"] and notes[0]["mu_after"] > notes[0]["mu_before"]
    # the lift raised the plan's smallest µ, checked by the LP oracle at each plan's worst sample
    assert lifted.stats.mu_min > 1.05 * low.stats.mu_min
    lp = [oracle_lp_margin(p.samples.bases[k:k + 1], p.samples.platform[k:k + 1], p.robot)[0]
          for p in (low, lifted) for k in [int(np.argmin(p.samples.mu))]]
    assert lp[1] > lp[0]
    assert check_plan(lifted, scene) == []
    # the way-points' samples are where they were: only the segments' insides changed
    for p in (low, lifted):
        for r in p.segments:
            assert np.allclose(p.samples.platform[r.sample_stop - 1], p.waypoints[r.to], atol=1e-9)


def test_segments_about_as_low_as_the_lowest_are_lifted_together(monkeypatch):
    # the case study's first solutions (seed 2): once the lowest segment is lifted, two segments hold the
    # plan's µ min within 5 % of each other; lifting one alone gains the plan nothing, the two together do
    _first_solutions_only(monkeypatch)
    scene = load_scene(path("paper_fig4"))
    # (the raised tries on their iterations: no wall-clock cap, the same plans under any load)
    plans = {n: plan_scene(scene, iteration_bound(PlanOptions(planner="ompl", seed=2, timings=False,
                                                              margin={"bottleneck_lifts": n})))
             for n in (1, 3)}
    one, more = plans[1], plans[3]
    groups = [r for r in more.segments if "with" in r.details.get("bottleneck_lift", {})]
    assert len(groups) >= 2 and all(r.details["bottleneck_lift"]["kept"] for r in groups)
    assert {r.index for r in groups} == {q for r in groups for q in r.details["bottleneck_lift"]["with"]}
    # before the group's lift its segments lay within 5 % of each other, below the plan's µ min since
    before = [r.details["bottleneck_lift"]["mu_before"] for r in groups]
    assert max(before) <= 1.05 * min(before) * (1 + 1e-9) and max(before) < more.stats.mu_min
    assert all(r.mu_min > 1.05 * min(before) for r in groups)
    # one lift (the first, lowest segment) left the plan at the pair's µ; the group's lift raised it more
    assert more.stats.mu_min > 1.05 * one.stats.mu_min
    assert one.stats.mu_min <= max(before) * (1 + 1e-9)
    lp = [oracle_lp_margin(p.samples.bases[k:k + 1], p.samples.platform[k:k + 1], p.robot)[0]
          for p in (one, more) for k in [int(np.argmin(p.samples.mu))]]
    assert lp[1] > 1.05 * lp[0]
    assert check_plan(more, scene) == []


def test_a_group_whose_time_runs_out_leaves_the_plan_as_it_was(monkeypatch):
    # the same case, with the stage's clock jumping past its deadline while the group's first member is
    # optimised (as a slow machine may): the group is given up, the plan is the one lift's
    import sys
    import types
    from mcdpr_ompl import pipeline
    _first_solutions_only(monkeypatch)
    scene = load_scene(path("paper_fig4"))
    options = {n: iteration_bound(PlanOptions(planner="ompl", seed=2, timings=False, margin={"bottleneck_lifts": n}))
               for n in (1, 3)}
    one = plan_scene(scene, options[1])
    offset, lifts = [0.0], []
    monkeypatch.setattr(pipeline, "time", types.SimpleNamespace(perf_counter=lambda: time.perf_counter() + offset[0]))
    real = pipeline.optimise_segment

    def optimise(*args, **kw):
        if sys._getframe(1).f_code.co_name == "lift_one":
            lifts.append(1)
            if len(lifts) == 2:           # the first lift is the lowest segment's alone, the second a group's
                offset[0] += 1e4
        return real(*args, **kw)
    monkeypatch.setattr(pipeline, "optimise_segment", optimise)
    late = plan_scene(scene, options[3])
    assert len(lifts) == 2                # the group's second member was not lifted
    notes = [r.details["bottleneck_lift"] for r in late.segments if "with" in r.details.get("bottleneck_lift", {})]
    assert len(notes) == 1 and not notes[0]["kept"]
    for k in ("bases", "platform", "mu", "segment"):
        assert np.array_equal(getattr(late.samples, k), getattr(one.samples, k))
    assert check_plan(late, scene) == []


def test_the_bottleneck_lift_is_an_option():
    assert MarginOptions().bottleneck_lifts == 3
    with pytest.raises(InputError, match="bottleneck_lifts"):
        MarginOptions(bottleneck_lifts=-1)
    with pytest.raises(InputError, match="bottleneck_lifts"):
        MarginOptions(bottleneck_lifts=1.5)
