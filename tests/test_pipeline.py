"""The greedy pipeline stage by stage, the validation gate, plan files and the CLI exit codes."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from mcdpr_ompl.cli import main
from mcdpr_ompl.errors import PlanningFailed
from mcdpr_ompl.geometry import CollisionChecker
from mcdpr_ompl.greedy import GreedyParams, base_search, candidate_steps
from mcdpr_ompl.pipeline import PlanOptions, plan_scene
from mcdpr_ompl.planfile import read_plan, write_plan
from mcdpr_ompl.platform_path import PlatformParams, coordinate, platform_path, straight_curve
from mcdpr_ompl.scene import load_scene, parse_scene
from mcdpr_ompl.smoothing import _assemble, smooth_path, turn_then_drive
from mcdpr_ompl.statics import capacity_margin
from mcdpr_ompl.motion import heading_errors
from mcdpr_ompl.validation import validate_samples

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"
INFEASIBLE = Path(__file__).parent / "fixtures" / "infeasible"


def _angle_to_line(direction, heading):
    d = (direction - heading + math.pi) % (2 * math.pi) - math.pi
    d = abs(d)
    return min(d, math.pi - d)


@pytest.fixture(scope="module")
def open_plan():
    scene = load_scene(SCENES / "open_floor.toml")
    return scene, plan_scene(scene, PlanOptions(seed=0, timings=False))


# ------------------------------------------------------------------------------- candidates
@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5, math.pi])
def test_candidates_respect_differential_drive(yaw):
    pose = np.array([1.0, 2.0, yaw])
    c = candidate_steps(pose, 0.3, turn_in_place=True)
    assert np.allclose(c[0, :2], pose[:2]) and _angle_to_line(c[0, 2], yaw) < 1e-12   # stay first
    moving = 0
    for x, y, th in c[1:]:
        d = math.hypot(x - 1.0, y - 2.0)
        turn = abs((th - yaw + math.pi) % (2 * math.pi) - math.pi)
        assert turn <= math.pi / 4 + 1e-12
        if d > 1e-12:
            moving += 1
            assert d == pytest.approx(0.3)
            # the motion lies along the new heading (forward or reverse): never sideways
            assert _angle_to_line(math.atan2(y - 2.0, x - 1.0), th) < 1e-9
    assert moving == 6                                    # forward, backward, four diagonals
    # no candidate moves perpendicular to the current heading
    for x, y, _ in c[1:]:
        if math.hypot(x - 1.0, y - 2.0) > 0:
            assert _angle_to_line(math.atan2(y - 2.0, x - 1.0), yaw) <= math.pi / 4 + 1e-9


def test_turn_then_drive_is_differential_drive():
    rng = np.random.default_rng(3)
    kf = [np.column_stack([rng.uniform(0, 3, 4), rng.uniform(0, 3, 4), rng.uniform(-3, 3, 4)])]
    for _ in range(10):
        prev = kf[-1]
        nxt = np.array([candidate_steps(prev[j], 0.2)[rng.integers(0, 9)] for j in range(4)])
        kf.append(nxt)
    raw = turn_then_drive(np.array(kf))
    err, moved = heading_errors(raw.samples)
    assert err.max() < 1e-6
    assert np.hypot(*np.moveaxis(np.diff(raw.samples[:, :, :2], axis=0), -1, 0)).max() <= 0.04 + 1e-12
    assert np.allclose(raw.samples[raw.keyframe_index], np.array(kf))


# ------------------------------------------------------------------------------- base search
def test_base_search_increases_mu_and_avoids_obstacles():
    scene = load_scene(SCENES / "paper_fig4.toml")
    checker = CollisionChecker.from_scene(scene)
    start = np.asarray(scene.start)
    target = scene.waypoint_array[1]
    res = base_search(start, target, checker, GreedyParams())
    assert np.all(np.diff(res.mu) > 0)                     # strictly climbing, as Algorithm 1
    assert res.mu[-1] > 0 > res.mu[0]
    assert np.isclose(res.mu[-1], capacity_margin(res.keyframes[-1], target))
    assert (checker.base_violations(res.keyframes) == 0).all()
    sw = checker.swept_violations(res.keyframes[:-1, :, :2], res.keyframes[1:, :, :2])
    assert (sw == 0).all()


# ------------------------------------------------------------------------------- smoothing
def _corner_case():
    """Bases drive an L around an obstacle placed so that a spline through the corner cuts it."""
    toml = """
