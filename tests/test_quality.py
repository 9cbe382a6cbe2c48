"""Quality figures of a plan (mcdpr_ompl.quality), against hand-made paths and brute-force geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcdpr_ompl import Robot, load_scene, read_plan
from mcdpr_ompl.cli import main
from mcdpr_ompl.motion import _drive_reversals_numpy
from mcdpr_ompl.quality import clearances, drive_reversals
from mcdpr_ompl.scenes import path


def _line(poses):
    """One base moving through ``poses`` (x, y, yaw); the other three parked far away."""
    b = np.zeros((len(poses), 4, 3))
    b[:, 0] = poses
    b[:, 1:, 0] = np.array([10.0, 20.0, 30.0])
    return b


def test_reversals_count_sign_changes_of_the_forward_motion_and_skip_turns_in_place():
    yaw = 0.3
    d = np.array([math.cos(yaw), math.sin(yaw)]) * 0.01
    poses, p = [], np.zeros(2)
    steps = [1, 1, 1, 0, -1, -1, 0, 1, 1e-8]          # forward, turn in place, backward, turn, forward, jitter
    for k, s in enumerate(steps):
        poses.append((p[0], p[1], yaw + (0.2 if s == 0 else 0.0) * k))
        p = p + s * d
    poses.append((p[0], p[1], yaw))
    assert drive_reversals(_line(np.array(poses))).tolist() == [2, 0, 0, 0]


def test_reversals_agree_with_a_step_by_step_count_on_random_paths():
    """Against a plain loop over bases and steps (its own projection on the step's mean heading):
    paths of 1 to 40 samples and 1 to 4 bases, with pauses, turns in place and reversals; the
    compiled count (the default) and the numpy one both."""
    rng = np.random.default_rng(7)

    def by_hand(bases, tol=1e-6):
        counts = []
        for j in range(bases.shape[1]):
            last, n = 0, 0
            for t in range(bases.shape[0] - 1):
                (x0, y0, a0), (x1, y1, a1) = bases[t, j], bases[t + 1, j]
                dx, dy = x1 - x0, y1 - y0
                if math.hypot(dx, dy) <= tol:
                    continue
                turn = math.atan2(math.sin(a1 - a0), math.cos(a1 - a0))
                f = float(dx * math.cos(a0 + 0.5 * turn) + dy * math.sin(a0 + 0.5 * turn))
                sign = (f > 0) - (f < 0)
                if sign == 0:
                    continue
                n += int(last != 0 and sign != last)
                last = sign
            counts.append(n)
        return counts

    for _ in range(300):
        T, n = int(rng.integers(1, 41)), int(rng.integers(1, 5))
        heading = np.cumsum(rng.normal(0, 0.4, (T, n)), axis=0)
        step = rng.choice([-0.02, 0.0, 0.0, 1e-8, 0.03], size=(T, n))
        xy = np.cumsum(step[..., None] * np.stack([np.cos(heading), np.sin(heading)], axis=-1), axis=0)
        bases = np.concatenate([xy, heading[..., None]], axis=-1)
        got = drive_reversals(bases)
        assert got.shape == (n,) and got.tolist() == by_hand(bases)
        assert _drive_reversals_numpy(bases).tolist() == got.tolist()      # the compiled loop and numpy


def test_reversals_are_counted_by_the_compiled_loop():
    from mcdpr_ompl import _kernels
    assert _kernels.drive_reversals() is not None, "numba is a dependency: the compiled loop must be used"


def test_clearances_match_distances_worked_out_by_hand():
    robot = Robot()
    r = robot.base_radius
    bases = np.array([[[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 3.0, 0.0], [0.0, 3.0, 0.0]]])
    platform = np.array([[1.5, 1.5, 0.8]])
    centers = np.array([[1.5, -1.0]])          # 1 m south of the line between bases 0 and 1
    radii, heights = np.array([0.2]), np.array([0.5])
    base_obs, base_base, cable_obs = clearances(bases, platform, centers, radii, heights, robot)
    assert base_obs == pytest.approx(math.hypot(1.5, 1.0) - 0.2 - r)
    assert base_base == pytest.approx(3.0 - 2 * r)
    # brute force: the cables from (x_j, y_j, H) to the platform, densely sampled, against the cylinder
    t = np.linspace(0, 1, 20001)[:, None]
    best = math.inf
    for j in range(4):
        a = np.array([*bases[0, j, :2], robot.exit_height])
        q = a + t * (platform[0] - a)
        dr = np.hypot(q[:, 0] - 1.5, q[:, 1] + 1.0) - 0.2
        dz = np.maximum(q[:, 2] - 0.5, -q[:, 2])
        gap = np.where((dr > 0) & (dz > 0), np.hypot(dr, dz), np.maximum(dr, dz))
        best = min(best, float(gap.min()))
    assert cable_obs == pytest.approx(best, abs=2e-3)


def test_the_wall_clearance_is_the_nearest_footprint_to_the_floors_edge():
    from mcdpr_ompl.quality import wall_clearance
    robot = Robot()
    r = robot.base_radius
    bases = np.array([[[1.0, 1.0, 0.0], [5.0, 1.0, 0.0], [5.0, 4.0, 0.0], [1.0, 4.0, 0.0]],
                      [[1.0, 1.0, 0.0], [5.0, 1.0, 0.0], [5.0, 4.0, 0.0], [1.0, 4.0 + 0.5, 0.0]]])
    # the floor [0, 6] x [0, 5]: 1 m from every edge at first, then base 3 0.5 m from the north wall
    assert wall_clearance(bases, (0.0, 0.0, 6.0, 5.0), robot) == pytest.approx(0.5 - r)
    assert wall_clearance(bases[:1], (0.0, 0.0, 6.0, 5.0), robot) == pytest.approx(1.0 - r)
    assert wall_clearance(bases[:1], (0.9, 0.0, 6.0, 5.0), robot) == pytest.approx(0.1 - r)     # west
    assert wall_clearance(bases[:1], (0.0, 0.0, 5.2, 5.0), robot) == pytest.approx(0.2 - r)     # east
    assert wall_clearance(bases[:1], (0.0, 1.05, 6.0, 5.0), robot) == pytest.approx(-0.05 - r)  # outside


def test_the_bound_of_a_payload_scene_counts_the_payload_where_a_loaded_segment_touches():
    # pick_and_carry: the pick way-point holds less with the payload than empty, so the bound is set there
    from dataclasses import replace
    from mcdpr_ompl.placement import waypoint_margins
    from mcdpr_ompl.quality import mu_bound
    scene = load_scene(path("pick_and_carry"))
    robots = scene.segment_robots()
    empty = waypoint_margins(scene)
    need = empty.copy()
    for k in range(len(scene.waypoints)):
        for i in (k - 1, k):
            if 0 <= i < len(robots) and robots[i] != scene.robot:
                need[k] = min(need[k], waypoint_margins(replace(scene, robot=robots[i]))[k])
    assert need.min() < empty.min() - 0.1                   # the case this is about
    assert mu_bound(scene) == pytest.approx(float(need.min()), abs=1e-12)


def test_mcdpr_plan_stores_and_prints_the_quality_figures(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["plan", str(path("open_floor")), "--plan-out", str(out), "--no-timings"]) == 0
    text = capsys.readouterr().out
    assert "quality: µ min" in text and "of the bound" in text and "task duration" in text
    plan = read_plan(out)
    q = plan.stats.extra["quality"]
    s = plan.samples
    wps = load_scene(path("open_floor")).waypoint_array
    straight = sum(np.linalg.norm(wps[k + 1] - wps[k]) for k in range(len(wps) - 1))
    assert q["platform_detour"] == pytest.approx(np.linalg.norm(np.diff(s.platform, axis=0), axis=1).sum() / straight)
    assert q["mu_min"] == pytest.approx(float(s.mu.min())) and q["mu_bound"] == pytest.approx(plan.stats.mu_bound)
    assert q["mu_p5"] == pytest.approx(float(np.percentile(s.mu, 5)))
    assert q["task_duration"] > plan.stats.platform_path_length / plan.robot.platform_speed_max
    assert main(["plan", str(path("open_floor")), "--plan-out", str(out), "--no-quality", "--quiet"]) == 0
    assert "quality" not in read_plan(out).stats.extra


def test_the_figure_title_carries_the_stored_quality_figures(tmp_path, monkeypatch):
    out = tmp_path / "p.json"
    assert main(["plan", str(path("open_floor")), "--plan-out", str(out), "--quiet", "--no-timings"]) == 0
    from matplotlib.figure import Figure
    titles = []
    orig = Figure.suptitle

    def spy(self, t, *a, **k):
        titles.append(t)
        return orig(self, t, *a, **k)
    monkeypatch.setattr(Figure, "suptitle", spy)
    assert main(["plot", str(out), "-o", str(tmp_path / "f.png")]) == 0
    q = read_plan(out).stats.extra["quality"]
    assert f"{q['drive_reversals']} drive reversals" in titles[-1] and "of the bound" in titles[-1]
