"""The validation gate (``mcdpr_ompl.validation``) rejects broken plans; the test oracle
(``tests/oracle.check_plan``) rejects them too, so that a test using the oracle can fail."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mcdpr_ompl import PlanOptions, plan_scene
from mcdpr_ompl.geometry import CollisionChecker
from mcdpr_ompl.plan import Samples
from mcdpr_ompl.scene import load_scene, parse_scene
from mcdpr_ompl.statics import capacity_margin
from mcdpr_ompl.validation import validate_plan, validate_samples
from oracle import check_plan

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"

# an obstacle dropped onto the open floor, away from the planned path (the plan is still valid)
DROPPED_IN = """
[[obstacles]]
name = "dropped-in"
center = [0.0, 0.0]
radius = 0.3
height = 2.0
"""


@pytest.fixture(scope="module")
def open_plan():
    scene = load_scene(SCENES / "open_floor.toml")
    return scene, plan_scene(scene, PlanOptions(seed=0, timings=False))


def _corrupt(plan, fn):
    """The plan with copies of its sample arrays, changed in place by ``fn(dict of arrays)``."""
    s = {k: np.array(v, copy=True) for k, v in plan.samples.to_dict().items()}
    fn(s)
    return replace(plan, samples=Samples(s["t"], s["segment"], s["bases"], s["platform"], s["mu"]))


def _into_the_dropped_in_obstacle(s):
    k = s["t"].size // 2
    s["bases"][k, 0, :2] = [0.05, 0.05]


def _sideways(s):
    s["bases"][5:, 2, 2] += math.pi / 2               # heading turned, positions as before


def _base_2_translates_after_sample_5(plan):
    b = plan.samples.bases
    return (np.hypot(*np.diff(b[5:, 2, :2], axis=0).T) > 1e-6).any()


# ------------------------------------------------------------------------------- the gate
def test_gate_rejects_a_sample_in_an_obstacle(open_plan):
    scene, plan = open_plan
    with_obstacle = parse_scene((SCENES / "open_floor.toml").read_text(encoding="utf-8") + DROPPED_IN)
    checker = CollisionChecker.from_scene(with_obstacle)
    assert validate_samples(plan.samples, scene.waypoint_array, checker).ok      # the obstacle alone is harmless
    bad = _corrupt(plan, _into_the_dropped_in_obstacle)
    rep = validate_samples(bad.samples, scene.waypoint_array, checker)
    assert not rep.ok and "collision" in rep.counts
    assert len(plan.samples) // 2 in {v.sample for v in rep.violations if v.rule == "collision"}


def test_gate_rejects_negative_mu_sample(open_plan):
    scene, plan = open_plan

    def lift(s):
        k = s["t"].size // 3
        s["platform"][k, 2] = 1.19                        # near the exit height: µ < 0
        s["mu"][k] = capacity_margin(s["bases"][k], s["platform"][k])
    bad = _corrupt(plan, lift)
    rep = validate_samples(bad.samples, scene.waypoint_array, CollisionChecker.from_scene(scene))
    assert not rep.ok and rep.counts.get("mu", 0) >= 1


def test_gate_rejects_skipped_waypoint(open_plan):
    scene, plan = open_plan
    s = plan.samples.to_dict()
    keep = np.asarray(s["segment"]) == 0
    cut = {k: np.asarray(v)[keep] for k, v in s.items()}            # segment 1 (to way-point 2) left out
    rep = validate_samples(cut, scene.waypoint_array, CollisionChecker.from_scene(scene))
    assert not rep.ok and any(v.rule in ("waypoint", "order") for v in rep.violations)


def test_gate_rejects_sideways_motion(open_plan):
    scene, plan = open_plan
    assert _base_2_translates_after_sample_5(plan)
    bad = _corrupt(plan, _sideways)
    rep = validate_plan(bad, CollisionChecker.from_scene(scene))
    assert not rep.ok and "heading" in rep.counts
    # bases are numbered from 0, as in the plan's arrays, the scene's [start] and the oracle
    assert all(v.message.startswith("base 2 moves") for v in rep.violations if v.rule == "heading")


def test_gate_names_the_base_that_jumps(open_plan):
    scene, plan = open_plan

    def jump(s):
        s["bases"][s["t"].size // 2:, 3, 0] += 0.2            # base 3 jumps 0.2 m between two samples
    rep = validate_samples(_corrupt(plan, jump).samples, scene.waypoint_array, CollisionChecker.from_scene(scene))
    spacing = [v for v in rep.violations if v.rule == "spacing"]
    assert spacing and all(v.message.startswith("base 3 moves ") for v in spacing), spacing


# ------------------------------------------------------------------------------- the oracle can fail
def test_oracle_passes_the_unchanged_plan(open_plan):
    scene, plan = open_plan
    assert check_plan(plan, scene) == []
    with_obstacle = parse_scene((SCENES / "open_floor.toml").read_text(encoding="utf-8") + DROPPED_IN)
    assert check_plan(plan, with_obstacle) == []


def test_oracle_rejects_a_sample_moved_into_an_obstacle(open_plan):
    _, plan = open_plan
    with_obstacle = parse_scene((SCENES / "open_floor.toml").read_text(encoding="utf-8") + DROPPED_IN)
    problems = check_plan(_corrupt(plan, _into_the_dropped_in_obstacle), with_obstacle)
    k = len(plan.samples) // 2
    assert any(p.startswith("base-obstacle") and f"samples {k}" in p for p in problems), problems


def test_oracle_rejects_a_sideways_base_motion(open_plan):
    scene, plan = open_plan
    assert _base_2_translates_after_sample_5(plan)
    problems = check_plan(_corrupt(plan, _sideways), scene)
    assert any(p.startswith("heading: base 2") for p in problems), problems


def _shift_waypoint_sample(s):
    last = np.flatnonzero(s["segment"] == 0)[-1]
    s["platform"][last, 0] += 1e-6


def _drop_a_sample(s):
    # where a base drives its longest step: three samples less leave a gap > 0.05 m
    k = int(np.argmax(np.linalg.norm(np.diff(s["bases"][:, :, :2], axis=0), axis=2).max(axis=1)))
    for key in s:
        s[key] = np.delete(s[key], [k, k + 1, k + 2], axis=0)


def _lift_platform(s):
    k = s["t"].size // 3
    s["platform"][k, 2] = 1.19                             # µ < 0 there, but a small positive µ is stored:
    s["mu"][k] = 0.5 * s["mu"].min()                       # the LP (on the sample of smallest µ) must see it


def _overstate_mu(s):
    s["mu"][:] += 50.0                                     # far more than any tension margin allows


def _off_the_floor(s):
    s["bases"][:, :, 0] -= s["bases"][:, :, 0].min() - 0.1     # every base shifted west, one 0.1 m from the edge


def _bases_on_top_of_each_other(s):
    s["bases"][7, 1, :2] = s["bases"][7, 0, :2] + [0.3, 0.0]


@pytest.mark.parametrize("corrupt, rule", [
    (_shift_waypoint_sample, "waypoint"), (_drop_a_sample, "spacing"), (_lift_platform, "mu"),
    (_overstate_mu, "mu"), (_off_the_floor, "base-floor"), (_bases_on_top_of_each_other, "base-base"),
])
def test_oracle_rejects_each_kind_of_broken_plan(open_plan, corrupt, rule):
    scene, plan = open_plan
    problems = check_plan(_corrupt(plan, corrupt), scene)
    assert any(p.startswith(rule) for p in problems), problems


def test_oracle_rejects_a_cable_through_a_tall_obstacle_and_not_over_a_low_one(open_plan):
    # an obstacle placed under the middle of cable 0 at a sample k: tall, the cable meets it;
    # 0.3 m high (the cable runs between the exit height 1.2 m and the platform's 0.8-0.9 m), it does not
    scene, plan = open_plan
    # a sample whose cable 0 midpoint no base ever comes near (so only the cable can meet the post)
    xy = plan.samples.bases[:, :, :2].reshape(-1, 2)
    for k in range(100, len(plan.samples)):
        a = np.r_[plan.samples.bases[k, 0, :2], scene.robot.exit_height]
        mid = 0.5 * (a + plan.samples.platform[k])
        if np.hypot(*(xy - mid[:2]).T).min() > scene.robot.base_radius + 0.03:     # the post: radius 0.02
            break
    else:
        pytest.fail("no cable midpoint away from every base")
    text = (SCENES / "open_floor.toml").read_text(encoding="utf-8")
    for height, hit in ((2.0, True), (0.3, False)):
        extra = f"\n[[obstacles]]\nname = \"post\"\ncenter = [{float(mid[0])!r}, {float(mid[1])!r}]\nradius = 0.02\nheight = {height}\n"
        problems = check_plan(plan, parse_scene(text + extra))
        assert [p.split(":")[0] for p in problems] == (["cable"] if hit else []), problems


def test_oracle_rejects_a_plan_for_other_way_points(open_plan):
    _, plan = open_plan
    text = (SCENES / "open_floor.toml").read_text(encoding="utf-8")
    assert "position = [3.0, 2.5, 0.9]" in text
    other = parse_scene(text.replace("position = [3.0, 2.5, 0.9]", "position = [3.0, 2.6, 0.9]"))
    problems = check_plan(plan, other)
    assert any(p.startswith("waypoints") for p in problems), problems


def test_validate_plan_recomputes_mu_with_the_plans_own_robot(open_plan):
    # a plan made for a robot with stronger cables, checked with a checker of the default robot: the
    # collision rules are the checker's, µ is the plan's own (its stored µ agrees)
    scene, _ = open_plan
    strong = replace(scene, robot=replace(scene.robot, tension_max=20.0))
    plan = plan_scene(strong, PlanOptions(planner="greedy", seed=0, timings=False, optimise={"enabled": False},
                                          margin={"enabled": False}))
    default_checker = CollisionChecker.from_scene(scene)
    assert validate_plan(plan, default_checker).ok
    # µ with the default robot's cables differs from the stored one: validate_samples with that robot says so
    rep = validate_samples(plan.samples, plan.waypoints, default_checker)
    assert not rep.ok and "mu-stored" in rep.counts


def test_a_reports_summary_names_every_kind_of_violation(open_plan):
    scene, plan = open_plan
    s = plan.samples.to_dict()
    short = {**s, "mu": s["mu"][:-1]}                 # a shape that does not match: a format violation
    rep = validate_samples(short, plan.waypoints, CollisionChecker.from_scene(scene))
    assert not rep.ok and all(v.rule == "format" for v in rep.violations)
    assert "format: 1" in rep.summary() and rep.counts == {"format": 1}
    # every violation is counted where it is found, the plan-wide ones too: the counts add up to the
    # violations listed (none is past the per-rule cap here)
    last = plan.samples.segment == plan.samples.segment.max()
    cut = {k: np.asarray(v)[~last] for k, v in s.items()}        # the last segment's samples dropped
    rep = validate_samples(cut, plan.waypoints, CollisionChecker.from_scene(scene))
    rules = [v.rule for v in rep.violations]
    assert "waypoint" in rules and "order" in rules
    assert rep.counts == {r: rules.count(r) for r in set(rules)}
    assert all(f"{r}: {rules.count(r)}" in rep.summary() for r in set(rules))
