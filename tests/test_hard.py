"""Hard scenes: the ``auto`` ladder, proofs of impossibility, failures that say why, failed-run records.

The sealed-off proof is checked against a brute-force oracle (a fine raster of the floor and a flood
fill, no shapely); plans of the hard scene library are checked by the gate and by ``oracle.check_plan``
(which shares no code with it).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from oracle import check_plan

from mcdpr_ompl import InputError, PlanOptions, PlanningFailed, load_scene, plan_scene, read_plan
from mcdpr_ompl.cli import main
from mcdpr_ompl.pipeline import ladder
from mcdpr_ompl.scene import Obstacle, parse_scene
from mcdpr_ompl.scenes import hard_names, path as scene_path
from mcdpr_ompl.waypoints import line_blockers, sealed_off

ROOT = Path(__file__).resolve().parents[1]
INFEASIBLE = Path(__file__).parent / "fixtures" / "infeasible"

FLOOR = """
name = "walls"
[floor]
bounds = [0.0, 0.0, 6.0, 4.0]
[[waypoints]]
position = [1.0, 2.0, 0.8]
[[waypoints]]
position = [5.0, 2.0, 0.8]
"""


# ------------------------------------------------------------------------------ the sealed-off proof
def _raster_connected(scene, a, b, grow: float, h: float = 0.015) -> bool:
    """Brute force: are a and b in one 4-connected part of the floor raster minus the tall discs
    grown by ``grow`` [m]?"""
    xmin, ymin, xmax, ymax = scene.bounds
    xs = np.arange(xmin + h / 2, xmax, h)
    ys = np.arange(ymin + h / 2, ymax, h)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    free = np.ones(gx.shape, dtype=bool)
    for o in scene.obstacles:
        if o.height >= scene.robot.exit_height:
            free &= np.hypot(gx - o.center[0], gy - o.center[1]) >= o.radius + grow
    lab, _ = ndimage.label(free)

    def cell(p):
        return lab[int((p[0] - xmin) / h), int((p[1] - ymin) / h)]

    return cell(a) != 0 and cell(a) == cell(b)


def _random_wall_scene(rng):
    """A floor crossed at x = 3 by a line of discs with random gaps, plus a few random posts."""
    base = parse_scene(FLOOR)
    obs = []
    low = rng.uniform() < 0.3                 # a wall with a low disc or two (a passage for the platform)
    y, r = 0.0, rng.uniform(0.2, 0.45)
    while y < 4.2:
        obs.append(Obstacle(f"w{len(obs)}", (3.0 + rng.uniform(-0.05, 0.05), y), r,
                            float(rng.choice([0.9, 1.2]) if low and rng.uniform() < 0.15 else 2.4)))
        r_next = rng.uniform(0.2, 0.45)
        y += rng.uniform(0.5, 1.08) * (r + r_next)      # a gap where the factor exceeds 1
        r = r_next
    for k in range(3):
        obs.append(Obstacle(f"p{k}", (float(rng.uniform(1.5, 4.5)), float(rng.uniform(0.3, 3.7))),
                            float(rng.uniform(0.1, 0.5)), float(rng.choice([0.7, 2.4]))))
    return replace(base, obstacles=tuple(obs))


def test_sealed_off_agrees_with_a_raster_flood_fill():
    rng = np.random.default_rng(7)
    decided = {True: 0, False: 0}
    for _ in range(250):
        scene = _random_wall_scene(rng)
        a, b = scene.waypoint_array
        if any(math.hypot(p[0] - o.center[0], p[1] - o.center[1]) < o.radius + 0.02
               for o in scene.obstacles for p in (a, b)):
            continue
        open_wide = _raster_connected(scene, a, b, grow=0.02)     # connected even with discs grown 2 cm
        open_tight = _raster_connected(scene, a, b, grow=-0.02)   # connected once they shrink 2 cm
        wall = sealed_off(scene, a, b)
        if open_wide:
            assert wall is None
            decided[False] += 1
        elif not open_tight:
            assert wall, "the raster finds no passage, the proof must say so"
            assert all(scene.obstacles[[o.name for o in scene.obstacles].index(n)].height >= 1.2 for n in wall)
            decided[True] += 1
    assert decided[True] >= 15 and decided[False] >= 15, decided        # both answers were exercised


def test_low_obstacles_never_seal_and_line_blockers_names_the_tall_ones():
    base = parse_scene(FLOOR)
    low = tuple(Obstacle(f"w{k}", (3.0, 0.2 * k), 0.15, 1.1) for k in range(21))        # 1.1 m < exits
    scene = replace(base, obstacles=low)
    a, b = scene.waypoint_array
    assert sealed_off(scene, a, b) is None and line_blockers(scene, a, b) == ()
    tall = replace(base, obstacles=low[:10] + (Obstacle("pillar", (3.0, 2.0), 0.3, 2.4),) + low[11:])
    assert line_blockers(tall, a, b) == ("pillar",)
    sealed = replace(base, obstacles=tuple(replace(o, height=2.4) for o in low))
    assert set(sealed_off(sealed, a, b)) <= {o.name for o in low} and len(sealed_off(sealed, a, b)) >= 10


def test_a_sealed_segment_fails_at_once_naming_the_wall(tmp_path, capsys):
    scene = replace(parse_scene(FLOOR), obstacles=tuple(Obstacle(f"wall-{k}", (3.0, 0.25 * k), 0.2, 2.4)
                                                          for k in range(17)))
    with pytest.raises(PlanningFailed) as e:
        plan_scene(scene, PlanOptions.from_scene(scene, planner="auto"))
    assert e.value.segment == 0 and e.value.reason == "sealed off by tall obstacles"
    assert "wall-8" in str(e.value) and e.value.partial is None


# ------------------------------------------------------------------------------------- the ladder
def test_ladder_rungs():
    opts = PlanOptions(planner="auto", seed=5, ompl={"iterations": 1000, "time_limit": 10.0})
    rungs = ladder(opts)
    assert [r.options.planner for r in rungs] == ["greedy", "ompl", "ompl"]
    assert [r.raise_mu for r in rungs] == [True, True, False]
    assert rungs[1].options.ompl.iterations == 1000 and rungs[2].options.ompl.iterations == 5000
    assert rungs[2].options.ompl.time_limit == 50.0 and rungs[2].name == "ompl:RRTConnect x5"
    assert rungs[1].options.seed == 5 and rungs[2].options.seed == 5 + opts.auto.seed_stride
    assert [r.name for r in ladder(PlanOptions(planner="ompl"))] == ["ompl:RRTConnect"]
    no_greedy = ladder(replace(opts, auto={"greedy": False, "growth": (1.0, 2.0, 8.0)}))
    assert [r.options.ompl.iterations for r in no_greedy] == [1000, 2000, 8000]
    with pytest.raises(Exception, match="auto.growth"):
        PlanOptions(planner="auto", auto={"greedy": False, "growth": ()})
    for key in ("greedy", "whole_plan", "lift_greedy"):
        with pytest.raises(InputError, match=f"auto.{key}: must be true or false"):
            PlanOptions(planner="auto", auto={key: 1})


def _ladder_fails(monkeypatch, whole_fails_at=None, partials=(None, None)):
    """Make every run of the ladder (``planner="auto"``) fail after search at segment 0; the whole-plan
    fallback (``planner="ompl"``) runs for real, or fails at ``whole_fails_at``. ``partials``: the two
    runs' partial plans (a placeholder string where None). Returns the options seen."""
    import mcdpr_ompl.pipeline as pipeline
    real, seen = pipeline._plan_run, []

    def run(scene, opts, progress, t_start):
        seen.append(opts)
        if opts.planner == "auto":
            raise PlanningFailed("segment 0: the ladder's own failure", segment=0, reason="ladder reason",
                                 partial=partials[0] or "the ladder's partial run")
        if whole_fails_at is not None:
            raise PlanningFailed(f"segment {whole_fails_at}: the whole plan's failure", segment=whole_fails_at,
                                 reason="whole reason", partial=partials[1] or "the whole plan's partial run")
        return real(scene, opts, progress, t_start)

    monkeypatch.setattr(pipeline, "_plan_run", run)
    return seen


