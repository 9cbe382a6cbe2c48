"""The command line (``mcdpr_ompl.cli``): plan, verify, check, recordings, exit codes 0 / 1 / 2."""

from __future__ import annotations

import json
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
    assert main(["plan", str(SCENES / "paper_fig4.toml"), "--plan-out", str(out), "--quiet"]) == 0
    assert check_plan(read_plan(out), load_scene(SCENES / "paper_fig4.toml")) == []    # the file is a valid plan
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
