"""Payloads: the mass picked up at a "pick" way-point and put down at the next "place" one.

``scenes/pick_and_carry.toml`` carries 0.5 kg from its pick to its place. Both planners must plan
it with the loaded platform on those segments: the plan records the mass per segment, its µ are
the loaded ones, the samples pass an LP oracle with the loaded platform (``tests/oracle.py``, no
code shared with the library's µ), and the exported tensions balance the loaded weight plus its
inertia, recomputed here from the exported rows.
"""

from __future__ import annotations

import csv
import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from oracle import G, oracle_lp_margin  # noqa: E402

from mcdpr_ompl import PlanOptions, load_scene, plan_scene  # noqa: E402
from mcdpr_ompl.cli import main  # noqa: E402
from mcdpr_ompl.errors import PlanningFailed, SceneError  # noqa: E402
from mcdpr_ompl.geometry import CollisionChecker  # noqa: E402
from mcdpr_ompl.scene import parse_scene  # noqa: E402
from mcdpr_ompl.scenes import path  # noqa: E402
from mcdpr_ompl.statics import capacity_margin  # noqa: E402
from mcdpr_ompl.trajectory import write_trajectory  # noqa: E402
from mcdpr_ompl.validation import validate_plan  # noqa: E402

SCENE = path("pick_and_carry")
TEXT = SCENE.read_text()


@pytest.fixture(scope="module", params=["greedy", "ompl"])
def planned(request):
    sc = load_scene(SCENE)
    return sc, plan_scene(sc, PlanOptions.from_scene(sc, planner=request.param, seed=1))


def _scene(extra_waypoint_keys: str = "", payload: str = "0.5") -> str:
    return TEXT.replace("payload = 0.5", f"payload = {payload}" + extra_waypoint_keys)


# ------------------------------------------------------------------ the scene key
CARRY_ALL = """
name = "carry-all-the-way"
[floor]
bounds = [0.0, 0.0, 6.0, 5.0]
[[waypoints]]
position = [2.0, 2.5, 0.8]
task = "pick"
payload = 0.4
[[waypoints]]
position = [3.0, 2.5, 0.85]
[[waypoints]]
position = [4.0, 2.5, 0.8]
task = "place"
"""


def test_segment_masses_follow_pick_and_place():
    sc = load_scene(SCENE)
    assert sc.waypoints[0].payload == 0.5
    assert sc.segment_masses() == (1.5, 1.5, 1.0)          # pick -> via -> place (released) -> via
    assert sc.has_payload
    plain = parse_scene(TEXT.replace("payload = 0.5\n", ""))
    assert plain.segment_masses() == (1.0, 1.0, 1.0) and not plain.has_payload


@pytest.mark.parametrize("text, match", [
    (TEXT.replace('task = "via"\n', 'task = "via"\npayload = 1.0\n', 1), "only a way-point with task"),
    (TEXT.replace("payload = 0.5", "payload = -1.0"), "kg >= 0"),
    (TEXT.replace("payload = 0.5", 'payload = "heavy"'), "payload"),
])
def test_bad_payloads_are_scene_errors(text, match):
    with pytest.raises(SceneError, match=match):
        parse_scene(text)


# ------------------------------------------------------------------ both planners
def test_the_plan_records_and_uses_the_loaded_mass(planned):
    sc, plan = planned
    assert [r.details["platform_mass"] for r in plan.segments] == [1.5, 1.5, 1.0]
    s = plan.samples
    for r, m in zip(plan.segments, (1.5, 1.5, 1.0)):
        rows = slice(r.sample_start, r.sample_stop)
        robot = dataclasses.replace(sc.robot, platform_mass=m)
        np.testing.assert_allclose(s.mu[rows], capacity_margin(s.bases[rows], s.platform[rows], robot), atol=1e-9)
    loaded = slice(plan.segments[0].sample_start, plan.segments[1].sample_stop)
    empty = capacity_margin(s.bases[loaded], s.platform[loaded], sc.robot)
    assert np.abs(empty - s.mu[loaded]).max() > 0.1             # the mass really changed µ
    assert validate_plan(plan, CollisionChecker.from_scene(sc)).ok


def test_the_loaded_samples_pass_an_lp_oracle(planned):
    sc, plan = planned
    s = plan.samples
    rng = np.random.default_rng(3)
    for r, m in zip(plan.segments, (1.5, 1.5, 1.0)):
        idx = rng.choice(np.arange(r.sample_start, r.sample_stop), size=min(40, r.sample_stop - r.sample_start),
                         replace=False)
        robot = dataclasses.replace(sc.robot, platform_mass=m)
        assert (oracle_lp_margin(s.bases[idx], s.platform[idx], robot) > 0).all()
    # the place way-point (the last sample of segment 1) holds the platform loaded and empty
    k = plan.segments[1].sample_stop - 1
    for m in (1.5, 1.0):
        robot = dataclasses.replace(sc.robot, platform_mass=m)
        assert oracle_lp_margin(s.bases[k:k + 1], s.platform[k:k + 1], robot)[0] > 0


def test_the_gate_rejects_a_plan_checked_with_a_heavier_load(planned):
    sc, plan = planned
    heavy = dataclasses.replace(sc.robot, platform_mass=6.0)
    rep = validate_plan(plan, CollisionChecker.from_scene(sc), robots=(heavy, heavy, sc.robot))
    assert not rep.ok and "mu" in rep.counts