def test_auto_gives_the_whole_task_to_the_sampling_planner_when_the_ladder_fails(monkeypatch, capsys, tmp_path):
    from mcdpr_ompl.pipeline import whole_plan_options
    scene = parse_scene(FLOOR)
    opts = PlanOptions(planner="auto", seed=7, timings=False, ompl={"iterations": 2000, "time_limit": 100.0})
    seen = _ladder_fails(monkeypatch)
    plan = plan_scene(scene, opts)
    assert [o.planner for o in seen] == ["auto", "ompl"]
    whole = seen[1]
    assert whole == whole_plan_options(opts)
    assert whole.seed == 7 and whole.ompl.iterations == 10_000 and whole.ompl.time_limit == 500.0
    assert whole.margin == opts.margin and whole.clearance == opts.clearance    # a plain run otherwise
    assert plan.planner == "auto" and plan.stats.success
    assert [r.details["rung"] for r in plan.segments] == ["ompl:RRTConnect x5 (whole plan)"] * len(plan.segments)
    assert all(r.details["fallback"] == len(ladder(opts)) for r in plan.segments)
    assert "the ladder's own failure" in plan.segments[0].details["ladder_failure"]
    assert check_plan(plan, scene) == []                                  # shares no code with the gate
    # switched off: the ladder's failure as it was
    with pytest.raises(PlanningFailed, match="the ladder's own failure$"):
        plan_scene(scene, replace(opts, auto={"whole_plan": False}))
    # the command line says when the whole task starts again
    (tmp_path / "walls.toml").write_text(FLOOR)
    capsys.readouterr()
    assert main(["plan", str(tmp_path / "walls.toml"), "--planner", "auto", "--iterations", "2000",
                 "--plan-out", str(tmp_path / "p.json")]) == 0
    err = capsys.readouterr().err
    assert "the ladder failed at segment 0; the whole task goes to ompl:RRTConnect x5 (whole plan)" in err
    assert read_plan(tmp_path / "p.json").segments[0].details["rung"] == "ompl:RRTConnect x5 (whole plan)"