name = "corner"
[floor]
bounds = [-5.0, -5.0, 5.0, 5.0]
[robot]
base_radius = 0.05
[[obstacles]]
name = "corner-post"
center = [1.34, 0.16]
radius = 0.1
height = 2.0
[[waypoints]]
position = [0.0, 0.0, 0.8]
[[waypoints]]
position = [0.5, 0.5, 0.8]
"""
    scene = parse_scene(toml)
    checker = CollisionChecker.from_scene(scene)
    k = []
    base_far = np.array([[-3.0, -3.0, 0.0], [3.0, -3.0, 0.0], [-3.0, 3.0, 0.0]])
    # base 0 goes east along y=0 to x=1.0, then north to y=1.0 (turning in place at the corner)
    for x in np.arange(0.0, 1.51, 0.5):
        k.append(np.vstack([[x, 0.0, 0.0], base_far]))
    for y in np.arange(0.5, 1.51, 0.5):
        k.append(np.vstack([[1.5, y, math.pi / 2], base_far]))
    return checker, turn_then_drive(np.array(k))


def test_smoothing_repairs_a_corner_cut():
    checker, raw = _corner_case()
    assert (checker.base_violations(raw.samples) == 0).all()          # the raw L is free
    spline_only, _, _ = _assemble(raw, np.ones(raw.keyframe_index.size - 1, bool))
    # brute force: the unrepaired spline cuts into the inflated post
    c, R = np.array([1.34, 0.16]), 0.1 + 0.05
    d = np.hypot(*(spline_only[:, 0, :2] - c).T)
    assert d.min() < R - 1e-3
    sp = smooth_path(raw, checker)
    assert sp.repairs >= 1
    d = np.hypot(*(sp.bases[:, 0, :2] - c).T)
    assert d.min() >= R - 1e-9
    # the rest of the curve stayed smoothed, and it is still differential drive
    assert sp.smoothed_spans.any()
    assert heading_errors(sp.bases)[0].max() <= 10.0
    assert np.allclose(sp.bases[-1, 0, :2], [1.5, 1.5])


# ------------------------------------------------------------------------------- platform path
def test_platform_always_arrives():
    scene = load_scene(SCENES / "open_floor.toml")
    checker = CollisionChecker.from_scene(scene)
    rng = np.random.default_rng(7)
    for _ in range(5):
        p0 = np.array([rng.uniform(1, 2), rng.uniform(1, 2), 0.8])
        p1 = p0 + np.array([rng.uniform(0.2, 1.0), rng.uniform(-0.5, 0.5), rng.uniform(-0.1, 0.1)])
        n = int(math.ceil(np.linalg.norm(p1 - p0) / 0.016)) + 1 + int(rng.integers(0, 40))
        ring = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * 0.9
        bases = np.zeros((n, 4, 3))
        bases[:, :, :2] = (p0[:2] + ring)[None]
        res = platform_path(bases, p0, p1, checker, PlatformParams(step=0.016, slack=1.0))
        assert np.array_equal(res.platform[0], p0)
        assert np.array_equal(res.platform[-1], p1)
        assert np.linalg.norm(np.diff(res.platform, axis=0), axis=1).max() <= 0.016 + 1e-12


def test_coordination_finds_the_feasible_timing():
    """Bases that are good for p1 only late: the DP waits with the platform where needed."""
    scene = load_scene(SCENES / "open_floor.toml")
    checker = CollisionChecker.from_scene(scene)
    p0, p1 = np.array([2.0, 2.0, 0.8]), np.array([3.0, 2.0, 0.8])
    ring = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * 0.8
    a, b = p0[:2] + ring, p1[:2] + ring
    S = 60
    f = np.linspace(0, 1, S)[:, None, None]
    bases = np.zeros((S, 4, 3))
    bases[:, :, :2] = a + f * (b - a)
    curve = straight_curve(p0, p1, 0.016)
    res = coordinate(bases, curve, checker)
    assert res is not None
    mu = capacity_margin(res.bases, res.platform)
    assert np.allclose(mu, res.mu) and mu.min() > 0
    assert np.array_equal(res.platform[-1], p1) and np.array_equal(res.bases[-1], bases[-1])
    # independent oracle on a small instance: the widest value is the largest threshold for which
    # the goal cell is reachable (breadth-first search) through cells above it
    rng = np.random.default_rng(1)
    small_b = bases[::12].copy()
    small_b[:, :, :2] += rng.normal(0, 0.3, small_b[:, :, :2].shape)
    small_c = curve[::15]
    grid = capacity_margin(small_b[:, None], small_c[None, :])
    S, L = grid.shape

    def reachable(tau):
        if grid[0, 0] < tau:
            return False
        seen, todo = {(0, 0)}, [(0, 0)]
        while todo:
            s0, l0 = todo.pop()
            for ds, dl in ((1, -1), (1, 0), (1, 1), (0, -1), (0, 1)):
                s1, l1 = s0 + ds, l0 + dl
                if 0 <= s1 < S and 0 <= l1 < L and (s1, l1) not in seen and grid[s1, l1] >= tau:
                    seen.add((s1, l1))
                    todo.append((s1, l1))
        return (S - 1, L - 1) in seen
    oracle = max(t for t in np.unique(grid) if reachable(t))
    co = coordinate(small_b, small_c, checker)
    assert co is not None
    assert co.mu.min() == pytest.approx(oracle, abs=1e-12)
    # the coordination is a valid motion: bases advance one sample at most, the platform one point
    assert np.array_equal(co.bases[0], small_b[0]) and np.array_equal(co.bases[-1], small_b[-1])


# ------------------------------------------------------------------------------- gate
def test_open_floor_plan_passes_the_gate(open_plan):
    scene, plan = open_plan
    checker = CollisionChecker.from_scene(scene)
    rep = validate_samples(plan["samples"], scene.waypoint_array, checker)
    assert rep.ok, rep.first()
    s = plan["samples"]
    # every way-point passed exactly, in order
    for i in range(1, len(scene.waypoints)):
        last = np.flatnonzero(np.asarray(s["segment"]) == i - 1)[-1]
        assert np.array_equal(np.asarray(s["platform"])[last], scene.waypoint_array[i])


def _corrupt(plan, fn):
    p = copy.deepcopy(plan)
    s = p["samples"]
    for k in ("bases", "platform", "mu", "segment", "t"):
        s[k] = np.array(s[k], copy=True)
    fn(s)
    return s


def test_gate_rejects_a_sample_in_an_obstacle(open_plan):
    scene, plan = open_plan
    toml_obst = parse_scene((SCENES / "open_floor.toml").read_text(encoding="utf-8") + """
