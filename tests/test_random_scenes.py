"""Random scenes (mcdpr_ompl.random_scene, tools/random_scene.py): always valid input; the planners never return an invalid plan.

The property test plans 100 seeded random scenes (3–5 m floors, 0–3 obstacles, 2–3 way-points)
in two worker processes: the greedy planner with its defaults on all 100 (about 2 s per scene on
average, most of it in the failing ones); the sampling planner (RRTConnect, its default pipeline
with a small budget: 500 iterations per sub-problem, 3 s per segment) on the first 50, which hold
every combination of obstacle and way-point counts (about 1 s per scene). Whatever a planner returns
must be a plan that passes the independent plan oracle (``tests/oracle.py``: :func:`check_plan`,
re-checked here, in the test process, against the scene's own way-points) or a clean
:class:`~mcdpr_ompl.errors.PlanningFailed` naming a segment and a reason; never an invalid plan,
never another exception.
"""

from __future__ import annotations

import subprocess
import math
import multiprocessing
import os
import sys
import tomllib
import traceback
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

sys.path.insert(0, str(Path(__file__).parent))

from oracle import check_plan  # noqa: E402

from mcdpr_ompl.errors import InputError, PlanningFailed  # noqa: E402
from mcdpr_ompl.plan import Plan  # noqa: E402
from mcdpr_ompl.scene import parse_scene  # noqa: E402
from mcdpr_ompl.statics import capacity_margin_one  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
from mcdpr_ompl import random_scene  # noqa: E402
from mcdpr_ompl.random_scene import campaign_scenes, generate  # noqa: E402

N_SCENES = 100
OMPL_BUDGET = {"planner": "RRTConnect", "iterations": 500, "time_limit": 3.0}
#: planner configuration -> (PlanOptions.planner, ompl options, scenes planned)
CONFIGS = {
    "greedy": ("greedy", {}, range(N_SCENES)),
    "ompl": ("ompl", OMPL_BUDGET, range(N_SCENES // 2)),   # every (obstacles, way-points) pair: period 8
}


def scene_args(k: int) -> tuple[int, int, int]:
    """(seed, obstacles, way-points) of random scene k."""
    return k, k % 4, 2 + (k // 4) % 2


# ------------------------------------------------------------------ the generator
@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n_obst=st.integers(0, 8), n_wp=st.integers(2, 6),
       side=st.tuples(st.floats(3.0, 5.0), st.floats(3.0, 5.0)) | st.none(),
       tall=st.floats(0.0, 1.0))
def test_generated_scenes_are_valid_and_as_asked(seed, n_obst, n_wp, side, tall):
    text = generate(seed, n_obst, n_wp, size=side, tall_fraction=tall)
    scene = parse_scene(text)
    raw = tomllib.loads(text)
    assert len(scene.obstacles) == n_obst and len(scene.waypoints) == n_wp
    assert scene.start is None and "robot" not in raw
    xmin, ymin, xmax, ymax = scene.bounds
    assert (xmin, ymin) == (0.0, 0.0)
    if side is None:
        assert 3.0 <= xmax <= 5.0 and 3.0 <= ymax <= 5.0
    else:
        assert (xmax, ymax) == pytest.approx(side, abs=5e-4)
    assert [w.task for w in scene.waypoints] == ["pick"] + ["via"] * (n_wp - 2) + ["place"]
    for o in scene.obstacles:
        table = o.name.startswith("table")
        assert 0.25 <= o.radius <= 0.5 if table else 0.05 <= o.radius <= 0.15
        assert 0.4 <= o.height <= 0.85 if table else 1.5 <= o.height <= 2.5
    wps = scene.waypoint_array
    for w in wps:
        for o in scene.obstacles:
            if math.hypot(w[0] - o.center[0], w[1] - o.center[1]) < o.radius:
                # only above a table top, never inside an obstacle's volume
                assert o.name.startswith("table") and w[2] > o.height
    assert (np.linalg.norm(np.diff(wps, axis=0), axis=1) >= 0.3 - 1e-9).all()


def test_generation_is_seeded():
    assert generate(7, 3, 3) == generate(7, 3, 3)
    assert generate(7, 3, 3) != generate(8, 3, 3)
    assert generate(np.random.default_rng(5), 2, 2) == generate(np.random.default_rng(5), 2, 2)


@pytest.mark.parametrize("args, match", [((0, -1, 3), "n_obstacles"), ((0, 2, 1), "n_waypoints"),
                                         ((-3, 2, 2), "seed"), ((0, 2.5, 2), "n_obstacles")])
def test_bad_generator_arguments(args, match):
    with pytest.raises(InputError, match=match):
        generate(*args)


def test_bad_sizes():
    with pytest.raises(InputError, match="size"):
        generate(0, 1, 2, size=(1.0, 4.0))
    with pytest.raises(InputError, match="size_range"):
        generate(0, 1, 2, size_range=(5.0, 3.0))


def test_cli_writes_the_generated_scene(tmp_path, capsys):
    out = tmp_path / "s.toml"
    assert random_scene.main(["--seed", "11", "--obstacles", "4", "--waypoints", "3", "--size", "4", "4",
                              "-o", str(out)]) == 0
    assert out.read_text() == generate(11, 4, 3, size=(4.0, 4.0))
    assert random_scene.main(["--seed", "11", "--obstacles", "-2"]) == 2
    assert "n_obstacles" in capsys.readouterr().err


def test_the_generator_in_the_package_still_makes_the_scenes_the_tool_made():
    # tests/fixtures/cluttered_pick.toml was written by tools/random_scene.py before the generator moved
    fixture = (ROOT / "tests" / "fixtures" / "cluttered_pick.toml").read_text()
    body = fixture[fixture.index("# Random scene"):]
    assert generate(126, 2, 3) == body


def test_the_tools_shortcut_runs_the_package_generator(tmp_path):
    out = tmp_path / "s.toml"
    subprocess.run([sys.executable, str(ROOT / "tools" / "random_scene.py"), "--seed", "5", "-o", str(out)],
                   check=True, capture_output=True)
    assert out.read_text() == generate(5)


def test_campaign_scenes_are_the_seeded_scenes_in_order():
    scenes = campaign_scenes(3, seed=40, n_obstacles=2, n_waypoints=2)
    assert [s.name for s in scenes] == [f"random-{k}-o2-w2" for k in (40, 41, 42)]
    for k, sc in zip((40, 41, 42), scenes):
        assert sc == parse_scene(generate(k, 2, 2), f"random:{k}")
        assert sc.source == f"random:{k}"
    with pytest.raises(InputError, match="count"):
        campaign_scenes(0)
    with pytest.raises(InputError, match="seed"):
        campaign_scenes(2, seed=-1)


# ------------------------------------------------------------------ property: valid plan or clean failure
def _plan_one(k: int, config: str):
    """Worker: plan random scene k. Returns ("plan", plan JSON) / ("failed", segment, reason) / ("error", text)."""
    from mcdpr_ompl.pipeline import PlanOptions, plan_scene
    seed, n_obst, n_wp = scene_args(k)
    scene = parse_scene(generate(seed, n_obst, n_wp))
    planner, ompl, _ = CONFIGS[config]
    opts = PlanOptions(planner=planner, seed=seed, ompl=dict(ompl))
    try:
        plan = plan_scene(scene, opts)
    except PlanningFailed as exc:
        return ("failed", exc.segment, exc.reason)
    except Exception:  # noqa: BLE001 — reported as a test failure in the parent
        return ("error", traceback.format_exc())
    return ("plan", plan.to_json())


@pytest.fixture(scope="module")
def outcomes():
    jobs = [(k, c) for c, (_, _, ks) in CONFIGS.items() for k in ks]
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1), mp_context=ctx) as pool:
        futures = {job: pool.submit(_plan_one, *job) for job in jobs}
        return {job: f.result(timeout=300) for job, f in futures.items()}