def test_no_whole_plan_run_without_a_search_failure_or_for_one_planner(monkeypatch):
    """Failures without a partial run (pre-checks, the gate) and runs of greedy or ompl alone are never re-run;
    nor is auto's when its only rung is the very run the fallback would make."""
    import mcdpr_ompl.pipeline as pipeline
    scene, seen = parse_scene(FLOOR), []

    def run(scene, opts, progress, t_start, partial="a partial run"):
        seen.append(opts.planner)
        raise PlanningFailed("segment 0: failed", segment=0, reason="r", partial=partial)

    monkeypatch.setattr(pipeline, "_plan_run", lambda *a: run(*a, partial=None))
    with pytest.raises(PlanningFailed):
        plan_scene(scene, PlanOptions(planner="auto"))
    assert seen == ["auto"]
    monkeypatch.setattr(pipeline, "_plan_run", run)
    for planner in ("greedy", "ompl"):
        seen.clear()
        with pytest.raises(PlanningFailed):
            plan_scene(scene, PlanOptions(planner=planner))
        assert seen == [planner]
    seen.clear()
    with pytest.raises(PlanningFailed):
        plan_scene(scene, PlanOptions(planner="auto", auto={"greedy": False, "growth": (5.0,)}))
    assert seen == ["auto"]
    seen.clear()
    with pytest.raises(PlanningFailed):                   # greedy first: the fallback is another run
        plan_scene(scene, PlanOptions(planner="auto", auto={"growth": (5.0,)}))
    assert seen == ["auto", "ompl"]