def test_the_export_balances_the_loaded_weight_and_its_inertia(planned, tmp_path):
    sc, plan = planned
    out = tmp_path / "t.csv"
    traj = write_trajectory(plan, out)
    with open(out, newline="") as fh:
        rows = list(csv.reader(fh))
    c = {n: np.array([float(r[i]) for r in rows[1:]]) for i, n in enumerate(rows[0])}
    t = c["t_s"]
    p = np.column_stack([c["platform_x_m"], c["platform_y_m"], c["platform_z_m"]])
    v = np.zeros((len(t) + 1, 3))
    v[1:-1] = np.diff(p, axis=0) / np.diff(t)[:, None]
    h = np.concatenate([[0.0], np.diff(t), [0.0]])
    acc = (v[1:] - v[:-1]) / (0.5 * (h[:-1] + h[1:]))[:, None]
    force = np.zeros_like(p)
    for j in range(1, 5):
        a = np.column_stack([c[f"base{j}_x_m"], c[f"base{j}_y_m"], np.full(len(t), sc.robot.exit_height)])
        force += (a - p) / np.linalg.norm(a - p, axis=1)[:, None] * c[f"cable{j}_tension_N"][:, None]
    mass = c["platform_mass_kg"]
    assert set(np.round(mass, 9)) == {1.0, 1.5}
    np.testing.assert_allclose(force, mass[:, None] * (acc + np.array([0.0, 0.0, G])), atol=1e-6)
    assert traj.mu_dyn.min() >= traj.mu_dyn_min - 1e-6


# ------------------------------------------------------------------ failures and the command line
def test_a_payload_too_heavy_fails_naming_the_waypoint_and_the_mass(tmp_path, capsys):
    f = tmp_path / "heavy.toml"
    f.write_text(_scene(payload="12.0"))
    with pytest.raises(PlanningFailed, match=r"way-point 0 .* cannot hold the payload.* 13 kg") as exc:
        plan_scene(load_scene(f))
    assert exc.value.reason == "payload too heavy"
    assert main(["plan", str(f)]) == 1
    assert "13 kg" in capsys.readouterr().err


def test_verify_checks_the_masses_against_the_scene(planned, tmp_path, capsys):
    sc, plan = planned
    pf = tmp_path / "p.json"
    plan.write(pf)
    assert main(["verify", str(SCENE), str(pf)]) == 0
    other = tmp_path / "other.toml"
    other.write_text(_scene(payload="0.25"))
    assert main(["verify", str(other), str(pf)]) == 1
    assert "planned for a platform of 1.5 kg; the scene's payload makes it 1.25 kg" in capsys.readouterr().out


def test_check_reports_the_loaded_margin_at_the_waypoints_of_loaded_segments(tmp_path, capsys):
    assert main(["check", str(SCENE)]) == 0
    out = capsys.readouterr().out
    assert out.count("with its payload (platform and load 1.5 kg)") == 3          # way-points 0, 1, 2 touch a loaded segment
    heavy = tmp_path / "heavy.toml"
    heavy.write_text(_scene(payload="12.0"))
    assert main(["check", str(heavy)]) == 1
    out = capsys.readouterr().out
    assert "with its payload (platform and load 13 kg)" in out and "UNREACHABLE" in out


def test_the_figure_names_the_mass_of_each_segment(planned):
    from test_plotting import _all_legends, _drawn

    sc, plan = planned
    fig, _ = _drawn(plan, dpi=80)
    texts = {t.get_text() for leg in _all_legends(fig) for t in leg.get_texts()}
    assert {"P0→P1, 1.5 kg", "P1→P2, 1.5 kg", "P2→P3, 1 kg"} <= texts


def test_a_payload_on_every_segment_is_planned_and_checked_with_it():
    # the pick is the first way-point and the place the last: no segment runs empty, so the plan's
    # robots all differ from the scene's (once taken for "no payload": the gate checked 1 kg)
    sc = parse_scene(CARRY_ALL)
    plan = plan_scene(sc, PlanOptions.from_scene(sc, timings=False))
    assert [s.details.get("platform_mass") for s in plan.segments] == [1.4, 1.4]
    heavy = dataclasses.replace(sc.robot, platform_mass=1.4)
    assert np.allclose(plan.samples.mu, capacity_margin(plan.samples.bases, plan.samples.platform, heavy))
    checker = CollisionChecker.from_scene(sc)
    assert validate_plan(plan, checker).ok
    # checked as if empty, the stored µ would not match: the gate must see the loaded robot
    light = dataclasses.replace(plan, segments=tuple(dataclasses.replace(s, details={}) for s in plan.segments))
    assert not validate_plan(light, checker).ok


def test_the_assembled_loaded_plan_gets_the_whole_plan_shortcuts():
    """With a payload the rounds of whole-plan shortcuts (one base, the platform alone, coordinated
    stretches) run too, each segment with its own platform mass: quicker than without them, and
    every sample holds the loaded platform by an LP oracle."""
    from mcdpr_ompl.timing import path_duration

    sc = parse_scene(CARRY_ALL)
    off = plan_scene(sc, PlanOptions.from_scene(sc, timings=False, optimise={"rounds": 0}))
    on = plan_scene(sc, PlanOptions.from_scene(sc, timings=False))
    assert path_duration(on.samples.bases, on.samples.platform, sc.robot) < \
        path_duration(off.samples.bases, off.samples.platform, sc.robot)
    assert on.stats.mu_min >= off.stats.mu_min - 1e-9
    heavy = dataclasses.replace(sc.robot, platform_mass=1.4)
    s = on.samples
    assert np.allclose(s.mu, capacity_margin(s.bases, s.platform, heavy))
    worst = np.argsort(s.mu)[:20]
    assert (oracle_lp_margin(s.bases[worst], s.platform[worst], heavy) > 0.0).all()
    assert validate_plan(on, CollisionChecker.from_scene(sc)).ok
