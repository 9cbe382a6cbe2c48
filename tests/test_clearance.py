"""Clearance as a safety margin: planned with, recorded, honoured by the post-optimisation, and
checked by ``mcdpr verify``, against brute-force distances that share no code with the geometry."""

from __future__ import annotations

import json

import pytest

from mcdpr_ompl import PlanOptions, PlanningFailed, parse_scene, plan_scene
from mcdpr_ompl.cli import main
from mcdpr_ompl.errors import SceneError
from mcdpr_ompl.plan import read_plan, write_plan

from oracle import brute_gaps as oracle_gaps
from oracle import check_plan

# a pillar beside the straight line between the way-points, a table to pick from
POSTS = """
name = "posts"
[floor]
bounds = [0.0, 0.0, 6.0, 5.0]
[[obstacles]]
name = "pillar"
center = [3.0, 1.5]
radius = 0.15
height = 2.0
[[obstacles]]
name = "table"
center = [1.5, 2.5]
radius = 0.4
height = 0.75
[[waypoints]]
position = [1.5, 2.5, %s]
task = "pick"
[[waypoints]]
position = [4.5, 2.5, 0.8]
task = "place"
"""


def _scene(pick_z=0.95, extra=""):
    return parse_scene(POSTS % pick_z + extra)


def brute_gaps(plan, scene, n_points=400):
    """The oracle's brute-force gaps (:func:`oracle.brute_gaps`) over the plan's samples."""
    return oracle_gaps(plan.samples.bases, plan.samples.platform, scene, n_points)


@pytest.fixture(scope="module")
def required_plan():
    scene = _scene()
    plan = plan_scene(scene, PlanOptions.from_scene(scene, clearance=0.12, clearance_required=True, timings=False))
    return scene, plan


def test_a_required_clearance_is_kept_everywhere_by_brute_force(required_plan):
    scene, plan = required_plan
    assert check_plan(plan, scene) == []
    base_obs, pair, cable_obs = brute_gaps(plan, scene)
    assert base_obs >= 0.12 - 1e-9 and pair >= 0.12 - 1e-9
    assert cable_obs >= 0.12 - 2e-3                       # 400 points per cable: within the spacing
    assert plan.stats.clearance == 0.12
    assert all(s.details["clearance"] == 0.12 for s in plan.segments)
    # the post-optimisation ran and kept it (it shortened the segment)
    assert any(s.details["optimise"]["used"] for s in plan.segments)


def test_without_clearance_the_plan_comes_closer(required_plan):
    """The clearance is what keeps the margin: with none the same scene's plan comes closer."""
    scene, _ = required_plan
    plan = plan_scene(scene, PlanOptions.from_scene(scene, clearance=0.0, timings=False))
    assert plan.stats.clearance == 0.0
    assert min(brute_gaps(plan, scene)) < 0.12


def test_a_way_point_within_a_required_clearance_fails_naming_it():
    scene = _scene(pick_z=0.78)                       # 3 cm above the table: its cables start there
    with pytest.raises(PlanningFailed, match=r"way-point 0 .* within the clearance 0.05 m of obstacle 'table'"):
        plan_scene(scene, PlanOptions.from_scene(scene, clearance=0.05, clearance_required=True))


def test_the_default_clearance_is_dropped_only_where_a_segment_cannot_keep_it():
    scene = _scene(pick_z=0.77, extra="""
[[waypoints]]
position = [4.5, 4.0, 0.8]
task = "via"
""")
    plan = plan_scene(scene, PlanOptions.from_scene(scene, timings=False))
    assert check_plan(plan, scene) == []
    used = [s.details["clearance"] for s in plan.segments]
    assert used[0] == 0.0 and used[1] == 0.03, used        # the pick is 2 cm above the table
    assert plan.stats.clearance == 0.0
    assert any("within the clearance" in t.get("reason", "") for t in plan.segments[0].details["margin_trials"])


def test_a_scene_clearance_is_required_and_checked():
    scene = _scene(extra="\n[planner]\nclearance = 0.07\n")
    opts = PlanOptions.from_scene(scene)
    assert opts.clearance == 0.07 and opts.clearance_required
    assert PlanOptions.from_scene(scene, clearance=0.0).clearance == 0.0
    for bad in ("-0.1", '"a"', "nan"):
        with pytest.raises(SceneError, match="planner.clearance"):
            _scene(extra=f"\n[planner]\nclearance = {bad}\n")


def test_verify_checks_the_recorded_clearance_a_given_one_and_none_for_old_plans(required_plan, tmp_path, capsys):
    scene, plan = required_plan
    scene_file = tmp_path / "posts.toml"
    scene_file.write_text(POSTS % 0.95, encoding="utf-8")
    plan_file = tmp_path / "plan.json"
    write_plan(plan_file, plan)
    assert main(["verify", str(scene_file), str(plan_file)]) == 0
    assert "clearance 0.12 m kept" in capsys.readouterr().out
    assert main(["verify", str(scene_file), str(plan_file), "--clearance", "0.3"]) == 1
    out = capsys.readouterr().out
    assert "INVALID (checked with a clearance of 0.3 m)" in out
    # a plan whose file records no clearance (an older plan) is checked with none
    doc = json.loads(plan_file.read_text(encoding="utf-8"))
    del doc["stats"]["clearance"]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(doc), encoding="utf-8")
    assert read_plan(old).stats.clearance is None
    assert main(["verify", str(scene_file), str(old)]) == 0
    assert "kept" not in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        main(["verify", str(scene_file), str(old), "--clearance", "-1"])
    assert exc.value.code == 2


def test_plan_clearance_flag_is_required_and_reports_the_way_point(tmp_path, capsys):
    scene_file = tmp_path / "low.toml"
    scene_file.write_text(POSTS % 0.78, encoding="utf-8")
    assert main(["plan", str(scene_file), "--clearance", "0.05"]) == 1
    assert "within the clearance 0.05 m of obstacle 'table'" in capsys.readouterr().err