@pytest.mark.parametrize("at, first", [(0, "the ladder's own failure"), (1, "the whole plan's failure")])
def test_when_both_fail_the_run_that_got_further_is_reported_with_the_other(monkeypatch, at, first):
    scene = parse_scene(FLOOR)
    # stand-ins for the partial runs: one real plan of the scene, labelled as each run would label it
    real = plan_scene(scene, PlanOptions(planner="ompl", seed=1, timings=False, ompl={"iterations": 2000}))
    ladders, wholes = replace(real, planner="auto"), replace(real, planner="ompl:RRTConnect")
    _ladder_fails(monkeypatch, whole_fails_at=at, partials=(ladders, wholes))
    with pytest.raises(PlanningFailed) as e:
        plan_scene(scene, PlanOptions(planner="auto", seed=7))
    assert str(e.value).startswith(f"segment {at}: {first}") and e.value.segment == at
    other = "ladder reason" if at == 1 else "whole reason"
    assert other in str(e.value) and "ompl:RRTConnect x5 (whole plan)" in str(e.value)
    if at == 0:                                              # the ladder's own partial run, as it was
        assert e.value.partial is ladders
    else:                                                    # the whole-plan run's, labelled as auto's
        p = e.value.partial
        assert p.planner == "auto" and p.samples is wholes.samples
        assert [r.details["rung"] for r in p.segments] == ["ompl:RRTConnect x5 (whole plan)"] * len(p.segments)
        assert "the ladder's own failure" in p.segments[0].details["ladder_failure"]


def test_auto_lifts_a_greedy_segment_that_keeps_less_than_the_top_threshold(monkeypatch):
    """greedy planned at mu_min only (its raised tries switched off here): the sampling rung's lift
    raises the segment's smallest µ, warm-started from greedy's path; switched off, greedy's plan stays."""
    import mcdpr_ompl.pipeline as pipeline
    real = pipeline.thresholds
    monkeypatch.setattr(pipeline, "thresholds",
                        lambda o, bound, mu_start: [o.mu_min] if o.planner == "greedy" else real(o, bound, mu_start))
    scene = parse_scene(FLOOR)
    # (without the bottleneck lift of the assembled plan, which would lift the plain plan too)
    opts = PlanOptions(planner="auto", seed=3, timings=False, ompl={"iterations": 2000}, margin={"bottleneck_lifts": 0})
    plain = plan_scene(scene, replace(opts, auto={"lift_greedy": False}))
    lifted = plan_scene(scene, opts)
    assert not any("lift_of" in t for t in plain.segments[0].details["margin_trials"])
    lifts = [t for t in lifted.segments[0].details["margin_trials"] if "lift_of" in t]
    assert len(lifts) == 1 and lifts[0]["lift_of"] == "greedy" and lifts[0]["rung"] == "ompl:RRTConnect"
    assert lifts[0]["mu_after"] > lifts[0]["mu_before"] + 0.1
    assert lifted.stats.mu_min > plain.stats.mu_min + 0.1
    assert lifted.segments[0].details["rung"] == "greedy"
    assert check_plan(lifted, scene) == []                                # shares no code with the gate