[[obstacles]]
name = "dropped-in"
center = [0.0, 0.0]
radius = 0.3
height = 2.0
""")
    s = _corrupt(plan, lambda s: None)
    # move base 1 at a middle sample onto the new obstacle's footprint
    k = s["t"].size // 2
    s["bases"][k, 0, :2] = [0.05, 0.05]
    rep = validate_samples(s, scene.waypoint_array, CollisionChecker.from_scene(toml_obst))
    assert not rep.ok and "collision" in rep.counts


def test_gate_rejects_negative_mu_sample(open_plan):
    scene, plan = open_plan

    def lift(s):
        k = s["t"].size // 3
        s["platform"][k, 2] = 1.19                        # near the exit height: µ < 0
        s["mu"][k] = capacity_margin(s["bases"][k], s["platform"][k])
    s = _corrupt(plan, lift)
    rep = validate_samples(s, scene.waypoint_array, CollisionChecker.from_scene(scene))
    assert not rep.ok and rep.counts.get("mu", 0) >= 1


def test_gate_rejects_skipped_waypoint(open_plan):
    scene, plan = open_plan
    s = plan["samples"]
    seg = np.asarray(s["segment"])
    keep = seg == 0
    cut = {k: np.asarray(v)[keep] for k, v in s.items()}
    cut["segment"] = np.where(cut["segment"] == 0, 0, cut["segment"])
    rep = validate_samples(cut, scene.waypoint_array, CollisionChecker.from_scene(scene))
    assert not rep.ok and any(v.rule in ("waypoint", "order") for v in rep.violations)


def test_gate_rejects_sideways_motion(open_plan):
    scene, plan = open_plan

    def slide(s):
        k = 5
        s["bases"][k:, 2, 2] += math.pi / 2               # heading turned, positions as before
    s = _corrupt(plan, slide)
    rep = validate_samples(s, scene.waypoint_array, CollisionChecker.from_scene(scene))
    moved = np.hypot(*np.diff(np.asarray(plan["samples"]["bases"])[:, 2, :2], axis=0).T) > 0
    if moved.any():
        assert "heading" in rep.counts


# ------------------------------------------------------------------------------- plan files, CLI
def test_plan_file_round_trip_and_atomic(tmp_path, open_plan, monkeypatch):
    _, plan = open_plan
    out = tmp_path / "p.json"
    write_plan(out, plan)
    back = read_plan(out)
    assert back["format"] == "mcdpr-plan/1"
    assert np.allclose(np.asarray(back["samples"]["bases"]), np.asarray(plan["samples"]["bases"]))
    import os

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


def test_cli_plan_and_verify(tmp_path, capsys):
    out = tmp_path / "fig4.json"
    assert main(["plan", str(SCENES / "paper_fig4.toml"), "--plan-out", str(out), "--quiet"]) == 0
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
    assert [v for _, v in vals] == pytest.approx(plan["samples"]["mu"], abs=0)
    assert len(vals) == len(plan["samples"]["mu"])


def test_parked_bases_do_not_drift(open_plan):
    """A base that does not move keeps its position exactly (no 1e-15 m spline drift that a strict
    verifier would read as a sideways motion); every real step is far above rounding."""
    _, plan = open_plan
    b = np.asarray(plan["samples"]["bases"])
    d = np.hypot(*np.moveaxis(np.diff(b[:, :, :2], axis=0), -1, 0))
    assert ((d > 0) & (d < 1e-9)).sum() == 0
    assert (d == 0).any()


def test_holding_parked_bases_keeps_a_slow_start_along_the_heading():
    # sampling planner, paper_fig4 seed 6: a base started a real motion with steps of 6e-10 m
    # growing to 2e-9 m; freezing each sub-nanometre step made one 1e-8 m jump 51° off its heading
    from mcdpr_ompl.pipeline import _hold_still
    from mcdpr_ompl.motion import heading_errors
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


# ------------------------------------------------------------------ relay fallback (warehouse posts)
# Bases found by the greedy planner at way-point 5 of warehouse_posts: two of them north of the
# shelving row, their cables threaded between post-a5 and post-a6. Following the platform west
# would sweep those cables through post-a5; the relay must take the bases through the gap first.
WAREHOUSE_WP5 = np.array([[7.45, 2.11, 2.57], [6.31, 3.37, 1.89], [8.15, 2.76, -2.87], [7.53, 1.07, 1.61]])


def _cable_hits_brute(bases, platform, scene, n=400):
    """Brute force: points along each cable against every obstacle cylinder -> bool (T, 4)."""
    h = scene.robot.exit_height
    f = np.linspace(0.0, 1.0, n)[None, None, :, None]
    a = np.concatenate([bases[:, :, :2], np.full(bases.shape[:2] + (1,), h)], axis=-1)   # (T, 4, 3)
    pts = a[:, :, None, :] + f * (platform[:, None, None, :] - a[:, :, None, :])        # (T, 4, n, 3)
    hit = np.zeros(bases.shape[:2], bool)
    for o in scene.obstacles:
        inside = (np.hypot(pts[..., 0] - o.center[0], pts[..., 1] - o.center[1]) < o.radius - 1e-9) & (pts[..., 2] <= o.height)
        hit |= inside.any(axis=-1)
    return hit


def test_segment_placement_holds_the_whole_line_and_prefers_nearby_bases():
    from test_statics import oracle_lp_margin
    from mcdpr_ompl.placement import segment_placement
    scene = load_scene(SCENES / "warehouse_posts.toml")
    checker = CollisionChecker.from_scene(scene)
    p0, p1 = scene.waypoint_array[5], scene.waypoint_array[5] + np.array([-0.5, -0.05, -0.02])
    best, mu_best = segment_placement(checker, p0, p1, np.random.default_rng(3))
    near, mu_near = segment_placement(checker, p0, p1, np.random.default_rng(3), near=WAREHOUSE_WP5)
    line = p0 + np.linspace(0.0, 1.0, 6)[:, None] * (p1 - p0)       # the 0.1 m points the search checks
    for g, m in ((best, mu_best), (near, mu_near)):
        assert m > 0
        bb = np.broadcast_to(g, (line.shape[0], 4, 3))
        assert (oracle_lp_margin(bb, line, scene.robot) > 0).all()
        assert not _cable_hits_brute(bb, line, scene).any()
        assert (checker.base_violations(bb) == 0).all()
    assert mu_near >= 0.5 * mu_best - 1e-12

    def moved(g):     # bases matched to slots in the best order
        import itertools
        return min(sum(np.hypot(*(g[p[j], :2] - WAREHOUSE_WP5[j, :2])) for j in range(4))
                   for p in itertools.permutations(range(4)))
    assert moved(near) <= moved(best) + 1e-12


def test_held_approach_threads_the_bases_through_the_gap_holding_the_platform():
    from test_statics import oracle_lp_margin
    from mcdpr_ompl.greedy import approach_search
    from mcdpr_ompl.placement import segment_placement
    scene = load_scene(SCENES / "warehouse_posts.toml")
    checker = CollisionChecker.from_scene(scene)
    p0 = scene.waypoint_array[5]
    assert checker.violations(WAREHOUSE_WP5, p0) == 0 and capacity_margin(WAREHOUSE_WP5, p0, scene.robot) > 0
    goal, _ = segment_placement(checker, p0, p0 + np.array([-1.0, -0.1, 0.0]), np.random.default_rng(1),
                                near=WAREHOUSE_WP5)
    assert goal is not None and (goal[:, 1] < 2.4).sum() >= 3    # slots in the south aisle (2 bases start there)
    res = approach_search(WAREHOUSE_WP5, goal, p0, checker, GreedyParams(), anchor=p0, hold=True)
    raw = turn_then_drive(res.keyframes)
    plat = np.broadcast_to(p0, (raw.samples.shape[0], 3))
    assert (oracle_lp_margin(raw.samples, plat, scene.robot) > 0).all()
    assert not _cable_hits_brute(raw.samples, plat, scene).any()
    end = res.keyframes[-1]
    # the bases went all the way (as close as the 5 cm grid floor allows), the north ones through the gap
    d = np.hypot(end[:, None, 0] - goal[None, :, 0], end[:, None, 1] - goal[None, :, 1]).min(axis=1)
    assert d.max() <= 0.1
    assert (end[:, 1] < 2.4).sum() >= 3


def test_greedy_plans_warehouse_posts_with_the_relay(tmp_path):
    scene = load_scene(SCENES / "warehouse_posts.toml")
    plan = plan_scene(scene, PlanOptions(seed=0, timings=False))
    rep = validate_samples(plan["samples"], scene.waypoint_array, CollisionChecker.from_scene(scene))
    assert rep.ok, rep.summary()
    s = plan["samples"]
    assert not _cable_hits_brute(s["bases"], s["platform"], scene).any()
    relayed = [seg for seg in plan["segments"] if seg.get("relay_pieces")]
    assert relayed and relayed[0]["from"] == 5
    # in the relay the platform only moves while the bases stand still
    a, b = relayed[0]["sample_start"], relayed[0]["sample_stop"]
    moving_p = np.linalg.norm(np.diff(s["platform"][a:b], axis=0), axis=1) > 0
    moving_b = np.abs(np.diff(s["bases"][a:b], axis=0)).max(axis=(1, 2)) > 0
    assert moving_p.any() and not (moving_p & moving_b).any()


# ------------------------------------------------------------------ placements: slot matching, aimed headings
def test_match_slots_finds_the_least_displacement_order():
    import itertools
    from mcdpr_ompl.placement import match_slots
    rng = np.random.default_rng(11)
    bases = rng.uniform(0, 5, (4, 3))
    cand = rng.uniform(0, 5, (30, 4, 3))
    got, moved = match_slots(cand, bases)
    for c, g, m in zip(cand, got, moved):
        costs = {}
        for order in itertools.permutations(range(4)):
            costs[order] = sum(math.dist(c[order[j], :2], bases[j, :2]) for j in range(4))
        assert m == pytest.approx(min(costs.values()), abs=1e-12)
        # the same four slots, reordered
        assert sorted(map(tuple, g.tolist())) == sorted(map(tuple, c.tolist()))
        assert sum(math.dist(g[j, :2], bases[j, :2]) for j in range(4)) == pytest.approx(m, abs=1e-12)


def test_aimed_headings_point_a_wheel_contact_at_the_platform():
    from mcdpr_ompl.placement import aim_headings, random_placements
    robot = load_scene(SCENES / "custom_robot.toml").robot
    rng = np.random.default_rng(5)
    p = np.array([3.0, 2.0, 1.2])
    cand = random_placements(rng, p, 50)
    aimed = aim_headings(cand, p, robot, rng, jitter=0.0)
    assert np.array_equal(aimed[..., :2], cand[..., :2])
    contacts = np.array(robot.wheel_contacts)
    for pose in aimed.reshape(-1, 3):
        c, s = math.cos(pose[2]), math.sin(pose[2])
        world = contacts @ np.array([[c, s], [-s, c]])          # rotate each contact by the heading
        to_p = math.atan2(p[1] - pose[1], p[0] - pose[0])
        ang = np.arctan2(world[:, 1], world[:, 0])
        assert np.abs((ang - to_p + math.pi) % (2 * math.pi) - math.pi).min() < 1e-9


def test_aimed_headings_find_more_valid_placements_for_a_high_platform():
    # custom robot (rectangular footprint, heavy bases), platform 0.25 m under the cable exits
    from mcdpr_ompl.placement import valid_placements
    scene = load_scene(SCENES / "custom_robot.toml")
    checker = CollisionChecker.from_scene(scene)
    p = scene.waypoint_array[2]
    plain, _ = valid_placements(checker, p, np.random.default_rng(0), n=6000)
    aimed, mu = valid_placements(checker, p, np.random.default_rng(0), n=6000, aim=True)
    assert aimed.shape[0] >= 3 * max(plain.shape[0], 1)
    assert (mu > 0).all() and (checker.violations(aimed, np.broadcast_to(p, (aimed.shape[0], 3))) == 0).all()


# ------------------------------------------------------------------ in-place turns inserted by the smoothing stage
def test_inserted_turns_drive_along_the_chord_when_it_is_off_the_new_heading():
    from mcdpr_ompl.smoothing import insert_turns
    from mcdpr_ompl.motion import heading_errors
    a = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 2.0, 0.0], [0.0, 2.0, 0.0]])
    b = a.copy()
    b[0, :2] += [0.03, 0.03]          # base 0 drives at 45° but ends with heading 120°
    b[0, 2] = math.radians(120)
    b[1, :2] += [0.04, 0.0]           # base 1 drives straight ahead
    bases = np.stack([a, b])
    plat = np.array([[1.0, 1.0, 0.8], [1.01, 1.0, 0.8]])
    out, op, origin = insert_turns(bases, plat)
    assert np.array_equal(out[0], a) and np.allclose(out[-1], b, rtol=0, atol=1e-12)
    assert heading_errors(out)[0].max() <= 1e-6
    # exactly one sample translates, and the platform moves only there
    moving = np.abs(np.diff(out[:, :, :2], axis=0)).max(axis=(1, 2)) > 0
    assert moving.sum() == 1
    assert (np.linalg.norm(np.diff(op, axis=0), axis=1) > 0).tolist() == moving.tolist()
    assert np.abs(np.degrees(np.diff(np.unwrap(out[:, 0, 2])))).max() <= 10 + 1e-9
    assert origin[0] == 0 and origin[-1] == 1


# ------------------------------------------------------------------ sampling-planner adapter (no OMPL search)
def test_bad_ompl_options_from_the_scene_exit_2(tmp_path, capsys):
    text = (SCENES / "open_floor.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.split("[[waypoints]]", 1)[0] + '[planner.ompl]\nsub_length = "abc"\n\n[[waypoints]]'
                   + text.split("[[waypoints]]", 1)[1])
    assert main(["plan", str(bad), "--planner", "ompl", "--plan-out", str(tmp_path / "p.json")]) == 2
    err = capsys.readouterr().err
    assert "planner.ompl.sub_length" in err and "Traceback" not in err
    assert not (tmp_path / "p.json").exists()


@pytest.mark.parametrize("key, value", [("splits", -1), ("attempts", 0), ("time_limit", "soon"),
                                        ("region_margin", float("nan")), ("simplify", 1), ("improve_rounds", 1.5)])
def test_ompl_option_types_are_checked(key, value):
    from mcdpr_ompl.errors import InputError
    scene = load_scene(SCENES / "open_floor.toml")
    with pytest.raises(InputError, match=f"planner.ompl.{key}"):
        plan_scene(scene, PlanOptions(planner="ompl", ompl={key: value}))


def _fake_sampling_planner(monkeypatch, max_length):
    """Replace the OMPL search by a stand-in: it fails on sub-problems longer than ``max_length``
    and otherwise moves the platform straight with the bases parked; returns the call log."""
    from mcdpr_ompl import sampling
    calls = []

    def fake(problem, **kw):
        a, b = np.asarray(problem.start_platform), np.asarray(problem.goal_platform)
        d = float(np.linalg.norm(b - a))
        calls.append((a.copy(), b.copy(), kw["seed"]))
        if d > max_length + 1e-12:
            raise PlanningFailed("stand-in: too far", segment=0, reason="too far")
        n = max(2, int(math.ceil(d / 0.01)) + 1)
        plat = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        plat[-1] = b
        return sampling.SegmentResult(np.repeat(problem.start_bases[None], n, axis=0), plat, {"iterations": 1})

    monkeypatch.setattr(sampling, "plan_segment", fake)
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


def test_failing_sub_problems_are_halved_up_to_splits_times(tmp_path, monkeypatch):
    # a square of bases holds the platform along the whole 0.4 m line without moving (µ >= 5.5 N)
    start = [[2.4, 2.4, 0.785], [3.6, 2.4, 2.356], [3.6, 3.6, -2.356], [2.4, 3.6, -0.785]]
    p0, p1 = np.array([2.8, 3.0, 0.8]), np.array([3.2, 3.0, 0.8])
    scene = _two_waypoint_scene(tmp_path, p0, p1, start)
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
    assert validate_samples(plan["samples"], scene.waypoint_array, CollisionChecker.from_scene(scene)).ok
    # with one halving allowed the 0.2 m pieces stay too long: a clean failure of the segment
    calls.clear()
    with pytest.raises(PlanningFailed, match="segment 0"):
        plan_scene(scene, PlanOptions(planner="ompl", ompl={"sub_length": 0.5, "splits": 1, "attempts": 1}))
    assert min(round(float(np.linalg.norm(b - a)), 6) for a, b, _ in calls) == 0.2


def test_goal_placements_are_offered_easiest_to_reach_first(tmp_path, monkeypatch):
    from mcdpr_ompl import sampling
    start = [[2.4, 2.4, 0.785], [3.6, 2.4, 2.356], [3.6, 3.6, -2.356], [2.4, 3.6, -0.785]]
    scene = _two_waypoint_scene(tmp_path, [2.8, 3.0, 0.8], [3.2, 3.0, 0.8], start)
    seen = {}

    def fake(problem, **kw):
        seen["goals"] = problem.goal_bases_sampler(np.random.default_rng(0), 20)
        seen["start"] = np.asarray(problem.start_bases)
        seen["q"] = np.asarray(problem.goal_platform)
        raise PlanningFailed("stand-in", segment=0, reason="stand-in")

    monkeypatch.setattr(sampling, "plan_segment", fake)
    with pytest.raises(PlanningFailed):
        plan_scene(scene, PlanOptions(planner="ompl", ompl={"splits": 0, "attempts": 1}))
    g, b = seen["goals"], seen["start"]
    assert g.shape[0] == 20
    checker = CollisionChecker.from_scene(scene)
    q = seen["q"]
    moved = np.hypot(g[..., 0] - b[None, :, 0], g[..., 1] - b[None, :, 1]).sum(axis=1)
    # misses of the straight move (8 interior states, platform moving from the start along)
    p0 = scene.waypoint_array[0]
    from mcdpr_ompl.pipeline import GOAL_MU_WORTH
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


@pytest.mark.parametrize("kw", [{"mu_min": float("nan")}, {"seed": -1}, {"seed": 2**31}, {"seed": True}, {"seed": 1.5}])
def test_plan_options_are_checked(kw):
    from mcdpr_ompl.errors import InputError
    with pytest.raises(InputError):
        plan_scene(load_scene(SCENES / "open_floor.toml"), PlanOptions(**kw))


def test_platform_that_arrives_early_stays_on_the_way_point_when_it_can():
    from mcdpr_ompl.platform_path import _settle
    scene = load_scene(SCENES / "open_floor.toml")
    checker = CollisionChecker.from_scene(scene)
    T = 40
    square = np.array([[2.4, 2.4, 0.785], [3.6, 2.4, 2.356], [3.6, 3.6, -2.356], [2.4, 3.6, -0.785]])
    bases = np.broadcast_to(square, (T, 4, 3)).copy()
    p0, p1 = np.array([2.9, 3.0, 0.8]), np.array([3.1, 3.0, 0.8])
    plat = np.empty((T, 3))
    plat[:11] = p0 + np.linspace(0, 1, 11)[:, None] * (p1 - p0)      # arrives at sample 10 ...
    plat[11:] = p1 + np.array([0.0, 0.05, 0.0]) * np.sin(np.linspace(0, np.pi, T - 11))[:, None]   # ... leaves, returns
    plat[-1] = p1
    mu = capacity_margin(bases, plat, scene.robot)
    held, mu_h = _settle(bases, plat, mu, p1, checker)
    assert np.array_equal(held[:11], plat[:11]) and (held[10:] == p1).all()
    assert np.array_equal(mu_h, capacity_margin(bases, held, scene.robot))
    # holding would be worse than leaving (µ <= 0 there, while the path as planned keeps more): unchanged
    far = bases.copy()
    far[20:, 0, :2] = [4.2, 2.6]           # every base east of the platform: it cannot be held
    far[20:, 3, :2] = [4.2, 3.4]
    mu_far = np.where(np.arange(T) >= 10, 50.0, capacity_margin(far, plat, scene.robot))
    assert capacity_margin(far[20:], np.broadcast_to(p1, (T - 20, 3)), scene.robot).min() <= 0
    kept, _ = _settle(far, plat, mu_far, p1, checker)
    assert np.array_equal(kept, plat)