@pytest.mark.parametrize("planner", list(CONFIGS))
def test_random_scenes_give_valid_plans_or_clean_failures(outcomes, planner):
    solved = failed = 0
    scenes = CONFIGS[planner][2]
    for k in scenes:
        seed, n_obst, n_wp = scene_args(k)
        scene = parse_scene(generate(seed, n_obst, n_wp))
        out = outcomes[(k, planner)]
        assert out[0] != "error", f"scene {k}, {planner}: unexpected exception\n{out[1]}"
        if out[0] == "failed":
            segment, reason = out[1], out[2]
            assert isinstance(segment, int) and 0 <= segment < n_wp - 1, (k, segment)
            assert isinstance(reason, str) and reason.strip(), k
            failed += 1
            continue
        plan = Plan.from_json(out[1], f"scene {k}, {planner}")
        assert plan.planner == ("greedy" if planner == "greedy" else f"ompl:{OMPL_BUDGET['planner']}")
        problems = check_plan(plan, scene, seed=k)
        assert problems == [], f"scene {k}, {planner}: invalid plan returned: {problems[:3]}"
        # µ recomputed one sample at a time (plain-Python implementation) stays positive
        b, p = plan.samples.bases, plan.samples.platform
        assert min(capacity_margin_one(b[i], p[i], scene.robot) for i in range(len(p))) > 0
        solved += 1
    # the study is not vacuous: plans are returned (and, over 100 scenes, failures occur too)
    assert solved >= 0.3 * len(scenes), (solved, failed)
    if len(scenes) == N_SCENES:
        assert failed >= 1, (solved, failed)
