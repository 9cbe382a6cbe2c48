"""Trajectories that hold while moving: the dynamic capacity margin along exported trajectories.

Every shipped scene is planned (greedy, first solution: any valid plan will do), exported with the
default dynamic floor, and the exported CSV is re-read: the platform's accelerations are recomputed
here by finite differences of the exported positions and times (not taken from the exporter's
arrays), the dynamic µ at them with :func:`capacity_margin_dynamic` (checked against qhull in
``tests/test_statics.py``), and every row must keep it above the floor.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from mcdpr_ompl import PlanOptions, load_scene, parse_scene, plan_scene
from mcdpr_ompl.cli import main
from mcdpr_ompl.errors import InputError
from mcdpr_ompl import trajectory
from mcdpr_ompl.scenes import names, path
from mcdpr_ompl.statics import capacity_margin, capacity_margin_dynamic
from mcdpr_ompl.trajectory import DYNAMIC_FLOOR_SHARE, check_trajectory, time_parameterise, write_trajectory

SHIPPED = names()          # every shipped scene, pick_and_carry (a payload) among them


@pytest.fixture(scope="module")
def plans():
    out = {}
    for name in SHIPPED:
        sc = load_scene(path(name))
        out[name] = plan_scene(sc, PlanOptions.from_scene(sc, planner="greedy", margin={"enabled": False},
                                                          optimise={"enabled": False}, clearance=0.0))
    return out


def _read(p: Path):
    with open(p, newline="") as fh:
        rows = list(csv.reader(fh))
    data = np.array([[float(v) for v in r] for r in rows[1:]])
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def _fd_accelerations(t, p):
    """Finite differences of positions and times, at rest before the first and after the last row."""
    n = len(t)
    acc = np.zeros((n, 3))
    for i in range(n):
        v_in = (p[i] - p[i - 1]) / (t[i] - t[i - 1]) if i > 0 else np.zeros(3)
        v_out = (p[i + 1] - p[i]) / (t[i + 1] - t[i]) if i < n - 1 else np.zeros(3)
        h_in = t[i] - t[i - 1] if i > 0 else 0.0
        h_out = t[i + 1] - t[i] if i < n - 1 else 0.0
        acc[i] = (v_out - v_in) / (0.5 * (h_in + h_out))
    return acc


@pytest.mark.parametrize("name", SHIPPED)
def test_exported_trajectories_keep_the_dynamic_margin_above_the_floor(plans, name, tmp_path):
    plan = plans[name]
    out = tmp_path / "traj.csv"
    traj = write_trajectory(plan, out)
    floor = DYNAMIC_FLOOR_SHARE * float(np.min(plan.samples.mu))
    if not load_scene(path(name)).has_payload:       # with a payload, the floor also counts the pick/place rows
        assert traj.mu_dyn_min == pytest.approx(floor, rel=1e-9)   # holding both masses
    _check_rows(plan, out, traj.mu_dyn_min)


def test_a_pick_on_the_way_is_held_with_both_masses(tmp_path):
    # pick_and_carry picks at its first way-point, so its one change of mass on the way is the place,
    # where the heavier mass is the segment's own: a pick after a first leg makes the row at rest
    # arrive light and leave loaded (an exporter that kept only the arriving mass there fails this)
    text = path("pick_and_carry").read_text()
    first = text.index("[[waypoints]]")
    sc = parse_scene(text[:first] + '[[waypoints]]\nposition = [3.0, 1.5, 0.9]\ntask = "via"\n\n' + text[first:])
    plan = plan_scene(sc, PlanOptions.from_scene(sc, planner="greedy", margin={"enabled": False},
                                                 optimise={"enabled": False}, clearance=0.0))
    out = tmp_path / "traj.csv"
    traj = write_trajectory(plan, out)
    mass = _read(out)["platform_mass_kg"]
    assert mass[0] < mass.max()                             # it sets off empty and picks on the way
    _check_rows(plan, out, traj.mu_dyn_min)


@pytest.mark.parametrize("name", ["paper_fig4", "open_floor"])
def test_a_floor_a_millinewton_below_the_margin_still_moves(plans, name, tmp_path):
    # the default floor is a share of the plan's smallest µ, so a plan that grazes µ = 0 leaves its
    # bottleneck rows a tiny slack: the bases' acceleration budgets must go low enough to keep it
    # (a budget of 2^-11 of the limit was the smallest once, and these plans stopped the export)
    plan = plans[name]
    mu_min = float(np.min(plan.samples.mu))
    out = tmp_path / "traj.csv"
    traj = write_trajectory(plan, out, mu_dyn_min=mu_min - 1e-3)
    _check_rows(plan, out, mu_min - 1e-3)
    assert traj.duration > time_parameterise(plan, plan.robot).duration      # holding the slack costs time


def _check_rows(plan, out: Path, floor: float) -> None:
    """The exported trajectory ``out`` of ``plan``, re-read: its dynamic µ, from finite differences of the
    exported rows, stays above ``floor`` and its accelerations within the limits."""
    c = _read(out)
    t = c["t_s"]
    p = np.column_stack([c["platform_x_m"], c["platform_y_m"], c["platform_z_m"]])
    b = np.stack([np.column_stack([c[f"base{j}_x_m"], c[f"base{j}_y_m"], c[f"base{j}_yaw_rad"]]) for j in range(1, 5)],
                 axis=1)
    acc = _fd_accelerations(t, p)
    assert np.linalg.norm(acc, axis=1).max() > 0.05              # the platform does accelerate
    mass = c["platform_mass_kg"]
    # the bases' linear accelerations, from the exported poses and times (signed speed along the heading)
    d = np.diff(b[:, :, :2], axis=0)
    dist = np.hypot(d[..., 0], d[..., 1])
    dyaw = np.angle(np.exp(1j * np.diff(b[:, :, 2], axis=0)))
    head = b[:-1, :, 2] + 0.5 * dyaw
    sign = np.where(d[..., 0] * np.cos(head) + d[..., 1] * np.sin(head) < 0.0, -1.0, 1.0)
    v = np.zeros((len(t) + 1, 4))
    v[1:-1] = sign * dist / np.diff(t)[:, None]
    h = np.concatenate([[0.0], np.diff(t), [0.0]])
    a_base = np.abs((v[1:] - v[:-1]) / (0.5 * (h[:-1] + h[1:]))[:, None]).max(axis=1)
    # the nearest tipping edge of the contact polygon, from the contact points
    pts = np.asarray(plan.robot.wheel_contacts, dtype=float)
    q = np.roll(pts, -1, axis=0)
    e = q - pts
    d_min = float(np.min(np.abs(e[:, 0] * pts[:, 1] - e[:, 1] * pts[:, 0]) / np.linalg.norm(e, axis=1)))
    mu_dyn = np.empty(len(t))
    mu_rest = np.empty(len(t))
    stop = c["stop"] > 0.5
    held = 0
    for k in range(len(t)):                         # each row: its platform mass, its bases' inertia on the caps
        scale = 1.0 - plan.robot.base_com_height * a_base[k] / (9.81 * d_min)
        # a row where the robot rests between rows of two masses (a pick or a place) holds both
        masses = set(mass[max(k - 1, 0):k + 2].tolist()) if stop[k] else {float(mass[k])}
        held += len(masses) > 1
        mu_dyn[k] = min(capacity_margin_dynamic(b[k], p[k], acc[k], dataclasses.replace(
            plan.robot, platform_mass=float(m), base_mass=plan.robot.base_mass * scale)) for m in masses)
        mu_rest[k] = capacity_margin(b[k], p[k], dataclasses.replace(plan.robot, platform_mass=float(mass[k])))
    # each change of mass (a pick or a place on the way) beside a row at rest, which held both
    changes = np.flatnonzero(np.diff(mass))
    assert all(stop[j] or stop[j + 1] for j in changes)
    assert held >= changes.size
    assert mu_dyn.min() >= floor - 1e-6, f"row {int(np.argmin(mu_dyn))}: {mu_dyn.min():.6g} N < {floor:.6g} N"
    # the exported value is a lower bound (base accelerations rounded up, at a pick or place both masses)
    assert (c["mu_dyn_N"] <= mu_dyn + 1e-6).all()
    assert a_base.max() > 0.05                       # the bases do accelerate: their inertia was tested
    assert a_base.max() <= plan.robot.base_accel_max * (1 + 1e-6)
    # the acceleration limit holds as well, and the margin at rest is the plan's
    assert np.linalg.norm(acc, axis=1).max() <= plan.robot.platform_accel_max * (1 + 1e-6)
    np.testing.assert_allclose(c["mu_N"], mu_rest, atol=1e-6)


def test_a_higher_floor_costs_time_and_none_is_fastest(plans):
    plan = plans["paper_fig4"]
    mu_min = float(np.min(plan.samples.mu))
    off = time_parameterise(plan, plan.robot, mu_dyn_min=-math.inf)
    default = time_parameterise(plan, plan.robot)
    high = time_parameterise(plan, plan.robot, mu_dyn_min=0.97 * mu_min)
    assert off.duration <= default.duration < high.duration
    assert high.mu_dyn.min() >= 0.97 * mu_min - 1e-6
    assert off.mu_dyn.min() < 0.97 * mu_min                     # without the floor the margin drops below it
    assert check_trajectory(high, plan.robot) == []


@pytest.fixture(scope="module")
def default_case_study():
    sc = load_scene(path("paper_fig4"))
    return plan_scene(sc, PlanOptions.from_scene(sc, planner="greedy"))


def test_the_bases_get_most_of_the_slack_and_the_floor_holds(default_case_study, tmp_path, monkeypatch):
    # the default plan (µ raised, optimised) leaves its rows room above the floor; the bases' tipping
    # caps are what binds, so leaving the platform half of each row's slack (the first split) is slower
    plan = default_case_study
    out = tmp_path / "traj.csv"
    traj = write_trajectory(plan, out)
    _check_rows(plan, out, traj.mu_dyn_min)
    single = {}
    for share in (0.15, 0.5):
        monkeypatch.setattr(trajectory, "PLATFORM_SLACK_SHARES", (share,))
        single[share] = time_parameterise(plan, plan.robot)
        assert single[share].mu_dyn.min() >= single[share].mu_dyn_min - 1e-6
        assert check_trajectory(single[share], plan.robot) == []
    assert traj.duration < 0.99 * single[0.5].duration
    assert traj.duration <= min(t.duration for t in single.values()) + 1e-9      # the faster split is kept
    off = time_parameterise(plan, plan.robot, mu_dyn_min=-math.inf)
    assert off.duration <= traj.duration


def test_a_plan_with_little_margin_keeps_the_faster_split(plans, monkeypatch):
    # first-solution plans graze their floor: there the platform's own budget binds and the even split
    # is the faster one; the exporter keeps whichever is faster, so neither split is ever beaten
    plan = plans["narrow_gap"]
    floor = 0.9 * float(np.min(plan.samples.mu))
    both = time_parameterise(plan, plan.robot, mu_dyn_min=floor)
    for share in (0.15, 0.5):
        monkeypatch.setattr(trajectory, "PLATFORM_SLACK_SHARES", (share,))
        one = time_parameterise(plan, plan.robot, mu_dyn_min=floor)
        assert one.mu_dyn.min() >= floor - 1e-6
        assert both.duration <= one.duration + 1e-9
    assert check_trajectory(both, plan.robot) == []


def test_a_larger_margin_may_accelerate_harder(plans):
    # the same path with a smaller Required Wrench Set: µ is larger at every sample, so a floor
    # fixed in newtons leaves room for larger accelerations
    plan = plans["paper_fig4"]
    floor = 0.5 * float(np.min(plan.samples.mu))
    tight = time_parameterise(plan, plan.robot, mu_dyn_min=floor)
    roomy_robot = dataclasses.replace(plan.robot, rws_half_width=tuple(0.5 * w for w in plan.robot.rws_half_width))
    mu = capacity_margin(plan.samples.bases, plan.samples.platform, roomy_robot)
    assert (mu > plan.samples.mu).all()
    roomy_plan = dataclasses.replace(plan, robot=roomy_robot, samples=dataclasses.replace(plan.samples, mu=mu))
    roomy = time_parameterise(roomy_plan, roomy_robot, mu_dyn_min=floor)
    assert roomy.duration < tight.duration
    assert check_trajectory(roomy, roomy_robot) == []


def test_the_check_flags_a_trajectory_below_its_floor(plans):
    plan = plans["narrow_gap"]
    traj = time_parameterise(plan, plan.robot, mu_dyn_min=-math.inf)
    assert check_trajectory(traj, plan.robot) == []
    claimed = dataclasses.replace(traj, mu_dyn_min=float(traj.mu_dyn.min()) + 0.05)
    problems = check_trajectory(claimed, plan.robot)
    assert any("below the floor" in p for p in problems), problems


def test_a_floor_not_below_the_static_margin_is_refused(plans):
    plan = plans["open_floor"]
    with pytest.raises(InputError, match="hold still"):
        time_parameterise(plan, plan.robot, mu_dyn_min=float(np.min(plan.samples.mu)))
    with pytest.raises(InputError, match="mu_dyn_min"):
        time_parameterise(plan, plan.robot, mu_dyn_min=float("nan"))


def test_export_command_takes_the_floor(plans, tmp_path, capsys):
    plan_file = tmp_path / "plan.json"
    plans["open_floor"].write(plan_file)
    out = tmp_path / "t.csv"
    assert main(["export", str(plan_file), "-o", str(out), "--mu-dyn-min", "1.0"]) == 0
    assert "dynamic µ >= 1.000 N" in capsys.readouterr().out.replace("mu", "µ")
    assert _read(out)["mu_dyn_N"].min() >= 1.0 - 1e-6
    assert main(["export", str(plan_file), "-o", str(out), "--mu-dyn-min", "off"]) == 0
    assert "no dynamic floor" in capsys.readouterr().out
    assert main(["export", str(plan_file), "-o", str(tmp_path / "x.csv"), "--mu-dyn-min", "100"]) == 2
    assert "hold still" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()
    with pytest.raises(SystemExit):
        main(["export", str(plan_file), "-o", str(out), "--mu-dyn-min", "lots"])

