"""The smoothing stage (``mcdpr_ompl.smoothing``): turn-then-drive realisation of keyframes, the
B-spline smoothing with its repair of corner cuts, and the in-place turns it inserts."""

from __future__ import annotations

import math

import numpy as np

from mcdpr_ompl import CollisionChecker, ValidityEvaluator, parse_scene
from mcdpr_ompl.greedy import candidate_steps
from mcdpr_ompl.motion import heading_errors
from mcdpr_ompl.smoothing import _assemble, insert_turns, smooth_path, turn_then_drive


def test_turn_then_drive_is_differential_drive():
    rng = np.random.default_rng(3)
    kf = [np.column_stack([rng.uniform(0, 3, 4), rng.uniform(0, 3, 4), rng.uniform(-3, 3, 4)])]
    for _ in range(10):
        prev = kf[-1]
        nxt = np.array([candidate_steps(prev[j], 0.2)[rng.integers(0, 9)] for j in range(4)])
        kf.append(nxt)
    raw = turn_then_drive(np.array(kf))
    err, moved = heading_errors(raw.samples)
    assert moved.any()
    assert err.max() < 1e-6
    assert np.hypot(*np.moveaxis(np.diff(raw.samples[:, :, :2], axis=0), -1, 0)).max() <= 0.04 + 1e-12
    assert np.allclose(raw.samples[raw.keyframe_index], np.array(kf))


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
    sp = smooth_path(raw, ValidityEvaluator(checker))
    assert sp.repairs >= 1
    d = np.hypot(*(sp.bases[:, 0, :2] - c).T)
    assert d.min() >= R - 1e-9
    # the rest of the curve stayed smoothed, and it is still differential drive
    assert sp.smoothed_spans.any()
    assert heading_errors(sp.bases)[0].max() <= 10.0
    assert np.allclose(sp.bases[-1, 0, :2], [1.5, 1.5])


def test_inserted_turns_drive_along_the_chord_when_it_is_off_the_new_heading():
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
