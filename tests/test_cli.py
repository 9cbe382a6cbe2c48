"""The command line (``mcdpr_ompl.cli``): plan, verify, check, recordings, exit codes 0 / 1 / 2."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from mcdpr_ompl import load_scene, read_plan
from mcdpr_ompl.cli import main
from oracle import check_plan

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"
INFEASIBLE = Path(__file__).parent / "fixtures" / "infeasible"


def test_cli_plan_and_verify(tmp_path, capsys):
    out = tmp_path / "fig4.json"
    assert main(["plan", str(SCENES / "paper_fig4.toml"), "--plan-out", str(out)]) == 0
    assert check_plan(read_plan(out), load_scene(SCENES / "paper_fig4.toml")) == []    # the file is a valid plan
    # the summary marks the segments the second optimisation pass lowered (their µ differs from the progress line)
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("  segment ")]
    lowered = [bool(s.details.get("optimise", {}).get("plan_floor", {}).get("used")) for s in read_plan(out).segments]
    assert len(lines) == len(lowered) and any(lowered)
    assert [f"{s.mu_min:.2f} N*" in ln for s, ln in zip(read_plan(out).segments, lines)] == lowered
    assert main(["verify", str(SCENES / "paper_fig4.toml"), str(out)]) == 0
    # a hand-corrupted plan file is rejected by verify
    plan = json.loads(out.read_text())
    plan["samples"]["mu"][10] = -1.0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(plan))
    assert main(["verify", str(SCENES / "paper_fig4.toml"), str(bad)]) == 1
    assert "mu" in capsys.readouterr().out


def test_cli_infeasible_names_segment_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "x.json"
    rc = main(["plan", str(INFEASIBLE / "waypoint_in_pillar.toml"), "--plan-out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 1 and "segment" in err and "way-point 1" in err
    assert not out.exists()


@pytest.mark.parametrize("argv", [
    ["plan", "does-not-exist.toml"],
    ["plan", "scenes/open_floor.toml", "--base-step", "-1"],
    ["plan", "scenes/open_floor.toml", "--planner", "astar"],
    ["verify", "scenes/open_floor.toml", "missing.json"],
    ["plan", "scenes/open_floor.toml", "--platform-step", "0.5"],
])
def test_cli_bad_input_exit_2(argv, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    with pytest.raises(SystemExit) as e:
        raise SystemExit(main(argv))
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "error" in err and "Traceback" not in err


def test_cli_check_exit_codes(capsys):
    assert main(["check", str(SCENES / "open_floor.toml"), "--samples", "500"]) == 0
    assert main(["check", str(INFEASIBLE / "waypoint_in_pillar.toml"), "--samples", "500"]) == 1
    assert "UNREACHABLE" in capsys.readouterr().out


def test_check_and_plan_on_a_waypoint_held_only_from_a_closed_off_pocket(tmp_path, capsys):
    """With the scene's [start], `check` judges from it (as `plan` would): not plannable. Without one,
    `check` only warns (`plan` chooses its own start), and `plan`, from the start it chose, fails."""
    fixture = Path(__file__).parent / "fixtures" / "pocket_waypoint.toml"
    with_start = tmp_path / "with_start.toml"
    with_start.write_text(fixture.read_text() + "\n[start]\nbases = [[1.367, 1.189, -2.601], [1.719, 2.189, -0.796], "
                          "[0.74, 2.48, -1.262], [0.527, 1.68, 1.764]]\n")
    assert main(["check", str(with_start), "--seed", "1"]) == 1
    out = capsys.readouterr().out
    assert "   1 UNREACHABLE from the start" in out and "not plannable: way-point(s) 1 " in out
    assert main(["check", str(fixture)]) == 0
    out = capsys.readouterr().out
    assert "   1 warning: every placement found needs a base in such a part" in out and "UNREACHABLE" not in out
    assert main(["plan", str(fixture), "--seed", "1", "--quiet", "--plan-out", str(tmp_path / "p.json")]) == 1
    err = capsys.readouterr().err
    assert "segment 0: way-point 1 [2.652, 0.835, 0.638] is unreachable from the start placement" in err
    assert "the scene gives no [start]" in err and not (tmp_path / "p.json").exists()


def test_check_names_obstacles_entirely_outside_the_floor(tmp_path, capsys):
    """An obstacle wholly beyond the floor bounds is legal but has no effect: `check` says so (and only of it)."""
    scene = tmp_path / "outside.toml"
    scene.write_text(OPEN.read_text() + '\n[[obstacles]]\nname = "far-post"\ncenter = [40.0, 1.0]\nradius = 0.3\n'
                     'height = 2.0\n[[obstacles]]\nname = "edge-post"\ncenter = [0.1, 1.0]\nradius = 0.3\n'
                     'height = 2.0\n')
    assert main(["check", str(scene), "--samples", "300"]) in (0, 1)
    out = capsys.readouterr().out
    assert "entirely outside the floor, so without effect: far-post\n" in out
    assert main(["check", str(OPEN), "--samples", "300"]) == 0
    assert "outside the floor" not in capsys.readouterr().out


def test_cli_plan_writes_a_recording_of_the_plan(tmp_path):
    from rerun.chunk import RrdReader
    plan_path, rrd_path = tmp_path / "p.json", tmp_path / "p.rrd"
    assert main(["plan", str(SCENES / "open_floor.toml"), "--plan-out", str(plan_path), "--rrd", str(rrd_path),
                 "--quiet"]) == 0
    plan = read_plan(plan_path)
    vals = []
    for c in RrdReader(rrd_path).stream().filter(content="/plots/mu", components="Scalars:scalars"):
        rb = c.to_record_batch()
        idx = rb.column("sample").to_numpy()
        v = rb.column("Scalars:scalars").flatten().to_numpy()
        vals.extend(zip(idx.tolist(), v.tolist()))
    vals.sort()
    assert len(plan.samples) > 0
    assert [v for _, v in vals] == pytest.approx(plan.samples.mu.tolist(), abs=0)
    assert len(vals) == len(plan.samples.mu)


def test_bad_ompl_options_from_the_scene_exit_2(tmp_path, capsys):
    text = (SCENES / "open_floor.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.split("[[waypoints]]", 1)[0] + '[planner.ompl]\nsub_length = "abc"\n\n[[waypoints]]'
                   + text.split("[[waypoints]]", 1)[1])
    assert main(["plan", str(bad), "--planner", "ompl", "--plan-out", str(tmp_path / "p.json")]) == 2
    err = capsys.readouterr().err
    assert "planner.ompl.sub_length" in err and "Traceback" not in err
    assert not (tmp_path / "p.json").exists()


@pytest.mark.parametrize("argv, what", [
    (["--mu-min", "nan"], "--mu-min"), (["--mu-min", "inf"], "--mu-min"),
    (["--seed", "99999999999"], "--seed"), (["--planner", "ompl", "--seed", "4294967290"], "--seed"),
])
def test_cli_rejects_non_finite_margins_and_huge_seeds(argv, what, tmp_path, capsys):
    out = tmp_path / "p.json"
    with pytest.raises(SystemExit) as e:
        raise SystemExit(main(["plan", str(SCENES / "open_floor.toml"), "--plan-out", str(out)] + argv))
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert what in err and "Traceback" not in err and not out.exists()


# ------------------------------------------------------------------ outputs checked first, nothing unsafe exported
OPEN = SCENES / "open_floor.toml"


@pytest.fixture(scope="module")
def open_plan_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "open.json"
    assert main(["plan", str(OPEN), "--plan-out", str(out), "--quiet", "--no-timings"]) == 0
    return out


def test_plan_refuses_to_write_over_its_scene_or_with_a_wrong_extension(tmp_path, capsys):
    scene = tmp_path / "x.toml"
    scene.write_text(OPEN.read_text())
    before = scene.read_bytes()
    assert main(["plan", str(scene), "--plan-out", str(scene), "--quiet"]) == 2
    assert "must end in .json" in capsys.readouterr().err
    assert scene.read_bytes() == before
    assert main(["plan", str(scene), "--plan-out", str(tmp_path / "p.json"), "--rrd", str(tmp_path / "r.json"),
                 "--quiet"]) == 2
    assert "--rrd" in capsys.readouterr().err and not (tmp_path / "p.json").exists()


@pytest.mark.parametrize("flag", ["--plan-out", "--rrd"])
def test_unwritable_outputs_fail_before_planning_and_leave_nothing(tmp_path, capsys, flag):
    good = tmp_path / "p.json"
    argv = ["plan", str(OPEN), "--plan-out", str(good), "--rrd", str(tmp_path / "r.rrd")]
    argv[argv.index(flag) + 1] = "/proc/mcdpr-test/x" + (".json" if flag == "--plan-out" else ".rrd")
    assert main(argv) == 2
    cap = capsys.readouterr()
    assert "/proc/mcdpr-test" in cap.err and "Traceback" not in cap.err
    assert "segment" not in cap.out                                   # nothing was planned
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_failed_output_removes_the_other(tmp_path, monkeypatch):
    from mcdpr_ompl.plan import Plan

    def full(self, path):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(Plan, "write", full)
    assert main(["plan", str(OPEN), "--plan-out", str(tmp_path / "p.json"), "--rrd", str(tmp_path / "r.rrd"),
                 "--quiet"]) == 2
    assert list(tmp_path.iterdir()) == []


def test_a_failure_of_the_quality_report_still_writes_the_plan(tmp_path, monkeypatch, capsys):
    # the quality figures are a report on a plan that passed the gate: where they fail, the plan is still written
    import mcdpr_ompl.quality
    from mcdpr_ompl.errors import InputError

    def broken(*a, **k):
        raise InputError("the time law found no room")
    monkeypatch.setattr(mcdpr_ompl.quality, "plan_quality", broken)
    out = tmp_path / "p.json"
    assert main(["plan", str(OPEN), "--planner", "greedy", "--first-solution", "--plan-out", str(out), "--quiet"]) == 0
    assert "quality figures were left out: the time law found no room" in capsys.readouterr().err
    assert check_plan(read_plan(out), load_scene(OPEN)) == []
    assert "quality" not in json.loads(out.read_text())["stats"]          # (a normal plan file has it)


def test_compare_checks_its_output_folder_before_any_run(capsys):
    assert main(["compare", str(OPEN), "--out", "/proc/mcdpr-test-cmp", "--planners", "greedy"]) == 2
    cap = capsys.readouterr()
    assert "/proc/mcdpr-test-cmp" in cap.err and "[1/" not in cap.out


def test_export_takes_the_format_from_the_extension(tmp_path, open_plan_file, capsys):
    assert main(["export", str(open_plan_file), "-o", str(tmp_path / "t.json")]) == 0
    assert json.loads((tmp_path / "t.json").read_text())["format"] == "mcdpr-trajectory/1"
    assert main(["export", str(open_plan_file), "-o", str(tmp_path / "t.csv")]) == 0
    assert (tmp_path / "t.csv").read_text().startswith("t_s,")
    for argv, what in ((["-o", str(tmp_path / "t.txt")], "must end in .csv or .json"),
                       (["-o", str(tmp_path / "u.json"), "--format", "csv"], "--format"),
                       (["-o", str(open_plan_file)], "would overwrite the input file")):
        capsys.readouterr()
        assert main(["export", str(open_plan_file), *argv]) == 2
        assert what in capsys.readouterr().err
    assert not (tmp_path / "u.json").exists() and not (tmp_path / "t.txt").exists()


def _edited(src: Path, dst: Path, edit) -> Path:
    d = json.loads(src.read_text())
    edit(d)
    dst.write_text(json.dumps(d))
    return dst


def _sideways(d, k=100, j=1, by=0.3):
    """Move base j of sample k by ``by`` metres across its own heading (a sideways slide)."""
    x, y, yaw = d["samples"]["bases"][k][j]
    d["samples"]["bases"][k][j] = [x - by * math.sin(yaw), y + by * math.cos(yaw), yaw]


@pytest.mark.parametrize("edit, rule", [
    (_sideways, "heading"),             # the first violation or in the counts: "[heading]" / "heading: n"
    (lambda d: d["samples"]["mu"].__setitem__(50, d["samples"]["mu"][50] + 1.0), "[mu-stored]"),
    (lambda d: d["stats"].__setitem__("success", False), "stats.success is false"),
], ids=["sideways", "edited-mu", "partial"])
def test_export_and_plot_refuse_a_plan_that_breaks_the_format(tmp_path, open_plan_file, capsys, edit, rule):
    bad = _edited(open_plan_file, tmp_path / "bad.json", edit)
    assert main(["export", str(bad), "-o", str(tmp_path / "t.csv")]) == 2
    assert rule in capsys.readouterr().err
    assert main(["plot", str(bad), "-o", str(tmp_path / "f.png")]) == 2
    assert rule in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json"]
    assert main(["plot", str(bad), "-o", str(tmp_path / "f.png"), "--force"]) == 0     # to debug it
    assert (tmp_path / "f.png").stat().st_size > 1000


def test_outputs_follow_the_umask(tmp_path, open_plan_file):
    import os
    old = os.umask(0o022)
    try:
        assert main(["plan", str(OPEN), "--plan-out", str(tmp_path / "p.json"), "--quiet"]) == 0
        assert main(["export", str(open_plan_file), "-o", str(tmp_path / "t.csv")]) == 0
        assert main(["export", str(open_plan_file), "-o", str(tmp_path / "t.json")]) == 0
    finally:
        os.umask(old)
    for name in ("p.json", "t.csv", "t.json"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o644, name


def test_flags_of_the_other_planner_are_reported(capsys):
    assert main(["plan", str(OPEN), "--iterations", "5", "--no-simplify", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "--iterations applies to --planner ompl only" in err and "--no-simplify" in err
    assert main(["plan", str(OPEN), "--planner", "ompl", "--iterations", "300", "--base-step", "0.2", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "--base-step applies to --planner greedy only" in err and "--iterations" not in err


def test_mu_min_must_be_non_negative_and_a_failure_it_causes_names_it(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["plan", str(OPEN), "--mu-min", "-1"])
    assert exc.value.code == 2 and "expected a finite number >= 0" in capsys.readouterr().err
    assert main(["plan", str(OPEN), "--mu-min", "50", "--quiet"]) == 1
    assert "--mu-min 50 N" in capsys.readouterr().err


def test_plan_says_when_nothing_was_saved(capsys):
    assert main(["plan", str(OPEN)]) == 0
    assert "plan not saved" in capsys.readouterr().out


def test_an_ascii_terminal_gets_mu_instead_of_a_crash():
    import os
    import subprocess
    import sys
    env = dict(os.environ, PYTHONIOENCODING="ascii")
    r = subprocess.run([sys.executable, "-m", "mcdpr_ompl.cli", "plan", str(OPEN)], capture_output=True, text=True,
                       env=env, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert "mu min" in r.stdout and "µ" not in r.stdout
    r = subprocess.run([sys.executable, "-m", "mcdpr_ompl.cli", "check", str(OPEN), "--samples", "200"],
                       capture_output=True, text=True, env=env, cwd=ROOT)
    assert r.returncode == 0 and "best mu" in r.stdout


def test_a_closed_standard_output_is_no_traceback():
    """`mcdpr check SCENE >&-`: nothing to print to, the command still runs and says nothing of it."""
    import os
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-m", "mcdpr_ompl.cli", "check", str(OPEN), "--samples", "100"],
                       stderr=subprocess.PIPE, text=True, cwd=ROOT, preexec_fn=lambda: os.close(1), timeout=300)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and "Exception ignored" not in r.stderr


def test_a_closed_standard_output_is_no_traceback_once_ompl_ran(tmp_path):
    """The end without teardown after OMPL flushes only the streams there are (`... --planner ompl >&-`)."""
    import os
    import subprocess
    import sys
    out = tmp_path / "plan.json"
    r = subprocess.run([sys.executable, "-m", "mcdpr_ompl.cli", "plan", str(OPEN), "--planner", "ompl",
                        "--first-solution", "--plan-out", str(out)],
                       stderr=subprocess.PIPE, text=True, cwd=ROOT, preexec_fn=lambda: os.close(1), timeout=300)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and out.is_file()


def test_auto_warns_that_dubins_shapes_its_sampling_rungs_only(capsys):
    rc = main(["plan", str(INFEASIBLE / "waypoint_in_pillar.toml"), "--planner", "auto", "--base-model", "dubins"])
    assert rc == 1
    assert "--base-model dubins shapes the sampling rungs of --planner auto only" in capsys.readouterr().err


def test_a_log_hears_from_a_long_segment_every_half_minute():
    """Without a terminal, a segment whose steps take long gets a "still planning" line once 30 s have
    passed without a line (and not before), then again 30 s after that one."""
    import io

    from mcdpr_ompl.cli import _PlanProgress
    from mcdpr_ompl.task import ProgressEvent
    out = io.StringIO()
    prog = _PlanProgress("test", 2, stream=out)
    prog(ProgressEvent("segment", 0, 2, 0.0))
    for t, k in ((5.0, 0), (20.0, 1), (31.0, 2), (45.0, 3), (62.0, 4)):
        prog(ProgressEvent("step", 0, 2, t, done=k, total=9, what="attempt"))
    lines = out.getvalue().splitlines()
    assert lines == ["segment 0->1: still planning (attempt 3/9), 31.0 s elapsed",
                     "segment 0->1: still planning (attempt 5/9), 62.0 s elapsed"]


def test_a_reader_that_closes_the_pipe_loses_the_printout_not_the_plan(tmp_path):
    """`mcdpr plan ... | head -1`: the summary meets a closed pipe; the plan is still written, the exit
    code is success, and nothing about a broken pipe reaches the user."""
    import subprocess
    import sys
    out = tmp_path / "plan.json"
    p = subprocess.Popen([sys.executable, "-m", "mcdpr_ompl.cli", "plan", str(OPEN), "--plan-out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    p.stdout.close()                      # the reader is gone before the first line
    err = p.stderr.read().decode()
    assert p.wait(timeout=300) == 0, err
    assert "Broken pipe" not in err and "Traceback" not in err
    assert check_plan(read_plan(out), load_scene(OPEN)) == []


def test_every_option_of_every_command_has_a_help_line_with_its_default():
    import argparse

    from mcdpr_ompl.cli import build_parser
    parser = build_parser()
    subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert set(subs.choices) == {"check", "plan", "verify", "plot", "replay", "compare", "export"}
    for name, sub in subs.choices.items():
        text = sub.format_help()
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help, f"mcdpr {name} {action.dest}: no help line"
            if action.option_strings and action.default not in (None, False) and not isinstance(action.default, bool):
                assert str(action.default) in text, f"mcdpr {name} {action.option_strings[0]}: default not shown"
    assert "per sub-problem" in subs.choices["plan"].format_help()


# ------------------------------------------------------------------------------------------- progress
def test_progress_off_a_terminal_is_one_line_per_solved_segment(capsys):
    assert main(["plan", str(OPEN)]) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("segment ")]
    assert [ln.split(" solved")[0] for ln in lines] == ["segment 0->1", "segment 1->2"]
    assert all("greedy" in ln and "s elapsed" in ln for ln in lines)
    assert main(["plan", str(OPEN), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_progress_on_a_terminal_shows_the_step_elapsed_time_and_the_time_left():
    import io

    from mcdpr_ompl.cli import _PlanProgress
    from mcdpr_ompl.task import ProgressEvent

    class TTY(io.StringIO):
        def isatty(self):
            return True

    out = TTY()
    prog = _PlanProgress("scene [ompl:RRTConnect]", 4, stream=out)
    prog.bar.min_interval = 0.0
    prog(ProgressEvent("segment", 1, 4, 10.0))
    prog(ProgressEvent("step", 1, 4, 12.0, done=1, total=5, what="sub-problem"))
    prog.close()
    text = out.getvalue()
    assert "segment 1->2: sub-problem 2/5, 12.0 s" in text
    # 1.2 of 4 segments done after 12 s: 28 s left
    assert "about 28 s left" in text
    assert not [ln for ln in text.splitlines() if ln.startswith("segment ")]     # no per-segment lines on a TTY


def test_after_a_failure_the_solved_segments_are_listed(capsys):
    import io

    from mcdpr_ompl.cli import _PlanProgress
    from mcdpr_ompl.plan import SegmentRecord
    from mcdpr_ompl.task import ProgressEvent

    out = io.StringIO()
    prog = _PlanProgress("s", 3, stream=out)
    for i in range(2):
        prog(ProgressEvent("segment-done", i, 3, 1.0 + i, record=SegmentRecord(i, i + 1, "greedy", mu_min=0.5)))
    prog(ProgressEvent("failed", 2, 3, 4.0, message="nope"))
    prog.report_solved()
    assert out.getvalue().splitlines()[-1] == "solved before the failure: segment(s) 0->1, 1->2"


def test_a_segment_planned_again_is_listed_once():
    """The payload re-plan solves segment i-1 again after segment i failed to hold the load: the
    list of solved segments keeps the last plan of each, in order."""
    import io

    from mcdpr_ompl.cli import _PlanProgress
    from mcdpr_ompl.plan import SegmentRecord
    from mcdpr_ompl.task import ProgressEvent

    out = io.StringIO()
    prog = _PlanProgress("s", 4, stream=out)
    for i in (0, 1, 1, 2):                      # segment 1 planned again before segment 2
        prog(ProgressEvent("segment-done", i, 4, 1.0 + i, record=SegmentRecord(i, i + 1, "greedy", mu_min=0.5)))
    prog(ProgressEvent("failed", 3, 4, 5.0, message="nope"))
    prog.report_solved()
    assert out.getvalue().splitlines()[-1] == "solved before the failure: segment(s) 0->1, 1->2, 2->3"


def test_bit_star_leaves_no_nanobind_leak_report_and_the_plan_is_written(tmp_path):
    """BIT* keeps OMPL objects alive until the interpreter's teardown, where nanobind would print
    "leaked instance" reports; the console script ends the process once every output is written."""
    import subprocess
    import sys
    out = tmp_path / "bit.json"
    r = subprocess.run([sys.executable, "-m", "mcdpr_ompl.cli", "plan", str(OPEN), "--planner", "ompl",
                        "--ompl-planner", "BITstar", "--iterations", "300", "--plan-out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "leaked" not in r.stderr and "nanobind" not in r.stderr
    assert read_plan(out).stats.success and "plan written to" in r.stdout


def _scene_file(tmp_path, name, body):
    path = tmp_path / f"{name}.toml"
    path.write_text(f'name = "{name}"\n[floor]\nbounds = [0.0, 0.0, 6.0, 5.0]\n' + body)
    return path


def test_check_reports_a_waypoint_within_the_clearance_the_scene_requires(tmp_path, capsys):
    """A post 0.3 m from way-point 0 (centre to platform, radius 0.1 m: a gap of 0.2 m). With a
    required clearance of 0.5 m no cable can keep it: `check` says so (as `plan` fails); with 0.1 m it
    is no concern."""
    body = ('[[obstacles]]\nname = "post-a"\ncenter = [1.8, 1.5]\nradius = 0.1\nheight = 2.0\n'
            '[[waypoints]]\nposition = [1.5, 1.5, 0.8]\n[[waypoints]]\nposition = [4.0, 3.0, 0.8]\n')
    tight = _scene_file(tmp_path, "tight", body + "[planner]\nclearance = 0.5\n")
    assert main(["check", str(tight), "--samples", "500"]) == 1
    out = capsys.readouterr().out
    assert "   0 within the required clearance 0.5 m of obstacle 'post-a'" in out
    assert "not plannable: way-point(s) 0 within the scene's required clearance 0.5 m" in out
    assert main(["plan", str(tight), "--quiet"]) == 1
    assert "within the clearance 0.5 m of obstacle 'post-a'" in capsys.readouterr().err
    loose = _scene_file(tmp_path, "loose", body + "[planner]\nclearance = 0.1\n")
    assert main(["check", str(loose), "--samples", "500"]) == 0
    assert "within the required clearance" not in capsys.readouterr().out


def test_check_says_when_the_scenes_own_start_fails(tmp_path, capsys):
    """All four [start] bases on one side of way-point 0: µ < 0 there. The verdict names the [start],
    not a placement search that did not run."""
    body = ('[[waypoints]]\nposition = [3.0, 2.5, 0.8]\n[[waypoints]]\nposition = [4.0, 3.0, 0.8]\n'
            '[start]\nbases = [[0.5, 1.0, 0.0], [0.5, 2.0, 0.0], [0.5, 3.0, 0.0], [0.5, 4.0, 0.0]]\n')
    assert main(["check", str(_scene_file(tmp_path, "one_side", body)), "--samples", "500"]) == 1
    out = capsys.readouterr().out
    assert "not plannable: the scene's [start] placement does not hold the platform at way-point 0" in out
    assert "placement found for way-point(s) 0" not in out


def test_check_says_when_the_scenes_own_start_fails_only_with_the_payload(tmp_path, capsys):
    """A [start] round way-point 0 that holds the empty platform (µ > 0) but not with the 0.8 kg it
    picks there: the verdict says the payload is what fails, not a collision."""
    body = ('[[waypoints]]\nposition = [1.5, 1.5, 0.85]\ntask = "pick"\npayload = 0.8\n'
            '[[waypoints]]\nposition = [4.5, 2.0, 0.85]\ntask = "place"\n'
            '[start]\nbases = [[0.7, 0.7, 0.785], [2.3, 0.7, -0.785], [2.3, 2.3, 0.785], [0.7, 2.3, -0.785]]\n')
    assert main(["check", str(_scene_file(tmp_path, "tight_start", body)), "--samples", "500"]) == 1
    out = capsys.readouterr().out
    lines = [ln for ln in out.splitlines() if ln.lstrip().startswith(("0 pick", "with its payload"))]
    assert "ok" in lines[0] and "UNREACHABLE" in lines[1], lines        # empty held, loaded not
    assert ("not plannable: the scene's [start] placement holds the empty platform at way-point 0 but not with "
            "its payload") in out
    assert "collision or" not in out


def test_an_unreachable_payload_waypoint_is_reported_unreachable_not_too_heavy(tmp_path, capsys):
    """A pick in the middle of a 3.6 m table (bases >= 2.05 m away, cables almost flat): no placement
    holds even the bare platform there, so a payload is not the reason to give."""
    body = ('[[obstacles]]\nname = "big-table"\ncenter = [3.0, 2.5]\nradius = 1.8\nheight = 0.8\n'
            '[[waypoints]]\nposition = [0.6, 0.6, 0.8]\ntask = "via"\n'
            '[[waypoints]]\nposition = [3.0, 2.5, 0.9]\ntask = "pick"\npayload = 0.5\n'
            '[[waypoints]]\nposition = [5.4, 4.4, 0.8]\ntask = "place"\n')
    scene = _scene_file(tmp_path, "big_table", body)
    assert main(["plan", str(scene), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "way-point 1 [3.0, 2.5, 0.9] is unreachable: the placement search found no base placement" in err
    assert "payload" not in err


def test_an_iteration_budget_on_the_command_line_bounds_the_raised_tries_by_iterations_too():
    # `mcdpr plan --iterations N` (as an iteration-bounded comparison): the raised-threshold tries lose
    # their quick wall-clock cap (it becomes the segment's, --time-limit), so a slow machine cannot cut
    # them short; without --iterations they keep it
    from mcdpr_ompl.cli import _plan_options, build_parser
    from mcdpr_ompl.options import MarginOptions

    scene = load_scene(OPEN)
    quick = MarginOptions().trial_time_limit
    args = build_parser().parse_args(["plan", str(OPEN), "--planner", "ompl"])
    assert _plan_options(args, scene).margin.trial_time_limit == quick
    args = build_parser().parse_args(["plan", str(OPEN), "--planner", "ompl", "--iterations", "500"])
    opts = _plan_options(args, scene)
    assert opts.ompl.iterations == 500 and opts.margin.trial_time_limit == opts.ompl.time_limit > quick
    args = build_parser().parse_args(["plan", str(OPEN), "--planner", "ompl", "--iterations", "500", "--time-limit", "7"])
    assert _plan_options(args, scene).margin.trial_time_limit == 7.0