# ------------------------------------------------------------------- failure after search, its record
def test_failed_run_record_and_recording_are_never_a_plan(tmp_path, capsys):
    scene = INFEASIBLE / "slit_wall.toml"
    out, rrd = tmp_path / "failed.json", tmp_path / "failed.rrd"
    rc = main(["plan", str(scene), "--planner", "ompl", "--first-solution", "--iterations", "100",
               "--no-timings", "--plan-out", str(out), "--rrd", str(rrd), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 1
    assert "segment 0" in err and "both way-points are reachable" in err and "budget used up" in err
    assert "Traceback" not in err
    assert "plot draws it with --force" in err and f"mcdpr replay {rrd}" in err
    d = json.loads(out.read_text())
    assert d["stats"]["success"] is False and d["stats"]["validated"] is False
    f = d["stats"]["failure"]
    assert f["segment"] == 0 and f["to"] == 1 and np.asarray(f["start_bases"]).shape == (4, 3)
    assert f["planners"] and all("reason" in p for p in f["planners"])
    stop = [p["stopped_at"] for p in f["planners"] if "stopped_at" in p]
    assert stop and np.asarray(stop[0]["bases"]).shape == (4, 3)
    assert rrd.read_bytes()[:4] == b"RRF2"
    # verify says it is not a plan (exit 1); export and plot refuse it (exit 2)
    assert main(["verify", str(scene), str(out)]) == 1
    assert "not a plan" in capsys.readouterr().out
    assert main(["export", str(out), "-o", str(tmp_path / "t.csv")]) == 2
    assert main(["plot", str(out), "-o", str(tmp_path / "f.png")]) == 2
    assert not (tmp_path / "t.csv").exists() and not (tmp_path / "f.png").exists()
    assert main(["plot", str(out), "-o", str(tmp_path / "f.png"), "--force"]) == 0      # as the message says
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert read_plan(out).stats.success is False


def test_check_flags_blocked_and_sealed_segments(capsys):
    assert main(["check", str(ROOT / "scenes" / "hard" / "wall_doorway_a.toml"), "--samples", "500"]) == 0
    text = capsys.readouterr().out
    assert "µ bound" in text and "straight line blocked for cables by wall-" in text
    assert main(["check", str(INFEASIBLE / "sealed_wall.toml"), "--samples", "500"]) == 1
    assert "SEALED" in capsys.readouterr().out


# ----------------------------------------------------------------------- the hard scene library
HARD = hard_names()
#: reproducible: iteration-bounded sampling (a wall-clock cap far above what it needs), first solutions (no raised tries on
#: a quick clock); what is tested is that the ladder finds a plan, not its quality
BOUNDED = dict(planner="auto", seed=1, timings=False, margin={"enabled": False}, ompl={"time_limit": 900.0})


def test_the_library_has_two_scenes_per_family():
    families = {}
    for name in HARD:
        fam = name.split("/", 1)[1].rsplit("_", 1)[0]
        families.setdefault(fam, []).append(name)
    assert set(families) >= {"wall_doorway", "bin_shelf", "forest", "hall", "large_robot"}
    assert all(len(v) >= 2 for v in families.values()), families
    assert set(IN_TESTS) <= set(HARD)
    for name in HARD:
        scene = load_scene(scene_path(name))
        assert scene.description and len(scene.description) > 100          # says what makes it hard


#: the hard scenes planned here: every one (with the compiled kernels of mcdpr_ompl._kernels each takes
#: 7-71 s in this bounded, reproducible mode: 4 minutes for the seven added on 2026-12-18; the
#: benchmark, README "Hard scenes", plans them with the defaults too).
IN_TESTS = tuple(HARD)


@pytest.mark.parametrize("name", IN_TESTS)
def test_auto_solves_hard_scenes(name):
    scene = load_scene(scene_path(name))
    plan = plan_scene(scene, PlanOptions.from_scene(scene, **BOUNDED))
    assert plan.stats.success and plan.planner == "auto"
    assert check_plan(plan, scene, robots=scene.segment_robots()) == []     # shares no code with the gate
    assert {s.planner for s in plan.segments} <= {"greedy", "ompl:RRTConnect"}
    assert all("rung" in s.details for s in plan.segments)


@pytest.mark.parametrize("name, reason, words", [
    ("corner_unreachable", "way-point unreachable", ["way-point 1", "unreachable"]),
    ("heavy_payload", "payload too heavy", ["way-point 0", "4 kg"]),
    ("wall_doorway_sealed", "sealed off by tall obstacles", ["cannot be reached from way-point 0", "wall-"]),
    ("sealed_wall", "sealed off by tall obstacles", ["cannot be reached", "wall-8"]),
])
def test_impossible_variants_fail_before_any_search_with_the_reason(name, reason, words, capsys):
    scene = load_scene(INFEASIBLE / f"{name}.toml")
    with pytest.raises(PlanningFailed) as e:
        plan_scene(scene, PlanOptions.from_scene(scene, planner="auto"))
    assert e.value.reason == reason and e.value.partial is None          # nothing was searched
    assert all(w in str(e.value) for w in words), str(e.value)
    assert main(["plan", str(INFEASIBLE / f"{name}.toml"), "--planner", "auto", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "no feasible plan" in err and "Traceback" not in err
