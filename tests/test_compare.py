"""Planner comparison (mcdpr_ompl.compare) and comparative tests of the two planners.

The comparison's records are checked against an independent replay: every run is planned again
with :func:`plan_scene` (greedy is deterministic, the sampling planner is reproducible under an
iteration budget), re-checked with the independent plan oracle (``tests/oracle.py``:
:func:`check_plan`, which shares no code with the library's validation gate), and µ and the path
lengths are recomputed with plain loops. The OMPL benchmark log is parsed by OMPL's own
``ompl_benchmark_statistics`` script and the SQLite database it writes is queried directly.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from oracle import check_plan  # noqa: E402

from mcdpr_ompl import compare as compare_mod  # noqa: E402
from mcdpr_ompl.compare import compare_main, parse_planner_spec, run_comparison  # noqa: E402
from mcdpr_ompl.errors import InputError, PlanningFailed  # noqa: E402
from mcdpr_ompl.options import OmplOptions  # noqa: E402
from mcdpr_ompl.pipeline import PlanOptions, plan_scene  # noqa: E402
from mcdpr_ompl.plan import Plan  # noqa: E402
from mcdpr_ompl.scene import load_scene  # noqa: E402
from mcdpr_ompl.statics import capacity_margin_one  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"
INFEASIBLE = Path(__file__).parent / "fixtures" / "infeasible"
OPEN = SCENES / "open_floor.toml"

ITER = 2000          # iteration budget per segment: reproducible runs
TLIM = 20.0          # safety cap only; the iteration budget ends the solves first
PLANNERS = ["greedy", "ompl:RRTConnect"]

CSV_HEADER = ["scene", "scene_path", "planner", "run", "seed", "deterministic", "outcome", "success", "time_s",
              "mu_min", "mu_mean", "base_path_length_total", "base_path_length_max", "platform_path_length",
              "n_samples", "segments", "segments_solved", "failure_segment", "failure_reason",
              "first_solution_s", "mu_p5", "mu_bound", "mu_min_fraction", "drive_reversals", "platform_detour",
              "clearance_base_obstacle", "clearance_base_base", "clearance_cable_obstacle", "clearance_base_wall"]


def _options(spec: str, seed: int, **ompl) -> PlanOptions:
    kind, name = parse_planner_spec(spec)
    if kind == "greedy":
        return PlanOptions(planner="greedy", seed=seed)
    return PlanOptions(planner="ompl", seed=seed, ompl={"planner": name, **ompl})


def _loop_stats(plan: Plan, robot):
    """µ min / mean (one sample at a time) and path lengths (plain loops) of a plan."""
    b = np.asarray(plan.samples.bases, float)
    p = np.asarray(plan.samples.platform, float)
    mus = [capacity_margin_one(b[k], p[k], robot) for k in range(b.shape[0])]
    base_total = 0.0
    plat = 0.0
    for k in range(1, b.shape[0]):
        for j in range(4):
            base_total += math.hypot(b[k, j, 0] - b[k - 1, j, 0], b[k, j, 1] - b[k - 1, j, 1])
        plat += math.dist(p[k], p[k - 1])
    return min(mus), sum(mus) / len(mus), base_total, plat


#: The comparison-machinery tests run the sampling planner without OMPL's path simplification and
#: improvement rounds (seconds per segment); the comparative tests below run the default pipeline.
FAST = {"simplify": False}


@pytest.fixture(scope="module")
def comparison():
    return run_comparison([OPEN], PLANNERS, runs=2, time_limit=TLIM, iterations=ITER, seed=0, ompl=FAST)


# ------------------------------------------------------------------ comparison on open_floor
def test_rows_are_one_greedy_run_and_n_seeded_sampling_runs(comparison):
    rows = comparison.rows
    assert [(r.planner, r.run, r.seed, r.deterministic) for r in rows] == [
        ("greedy", 0, 0, True), ("ompl:RRTConnect", 0, 0, False), ("ompl:RRTConnect", 1, 1, False)]
    assert all(r.scene == "open-floor" and r.segments == 2 for r in rows)
    assert all(r.time_s > 0 for r in rows)


def test_success_and_statistics_match_an_independent_replay(comparison):
    # both planners solve open_floor (README: 1/1 greedy, 10/10 RRTConnect): every run must succeed
    scene = load_scene(OPEN)
    for r in comparison.rows:
        plan = plan_scene(scene, _options(r.planner, r.seed, iterations=ITER, time_limit=TLIM, **FAST))
        assert check_plan(plan, scene) == [], (r.planner, r.seed)
        assert r.success and r.outcome == "solved" and r.failure_reason == ""
        mu_min, mu_mean, base_total, plat = _loop_stats(plan, scene.robot)
        assert r.mu_min == pytest.approx(mu_min, rel=1e-7, abs=1e-9)
        assert r.mu_mean == pytest.approx(mu_mean, rel=1e-7, abs=1e-9)
        assert r.base_path_length_total == pytest.approx(base_total, rel=1e-9)
        assert r.platform_path_length == pytest.approx(plat, rel=1e-9)
        assert r.n_samples == len(plan.samples) == plan.stats.n_samples
        assert r.segments_solved == r.segments == len(plan.segments)


def test_summary_counts_and_medians(comparison):
    summ = {s["planner"]: s for s in comparison.summary()}
    assert list(summ) == PLANNERS
    for spec, s in summ.items():
        rs = [r for r in comparison.rows if r.planner == spec]
        assert s["runs"] == len(rs) and s["successes"] == sum(r.success for r in rs)
        times = sorted(r.time_s for r in rs)
        assert s["time_min_s"] == times[0] and s["time_max_s"] == times[-1]
        mid = times[len(times) // 2] if len(times) % 2 else 0.5 * (times[len(times) // 2 - 1] + times[len(times) // 2])
        assert s["time_median_s"] == pytest.approx(mid)
        ok = sorted(r.mu_min for r in rs if r.success)
        if ok:
            med = ok[len(ok) // 2] if len(ok) % 2 else 0.5 * (ok[len(ok) // 2 - 1] + ok[len(ok) // 2])
            assert s["mu_min_median"] == pytest.approx(med)
    assert summ["greedy"]["deterministic"] and summ["greedy"]["runs"] == 1
    assert summ["ompl:RRTConnect"]["runs"] == 2


def test_markdown_table_has_one_row_per_scene_and_planner(comparison):
    md = comparison.markdown_table()
    body = [ln for ln in md.splitlines() if ln.startswith("| open-floor |")]
    assert len(body) == 2
    cells = [[c.strip() for c in ln.strip("|").split("|")] for ln in body]
    header = [c.strip() for c in md.splitlines()[0].strip("|").split("|")]
    assert all(len(c) == len(header) for c in cells)
    assert cells[0][1] == "greedy" and cells[0][2] == "1 (deterministic)"
    assert cells[1][1] == "ompl:RRTConnect" and cells[1][2] == "2"
    for c, spec in zip(cells, PLANNERS):
        rs = [r for r in comparison.rows if r.planner == spec]
        assert c[3].startswith(f"{sum(r.success for r in rs)}/{len(rs)}")
    assert "deterministic" in md.splitlines()[-1]


def test_csv_columns_and_rows(comparison, tmp_path):
    path = comparison.write_csv(tmp_path / "c.csv")
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == CSV_HEADER
    assert len(rows) == 1 + len(comparison.rows)
    for line, r in zip(rows[1:], comparison.rows):
        d = dict(zip(rows[0], line))
        assert d["planner"] == r.planner and int(d["seed"]) == r.seed
        assert d["success"] == str(int(r.success)) and float(d["time_s"]) == r.time_s
        if r.success:
            assert float(d["mu_min"]) == r.mu_min and int(d["segments_solved"]) == r.segments
        else:
            assert d["mu_min"] == "" and d["failure_reason"]


def test_json_round_trip(comparison, tmp_path):
    data = json.loads(comparison.write_json(tmp_path / "c.json").read_text())
    assert data["format"] == "mcdpr-comparison/1"
    assert len(data["rows"]) == 3 and len(data["summary"]) == 2
    assert data["rows"][0]["planner"] == "greedy"
    assert data["config"]["iterations"] == ITER


def _statistics_script() -> str:
    exe = Path(sys.executable).parent / "ompl_benchmark_statistics"
    found = str(exe) if exe.exists() else shutil.which("ompl_benchmark_statistics")
    assert found, "ompl_benchmark_statistics (shipped with the ompl wheel) not found"
    return found


def test_ompl_log_parses_with_the_shipped_statistics_script(comparison, tmp_path):
    log = comparison.write_ompl_log(tmp_path / "open.log")
    db = tmp_path / "bench.db"
    proc = subprocess.run([_statistics_script(), str(log), "-d", str(db)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    con = sqlite3.connect(db)
    try:
        assert con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 3
        assert [r[0] for r in con.execute("SELECT name FROM experiments")] == ["open-floor"]
        per = dict(con.execute("SELECT p.name, COUNT(*) FROM runs r JOIN plannerConfigs p ON p.id = r.plannerid "
                               "GROUP BY p.name"))
        assert per == {"greedy": 1, "ompl:RRTConnect": 2}
        got = con.execute("SELECT seed, correct_solution, mu_min, time, segments_solved FROM runs ORDER BY id").fetchall()
        for (seed, correct, mu, t, segs), r in zip(got, comparison.rows):
            assert seed == r.seed and bool(correct) == r.success and segs == r.segments_solved
            assert t == pytest.approx(r.time_s, rel=1e-6)
            assert (mu is None) if math.isnan(r.mu_min) else mu == pytest.approx(r.mu_min, rel=1e-6)
        # the best-planner views computed by the script read the time and solved columns
        assert con.execute("SELECT COUNT(*) FROM bestPlannerConfigs").fetchone()[0] == 2
    finally:
        con.close()


def test_compare_main_writes_everything_and_one_log_per_scene(tmp_path, capsys):
    out = tmp_path / "out"
    rc = compare_main([OPEN, INFEASIBLE / "waypoint_in_pillar.toml"], ["greedy"], 1, None, None, out, 0)
    assert rc == 0
    printed = capsys.readouterr().out
    assert "| open-floor | greedy |" in printed and "| waypoint-in-pillar | greedy |" in printed
    for name in ("comparison.csv", "comparison.json", "comparison.md"):
        assert (out / name).is_file()
    logs = sorted((out / "ompl").glob("*.log"))
    assert [p.name for p in logs] == ["open-floor.log", "waypoint-in-pillar.log"]
    db = tmp_path / "all.db"
    proc = subprocess.run([_statistics_script(), *map(str, logs), "-d", str(db)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    con = sqlite3.connect(db)
    try:
        assert con.execute("SELECT COUNT(*) FROM experiments").fetchone()[0] == 2
        assert con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 2
    finally:
        con.close()


def test_keep_plans_writes_each_verified_plan_and_nothing_for_a_failed_run(tmp_path, capsys):
    """--keep-plans: one file per verified run, named after its identity in runs.jsonl, checked by the
    independent oracle, whose samples give the run's µ min; none for the runs that failed; on a resume
    nothing is planned or written again; --restart removes the old files."""
    from mcdpr_ompl.cli import main
    from mcdpr_ompl.plan import read_plan
    out = tmp_path / "out"
    args = ["compare", str(OPEN), str(INFEASIBLE / "waypoint_in_pillar.toml"), "--planners", "greedy,ompl:RRTConnect",
            "--runs", "2", "--iterations", "400", "--keep-plans", "--out", str(out), "--quiet"]
    assert main(args) == 0
    entries = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    recs = [(e["id"], compare_mod._record_from_entry(e)) for e in entries]
    kept = sorted(p.name for p in (out / "plans").iterdir())
    assert kept == sorted(compare_mod.plan_file_name(r, key) for key, r in recs if r.success)
    assert [k.rsplit("_", 1)[0] for k in kept] == ["open-floor_greedy_seed0", "open-floor_ompl-RRTConnect_seed0",
                                                  "open-floor_ompl-RRTConnect_seed1"]
    for key, r in recs:
        if r.success:
            assert (out / "plans" / f"{r.scene}_{r.planner.replace(':', '-')}_seed{r.seed}_{key[:8]}.json").is_file()
            plan = read_plan(out / "plans" / compare_mod.plan_file_name(r, key))
            assert check_plan(plan, load_scene(OPEN)) == []
            assert plan.samples.mu.min() == pytest.approx(r.mu_min, abs=1e-9)
    stamp = {p.name: p.stat().st_mtime_ns for p in (out / "plans").iterdir()}
    capsys.readouterr()
    assert main(args + ["--resume"]) == 0
    assert {p.name: p.stat().st_mtime_ns for p in (out / "plans").iterdir()} == stamp
    assert "also holds" not in capsys.readouterr().out
    # a resume with fewer planners: the other runs stay in runs.jsonl, and the command says so
    assert main([a if a != "greedy,ompl:RRTConnect" else "greedy" for a in args] + ["--resume"]) == 0
    assert "also holds 4 run(s) of other scenes, planners or options" in capsys.readouterr().out
    assert len((out / "runs.jsonl").read_text().splitlines()) == 6
    # --restart discards the runs and their plans; only this campaign's are there after it
    assert main([a if a != "greedy,ompl:RRTConnect" else "greedy" for a in args] + ["--restart"]) == 0
    assert [p.name for p in (out / "plans").iterdir()] == [kept[0]]


# ------------------------------------------------------------------ outcomes that must be recorded faithfully
def test_a_corrupted_plan_is_recorded_invalid_not_success(monkeypatch):
    real = compare_mod.plan_scene

    def corrupt(scene, opts):
        plan = real(scene, opts)
        plat = np.array(plan.samples.platform, float)
        plat[len(plat) // 2] += [0.5, 0.0, 0.0]          # a 0.5 m jump: breaks the sample spacing
        return plan.with_samples(dataclasses.replace(plan.samples, platform=plat))

    monkeypatch.setattr(compare_mod, "plan_scene", corrupt)
    (r,) = run_comparison([OPEN], ["greedy"], 1, None, None).rows
    assert r.outcome == "invalid" and not r.success and r.failure_reason.startswith("re-check")


def test_planning_failed_and_other_exceptions_are_told_apart(monkeypatch):
    def fail(scene, opts):
        raise PlanningFailed("segment 1: stuck", segment=1, reason="stuck")

    monkeypatch.setattr(compare_mod, "plan_scene", fail)
    (r,) = run_comparison([OPEN], ["greedy"], 1, None, None).rows
    assert (r.outcome, r.success, r.failure_segment, r.segments_solved, r.failure_reason) == \
        ("failed", False, 1, 1, "stuck")
    assert math.isnan(r.mu_min)

    def boom(scene, opts):
        raise ZeroDivisionError("bug")

    monkeypatch.setattr(compare_mod, "plan_scene", boom)
    (r,) = run_comparison([OPEN], ["greedy"], 1, None, None).rows
    assert r.outcome == "error" and "ZeroDivisionError" in r.failure_reason


def test_planner_specs():
    assert parse_planner_spec("greedy") == ("greedy", None)
    assert parse_planner_spec("ompl:RRTstar") == ("ompl", "RRTstar")
    assert parse_planner_spec(" ompl:BITstar ") == ("ompl", "BITstar")
    assert parse_planner_spec("ompl") == ("ompl", "RRTConnect")      # the default planner
    assert OmplOptions().planner == "RRTConnect"


@pytest.mark.parametrize("kwargs, match", [
    (dict(planners=["ompl:NoSuchPlanner"]), "unknown OMPL planner"),
    (dict(planners=["ompl:PRM"]), "'PRM' is not supported: it grows its roadmap"),   # the reason, as `mcdpr plan` gives it
    (dict(planners=["dijkstra"]), "expected 'greedy'"),
    (dict(planners=["greedy", "greedy"]), "duplicate"),
    (dict(planners=["ompl", "ompl:RRTConnect"]), "duplicate"),
    (dict(planners=[]), "no planners"),
    (dict(runs=0), "runs"),
    (dict(time_limit=-1.0), "time_limit"),
    (dict(iterations=0), "iterations"),
])
def test_bad_arguments_are_input_errors_before_any_run(kwargs, match, monkeypatch):
    def never(scene, opts):
        raise AssertionError("planned despite bad arguments")

    monkeypatch.setattr(compare_mod, "plan_scene", never)
    args = dict(scene_paths=[OPEN], planners=["greedy"], runs=1, time_limit=None, iterations=None) | kwargs
    with pytest.raises(InputError, match=match):
        run_comparison(**args)


def test_duplicate_scene_names_are_rejected():
    with pytest.raises(InputError, match="named"):
        run_comparison([OPEN, OPEN], ["greedy"], 1, None, None)


# ------------------------------------------------------------------ comparative tests: planners x scenes
# (name, scene, sampling budget: iterations per sub-problem). The README: both planners solve every
# shipped scene. The sampling planner runs without a wall-clock cap here, so that the iteration budget
# alone ends every solve and the run is reproducible on a loaded machine; measured with seed 0:
# open_floor 0.2 s, paper_fig4 1.4 s, warehouse_posts 4.4 s at 3000 iterations, custom_robot 21 s at
# 1000 (its hard case: a thin set of valid states). With the default clearance of 3 cm custom_robot
# needs 2000 (42 s; 1000 fails on segment 1).
CASES = [
    ("open_floor", SCENES / "open_floor.toml", 3000),
    ("custom_robot", SCENES / "custom_robot.toml", 2000),
    ("paper_fig4", SCENES / "paper_fig4.toml", 3000),
    ("warehouse_posts", SCENES / "warehouse_posts.toml", 3000),
]


@pytest.mark.parametrize("spec", PLANNERS)
@pytest.mark.parametrize("name, path, iterations", CASES, ids=[c[0] for c in CASES])
def test_both_planners_solve_every_shipped_scene(spec, name, path, iterations):
    scene = load_scene(path)
    plan = plan_scene(scene, _options(spec, 0, iterations=iterations, time_limit=None))
    assert check_plan(plan, scene) == []
    assert plan.planner == spec and plan.stats.success
    assert len(plan.segments) == len(scene.waypoints) - 1
    mu_min = _loop_stats(plan, scene.robot)[0]
    assert mu_min > 0


def test_narrow_gap_sampling_planner_succeeds():
    # RRTConnect, 20 000 iterations per sub-problem (the default) and a 0.1 m turning radius:
    # measured 5 of 6 seeds solved (seed 0 in 4 s), against 3 of 4 with the default 0.3 m. The
    # wall-clock cap is generous, so the iteration budget ends every solve: reproducible.
    scene = load_scene(SCENES / "narrow_gap.toml")
    plan = plan_scene(scene, _options("ompl:RRTConnect", 0, iterations=20000, time_limit=60.0, turning_radius=0.1))
    assert check_plan(plan, scene) == []
    assert _loop_stats(plan, scene.robot)[0] > 0
    # the bases really crossed the wall at x = 3.5 m: all four start west of it, and at least three
    # filed through the 0.3 m passage (a fourth may stay west, its cable over the low wall)
    b = np.asarray(plan.samples.bases)
    assert (b[0, :, 0] < 3.5).all() and (b[-1, :, 0] > 3.5).sum() >= 3


def test_narrow_gap_greedy_solves():
    # README: the greedy planner solves narrow_gap (1/1, deterministic)
    scene = load_scene(SCENES / "narrow_gap.toml")
    plan = plan_scene(scene, PlanOptions(planner="greedy", seed=0))
    assert check_plan(plan, scene) == []
    assert plan.planner == "greedy" and _loop_stats(plan, scene.robot)[0] > 0


@pytest.mark.parametrize("spec", PLANNERS)
def test_both_planners_fail_cleanly_on_a_waypoint_inside_a_pillar(spec):
    scene = load_scene(INFEASIBLE / "waypoint_in_pillar.toml")
    with pytest.raises(PlanningFailed) as info:
        plan_scene(scene, _options(spec, 0, iterations=500, time_limit=5.0))
    assert info.value.segment == 0 and "obstacle" in info.value.reason
    (r,) = [r for r in run_comparison([INFEASIBLE / "waypoint_in_pillar.toml"], [spec], 1, 5.0, 500).rows]
    assert (r.outcome, r.success, r.failure_segment) == ("failed", False, 0)


def test_compare_and_plan_read_the_scene_tables_alike(tmp_path):
    """`mcdpr compare` and `mcdpr plan` run a scene with [planner.*] tables with the same options,
    so they give the same plan (greedy and the sampling planner under an iteration budget)."""
    from mcdpr_ompl.cli import main
    from mcdpr_ompl.plan import read_plan

    text = OPEN.read_text() + ("\n[planner.greedy]\nbase_step = 0.2\nsub_length = 0.3\n"
                               "\n[planner.ompl]\nsub_length = 0.7\nturning_radius = 0.25\n")
    scene_file = tmp_path / "tables.toml"
    scene_file.write_text(text)
    res = run_comparison([scene_file], PLANNERS, runs=1, iterations=ITER, time_limit=TLIM, seed=1)
    assert [r.outcome for r in res.rows] == ["solved", "solved"]
    for rec, extra in zip(res.rows, (["--planner", "greedy"], ["--planner", "ompl", "--iterations", str(ITER),
                                                                 "--time-limit", str(TLIM)])):
        out = tmp_path / f"{extra[1]}.json"
        assert main(["plan", str(scene_file), "--plan-out", str(out), "--seed", "1", "--no-timings", "--quiet",
                     *extra]) == 0
        plan = read_plan(out)
        assert isinstance(plan, Plan) and plan.planner == rec.planner
        # the tables matter: without them the same planner and seed plan something else
        plain = plan_scene(load_scene(OPEN), _options(rec.planner, 1, iterations=ITER, time_limit=TLIM))
        assert plain.stats.n_samples != plan.stats.n_samples or plain.stats.mu_min != plan.stats.mu_min
        assert rec.n_samples == plan.stats.n_samples == len(plan.samples)
        assert rec.mu_min == plan.stats.mu_min
        assert rec.mu_mean == plan.stats.mu_mean
        assert rec.platform_path_length == plan.stats.platform_path_length


def test_quality_columns_agree_with_the_plans(comparison):
    """The comparison's quality figures, recomputed from a replayed plan with plain numpy."""
    rec = next(r for r in comparison.rows if r.planner == "greedy" and r.success)
    scene = load_scene(rec.scene_path)
    plan = plan_scene(scene, _options("greedy", rec.seed))
    mu = plan.samples.mu
    assert rec.mu_p5 == pytest.approx(float(np.percentile(mu, 5)))
    assert rec.mu_min_fraction == pytest.approx(float(mu.min()) / rec.mu_bound)
    wps = scene.waypoint_array
    straight = sum(float(np.linalg.norm(wps[k + 1] - wps[k])) for k in range(len(wps) - 1))
    assert rec.platform_detour == pytest.approx(rec.platform_path_length / straight)
    assert rec.drive_reversals >= 0 and rec.clearance_base_base > 0
    md = comparison.markdown_table()
    assert "µ min / bound" in md and "reversals" in md


