"""Campaigns: local pool, Dask, the runs.jsonl store, resume after a kill, lost workers, specs.

The plans of an iteration-bounded campaign must not depend on where they ran: one process, two
pool workers or a ``dask.distributed.LocalCluster`` of two worker processes give the same records
(times aside). A campaign stopped by SIGTERM keeps every finished run in ``runs.jsonl`` and
``--resume`` completes it without repeating or losing a run. A worker killed mid-run (SIGKILL) does
not lose the campaign: its run is started again elsewhere.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

import campaign_jobs  # noqa: E402

from mcdpr_ompl.campaign import Job, RunStore, run_jobs  # noqa: E402
from mcdpr_ompl.cli import main  # noqa: E402
from mcdpr_ompl.compare import (CampaignSpec, load_campaign_spec, run_comparison, run_identity,  # noqa: E402
                                scene_digest)
from mcdpr_ompl.errors import InputError  # noqa: E402
from mcdpr_ompl.options import PlanOptions  # noqa: E402
from mcdpr_ompl.random_scene import generate  # noqa: E402
from mcdpr_ompl.scene import load_scene, parse_scene  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OPEN = ROOT / "scenes" / "open_floor.toml"
PILLAR = ROOT / "tests" / "fixtures" / "infeasible" / "waypoint_in_pillar.toml"
#: a small iteration-bounded campaign: 1 greedy run + 3 RRTConnect runs on open_floor, 4 on a
#: random scene, and the clean failures of an infeasible scene
CAMPAIGN = dict(planners=["greedy", "ompl:RRTConnect"], runs=3, iterations=500, time_limit=20.0, seed=0)
TIMES = ("time_s", "first_solution_s")


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    rnd = tmp_path_factory.mktemp("scenes") / "random5.toml"
    rnd.write_text(generate(5, 2, 2))
    return [OPEN, rnd, PILLAR]


def _figures(rows):
    return [{k: v for k, v in dataclasses.asdict(r).items() if k not in TIMES} for r in rows]


def _same(a, b):
    """Records equal field by field (exact float reprs; NaN equals NaN)."""
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.keys() == y.keys()
        for k in x:
            if repr(x[k]) != repr(y[k]):
                why = f" (failure: {x.get('failure_reason')!r})" if x.get("failure_reason") else ""
                raise AssertionError(f"{x['scene']} {x['planner']} run {x['run']}: {k} {x[k]!r} != {y[k]!r}{why}")


@pytest.fixture(scope="module")
def serial(scenes):
    return run_comparison(scenes, **CAMPAIGN)


# ------------------------------------------------------------------ the same figures wherever runs go
def test_serial_campaign_is_what_the_test_expects(serial):
    outcomes = [(r.scene, r.planner, r.outcome) for r in serial.rows]
    assert len(outcomes) == 3 * 4
    assert {o for s, _, o in outcomes if s == "open-floor"} == {"solved"}
    assert {o for s, _, o in outcomes if s == "waypoint-in-pillar"} == {"failed"}


def test_two_pool_workers_give_the_serial_figures(serial, scenes, tmp_path):
    res = run_comparison(scenes, workers=2, store=tmp_path / "runs.jsonl", **CAMPAIGN)
    _same(_figures(res.rows), _figures(serial.rows))
    lines = (tmp_path / "runs.jsonl").read_text().splitlines()
    assert len(lines) == len(res.rows)
    assert {json.loads(x)["id"] for x in lines} == {
        run_identity(load_scene(r.scene_path), r.planner, _opts(r)) for r in res.rows}


def _opts(r):
    kind = "greedy" if r.planner == "greedy" else "ompl"
    o = {} if kind == "greedy" else {"planner": r.planner.split(":")[1], "iterations": 500, "time_limit": 20.0}
    # an iteration-bounded campaign: the raised tries end on iterations (their cap = the segment's)
    margin = {} if kind == "greedy" else {"trial_time_limit": 20.0}
    return PlanOptions.from_scene(load_scene(r.scene_path), planner=kind, seed=r.seed, timings=True, ompl=o,
                                  margin=margin)


def test_a_dask_local_cluster_of_processes_gives_the_serial_figures(serial, scenes, tmp_path):
    distributed = pytest.importorskip("distributed")  # the test extra installs it: never skipped in CI
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        res = run_comparison(scenes, dask=cl.scheduler_address, **CAMPAIGN)
    _same(_figures(res.rows), _figures(serial.rows))


def test_rows_come_back_in_job_order_and_rebuild_from_the_store(serial, scenes, tmp_path):
    store = tmp_path / "runs.jsonl"
    first = run_comparison(scenes, workers=2, store=store, **CAMPAIGN)
    again = run_comparison(scenes, workers=2, store=store, resume=True,
                           progress=lambda *a: pytest.fail("a recorded run ran again"), **CAMPAIGN)
    _same([dataclasses.asdict(r) for r in again.rows], [dataclasses.asdict(r) for r in first.rows])
    assert again.config["resumed_runs"] == len(first.rows)
    assert [(r.scene, r.planner, r.run) for r in again.rows] == [(r.scene, r.planner, r.run) for r in serial.rows]


def test_a_store_with_runs_is_not_overwritten_without_resume(tmp_path):
    store = tmp_path / "runs.jsonl"
    run_comparison([OPEN], ["greedy"], 1, store=store)
    before = store.read_bytes()
    with pytest.raises(InputError, match="--resume"):
        run_comparison([OPEN], ["greedy"], 1, store=store)
    assert store.read_bytes() == before


# ------------------------------------------------------------------ identity
def test_run_identity_is_the_content_not_the_path(tmp_path):
    text = OPEN.read_text()
    copy = tmp_path / "elsewhere.toml"
    copy.write_text("# a comment and another path\n" + text)
    a, b = load_scene(OPEN), load_scene(copy)
    assert scene_digest(a) == scene_digest(b)
    opts = PlanOptions(planner="ompl", seed=3, ompl={"iterations": 500})
    assert run_identity(a, "ompl:RRTConnect", opts) == run_identity(b, "ompl:RRTConnect", opts)
    moved = parse_scene(text.replace("[2.0, 1.5, 0.6]", "[2.0, 1.5, 0.61]")) if "[2.0, 1.5, 0.6]" in text else None
    variants = [
        run_identity(a, "ompl:RRTstar", opts),
        run_identity(a, "ompl:RRTConnect", PlanOptions(planner="ompl", seed=4, ompl={"iterations": 500})),
        run_identity(a, "ompl:RRTConnect", PlanOptions(planner="ompl", seed=3, ompl={"iterations": 501})),
        run_identity(a, "ompl:RRTConnect", opts, run_timeout=60.0),
        run_identity(dataclasses.replace(a, bounds=(a.bounds[0] - 0.01,) + a.bounds[1:]), "ompl:RRTConnect", opts),
    ]
    if moved is not None:
        variants.append(run_identity(moved, "ompl:RRTConnect", opts))
    assert len(set(variants + [run_identity(a, "ompl:RRTConnect", opts)])) == len(variants) + 1


def test_run_identity_includes_the_package_version(monkeypatch):
    import mcdpr_ompl
    a = load_scene(OPEN)
    opts = PlanOptions()
    before = run_identity(a, "greedy", opts)
    monkeypatch.setattr(mcdpr_ompl, "__version__", mcdpr_ompl.__version__ + ".post1")
    assert run_identity(a, "greedy", opts) != before


# ------------------------------------------------------------------ the store
def test_store_appends_whole_lines_and_drops_a_torn_last_line(tmp_path):
    s = RunStore(tmp_path / "runs.jsonl")
    assert s.load() == {}
    s.append({"id": "a", "x": 1})
    s.append({"id": "b", "x": 2})
    with open(s.path, "ab") as f:
        f.write(b'{"id": "c", "x"')                  # a kill during the write
    assert list(s.load()) == ["a", "b"]
    assert s.path.read_bytes().endswith(b"\n")       # cut back to the last whole line
    s.append({"id": "c", "x": 3})
    s.append({"id": "a", "x": 9})                   # a repeated id: the first record stands
    got = s.load()
    assert list(got) == ["a", "b", "c"] and got["a"]["x"] == 1
    assert len(s.path.read_text().splitlines()) == 4


def test_store_rejects_a_file_that_is_not_a_campaign(tmp_path):
    p = tmp_path / "runs.jsonl"
    p.write_text('{"id": "a"}\nnot json\n{"id": "b"}\n')
    with pytest.raises(InputError, match="line 2"):
        RunStore(p).load()


# ------------------------------------------------------------------ the pool: timeouts and lost workers
def test_pool_runs_jobs_and_reports_timeouts_and_crashes(tmp_path):
    got = {}
    jobs = [Job("sq", campaign_jobs.square, (7,)),
            Job("slow", campaign_jobs.sleep_then, (1, 30.0)),
            Job("dies", campaign_jobs.die, ()),
            Job("once", campaign_jobs.die_once, (str(tmp_path / "marker"), 5))]
    t0 = time.perf_counter()
    run_jobs(jobs, lambda o: got.setdefault(o.key, o), workers=2, timeout=3.0)
    assert time.perf_counter() - t0 < 25.0          # the 30 s job was stopped
    assert (got["sq"].status, got["sq"].value, got["sq"].attempts) == ("done", 49, 1)
    assert got["slow"].status == "timeout" and got["slow"].value is None
    assert got["dies"].status == "crashed" and got["dies"].attempts == 3      # first try + 2 retries
    assert (got["once"].status, got["once"].value, got["once"].attempts) == ("done", 5, 2)


def test_dask_runs_jobs_and_stops_one_over_the_timeout():
    distributed = pytest.importorskip("distributed")
    got = {}
    jobs = [Job("slow", campaign_jobs.sleep_then, (1, 60.0)), Job("sq", campaign_jobs.square, (9,)),
            Job("sq2", campaign_jobs.square, (3,))]
    t0 = time.perf_counter()
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        run_jobs(jobs, lambda o: got.setdefault(o.key, o), dask=cl.scheduler_address, timeout=3.0)
    assert time.perf_counter() - t0 < 50.0           # the 60 s job was stopped, its worker restarted
    assert got["slow"].status == "timeout" and got["slow"].value is None
    assert (got["sq"].status, got["sq"].value) == ("done", 81)
    assert (got["sq2"].status, got["sq2"].value) == ("done", 9)


def _pool_children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid and "spawn_main" in cmd and "resource_tracker" not in cmd:
            out.append(int(d.name))
    return out


def test_the_pool_survives_losing_every_worker_at_once():
    # both workers killed the moment a job ends: one is mid-run, the other between two jobs (pebble
    # may then give the whole pool up: run_jobs starts a new one and runs the lost jobs again)
    got = {}
    killed = []

    def on_outcome(o):
        got.setdefault(o.key, o)
        if not killed:
            for pid in _pool_children(os.getpid()):
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

    jobs = [Job(f"j{k}", campaign_jobs.sleep_then, (k, 0.5 + 0.1 * k)) for k in range(8)]
    run_jobs(jobs, on_outcome, workers=2)
    assert len(killed) >= 2
    assert {k: (o.status, o.value) for k, o in got.items()} == {f"j{k}": ("done", k) for k in range(8)}
    assert max(o.attempts for o in got.values()) >= 2


def test_a_pool_worker_killed_mid_run_does_not_lose_the_campaign(serial, scenes, tmp_path):
    store = tmp_path / "runs.jsonl"
    killed = []

    def progress(done, total, rec):
        if not killed:
            # the first four runs (open_floor) take about a second each: 0.3 s after the first one
            # ends, both workers are planning; one of them is killed mid-run
            time.sleep(0.3)
            pids = sorted(_pool_children(os.getpid()))
            assert pids, "no pool worker found"
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

    res = run_comparison(scenes, workers=2, store=store, progress=progress, **CAMPAIGN)
    assert killed
    _same(_figures(res.rows), _figures(serial.rows))
    entries = [json.loads(x) for x in store.read_text().splitlines()]
    assert len(entries) == len(res.rows) == len({e["id"] for e in entries})
    assert max(e["attempts"] for e in entries) == 2


def test_a_dask_worker_killed_mid_run_does_not_lose_the_campaign(serial, scenes, tmp_path):
    distributed = pytest.importorskip("distributed")
    killed = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        def progress(done, total, rec):
            if not killed:
                nanny = next(iter(cl.workers.values()))
                pid = nanny.process.pid
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

        res = run_comparison(scenes, dask=cl.scheduler_address, progress=progress, **CAMPAIGN)
    assert killed
    _same(_figures(res.rows), _figures(serial.rows))


# ------------------------------------------------------------------ the command line: SIGTERM and --resume
def _cli(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "mcdpr_ompl.cli", "compare", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def test_sigterm_then_resume_completes_the_campaign_without_repeats(serial, scenes, tmp_path):
    out = tmp_path / "out"
    flags = ["--planners", "greedy,ompl:RRTConnect", "--runs", "3", "--iterations", "500", "--time-limit", "20",
             "--seed", "0", "--workers", "2", "--out", out]
    p = _cli(*scenes, *flags)
    runs = out / "runs.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and p.poll() is None:
        if runs.exists() and len(runs.read_text().splitlines()) >= 3:
            break
        time.sleep(0.05)
    assert p.poll() is None, "the campaign ended before it could be interrupted"
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "--resume" in err
    before = runs.read_text().splitlines()
    assert 3 <= len(before) < 12
    assert not (out / "comparison.csv").exists()
    p = _cli(*scenes, *flags)                          # without --resume: refused, nothing touched
    _, err = p.communicate(timeout=60)
    assert p.returncode == 2 and "--resume" in err
    assert runs.read_text().splitlines() == before
    p = _cli(*scenes, *flags, "--resume")
    stdout, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    after = runs.read_text().splitlines()
    assert after[:len(before)] == before               # the finished runs were not repeated
    assert len(after) == 12 == len({json.loads(x)["id"] for x in after})
    assert f"resumed: {len(before)} of 12" in stdout
    rows = json.loads((out / "comparison.json").read_text())["rows"]
    order = [(r.scene, r.planner, r.run) for r in serial.rows]
    assert [(r["scene"], r["planner"], r["run"]) for r in rows] == order
    from mcdpr_ompl.compare import _record_from_entry
    stored = {(e["scene"], e["planner"], e["run"]): _record_from_entry(e) for e in map(json.loads, after)}
    _same(_figures([stored[k] for k in order]), _figures(serial.rows))


# ------------------------------------------------------------------ specs and the command line
def test_a_spec_file_is_the_campaign(tmp_path, capsys):
    spec = tmp_path / "campaign.toml"
    spec.write_text(f'scenes = ["{OPEN}"]\nplanners = ["ompl:RRTConnect"]\nruns = 2\nseed = 4\niterations = 400\n'
                    'time_limit = 20\n[random]\ncount = 1\nseed = 5\nobstacles = 2\nwaypoints = 2\n')
    s = load_campaign_spec(spec)
    assert s == CampaignSpec(scenes=(OPEN,), random={"count": 1, "seed": 5, "obstacles": 2, "waypoints": 2},
                             planners=("ompl:RRTConnect",), runs=2, seed=4, iterations=400, time_limit=20.0)
    out = tmp_path / "out"
    assert main(["compare", "--spec", str(spec), "--out", str(out), "--quiet", "--runs", "1"]) == 0
    rows = json.loads((out / "comparison.json").read_text())["rows"]
    assert [(r["scene"], r["seed"]) for r in rows] == [("open-floor", 4), ("random-5-o2-w2", 4)]
    assert rows[1]["scene_path"] == "random:5"
    ref = run_comparison([OPEN, parse_scene(generate(5, 2, 2), "random:5")], ["ompl:RRTConnect"], runs=1, seed=4,
                         iterations=400, time_limit=20.0)
    from mcdpr_ompl.compare import _record_from_entry
    stored = {e["scene"]: _record_from_entry(e) for e in map(json.loads, (out / "runs.jsonl").read_text().splitlines())}
    _same(_figures([stored["open-floor"], stored["random-5-o2-w2"]]), _figures(ref.rows))


def test_the_objective_reaches_every_sampling_run(tmp_path, capsys):
    """--objective (or a spec's objective key) is the sampling planners' objective in each run's options:
    the run's identity is that of the options with it, not the default's, and the table's note names it."""
    spec = tmp_path / "campaign.toml"
    spec.write_text('objective = "mu+length"\n')
    assert load_campaign_spec(spec).objective == "mu+length"
    out = tmp_path / "out"
    assert main(["compare", str(OPEN), "--planners", "ompl:RRTConnect", "--runs", "1", "--seed", "3",
                 "--iterations", "400", "--objective", "length", "--spec", str(spec), "--out", str(out),
                 "--quiet"]) == 0
    doc = json.loads((out / "comparison.json").read_text())
    assert doc["config"]["ompl_resolved"]["objective"] == "length"
    scene = load_scene(OPEN)
    ident = json.loads((out / "runs.jsonl").read_text().splitlines()[0])["id"]

    def opts(**ompl):
        o = PlanOptions.from_scene(scene, planner="ompl", seed=3, timings=True,
                                   ompl={"iterations": 400, "planner": "RRTConnect", **ompl})
        return dataclasses.replace(o, margin=dataclasses.replace(o.margin, trial_time_limit=o.ompl.time_limit))

    assert ident == run_identity(scene, "ompl:RRTConnect", opts(objective="length"))
    assert ident != run_identity(scene, "ompl:RRTConnect", opts())
    assert "objective length" in (out / "comparison.md").read_text()


@pytest.mark.parametrize("text, match", [
    ("objective = \"speed\"\n", "objective must be one of mu, length, mu\\+length"),
    ("scenes = 3\n", "scenes must be a list"),
    ("planners = [\"astar\"]\n", "astar"),
    ("runs = 0\n", "runs must be an integer >= 1"),
    ("wat = 1\n", "unknown key"),
    ("[random]\nseed = 1\n", "random.count is missing"),
    ("[random]\ncount = 2\nsize = 3\n", "random.size"),
    ("run_timeout = -1\n", "run_timeout"),
    ("scenes = [", "not valid TOML"),
])
def test_bad_spec_files_are_named_errors(tmp_path, text, match):
    spec = tmp_path / "c.toml"
    spec.write_text(text)
    with pytest.raises(InputError, match=match):
        load_campaign_spec(spec)


@pytest.mark.parametrize("args, match", [
    (["--resume", "--restart"], "exclude"),
    (["--workers", "2", "--dask", "tcp://127.0.0.1:1"], "exclude"),
    (["--random-seed", "3"], "--random N"),
    (["--spec", "/nonexistent/c.toml"], "no such file"),
])
def test_bad_campaign_options_exit_2(tmp_path, capsys, args, match):
    assert main(["compare", str(OPEN), "--planners", "greedy", "--out", str(tmp_path / "o"), *args]) == 2
    assert match in capsys.readouterr().err


def test_no_scenes_at_all_exits_2(tmp_path, capsys):
    assert main(["compare", "--out", str(tmp_path / "o")]) == 2
    assert "no scenes" in capsys.readouterr().err


def test_an_unreachable_dask_scheduler_is_an_input_error(tmp_path, capsys):
    pytest.importorskip("distributed")
    t0 = time.perf_counter()
    assert main(["compare", str(OPEN), "--planners", "greedy", "--out", str(tmp_path / "o"),
                 "--dask", "tcp://127.0.0.1:9"]) == 2
    assert "no Dask scheduler" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 30


def test_restart_discards_the_recorded_campaign(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["compare", str(OPEN), "--planners", "greedy", "--out", str(out), "--quiet"]) == 0
    runs = out / "runs.jsonl"
    first = json.loads(runs.read_text())
    assert main(["compare", str(OPEN), "--planners", "greedy", "--out", str(out), "--quiet"]) == 2
    assert main(["compare", str(OPEN), "--planners", "greedy", "--out", str(out), "--quiet", "--restart"]) == 0
    lines = runs.read_text().splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["id"] == first["id"]


def test_a_terminal_gets_a_progress_bar(tmp_path, monkeypatch):
    import io

    from mcdpr_ompl import compare as compare_mod

    class Tty(io.StringIO):
        def isatty(self):
            return True

    buf = Tty()
    monkeypatch.setattr(compare_mod.sys, "stdout", buf)
    assert compare_mod.compare_main([OPEN, PILLAR], ["greedy"], 1, None, None, tmp_path / "o", 0) == 0
    text = buf.getvalue()
    assert "2/2" in text and "1 not solved" in text
    assert "[1/2]" not in text                       # no per-run lines on a terminal