def test_the_table_names_the_objective_a_scene_table_sets(tmp_path):
    """A scene's [planner.ompl] objective is what its runs use, and what the table's note names."""
    scene = tmp_path / "open_length.toml"
    scene.write_text(OPEN.read_text() + '\n[planner.ompl]\nobjective = "length"\n')
    res = run_comparison([scene], ["ompl:RRTConnect"], runs=1, iterations=300, seed=1)
    assert res.scene_info["open-floor"]["ompl_resolved"]["objective"] == "length"
    assert "objective length." in res.markdown_table()
    res = run_comparison([OPEN], ["ompl:RRTConnect"], runs=1, iterations=300, seed=1)
    assert "objective mu." in res.markdown_table()


def test_the_table_names_the_time_limit_a_scene_table_sets(tmp_path):
    """Its budget too: a scene's [planner.ompl] time limit, not the default, is the one the note names."""
    scene = tmp_path / "open_limit.toml"
    scene.write_text(OPEN.read_text() + '\n[planner.ompl]\ntime_limit = 7.5\n')
    res = run_comparison([scene], ["ompl:RRTConnect"], runs=1, iterations=300, seed=1)
    assert res.scene_info["open-floor"]["ompl_resolved"]["time_limit"] == 7.5
    md = res.markdown_table()
    assert "300 iterations per sub-problem" in md and "7.5 s per segment" in md, md[-600:]
