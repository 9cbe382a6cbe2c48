"""The platform stage (``mcdpr_ompl.platform_path``, Algorithm 2): the platform always arrives, the
coordination of bases and platform finds the widest timing, an early platform stays put."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mcdpr_ompl import CollisionChecker, PlatformParams, capacity_margin, load_scene
from mcdpr_ompl.platform_path import _settle, coordinate, platform_path, straight_curve

SCENES = Path(__file__).resolve().parents[1] / "scenes"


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
    assert res is not None and res.bases is not None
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
    # the coordination is a valid motion: it starts and ends with the given bases, the bases advance
    # one sample at most per step and the platform one curve point at most
    assert np.array_equal(co.bases[0], small_b[0]) and np.array_equal(co.bases[-1], small_b[-1])
    b_idx = np.array([np.flatnonzero((small_b == row).all(axis=(1, 2)))[0] for row in co.bases])
    c_idx = np.array([np.flatnonzero((small_c == row).all(axis=1))[0] for row in co.platform])
    assert set(np.diff(b_idx).tolist()) <= {0, 1} and np.abs(np.diff(c_idx)).max() <= 1


def test_platform_that_arrives_early_stays_on_the_way_point_when_it_can():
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


def _oracle_widest(val):
    """Largest t such that (S-1, L-1) is reachable from (0, 0) through cells >= t (breadth-first
    search per candidate t; moves: the next sample with the platform point -1, 0, +1, or the same
    sample with the platform point -1 or +1): shares no code with the dynamic programme."""
    S, L = val.shape
    best = -math.inf
    for t in sorted(set(val.ravel().tolist()), reverse=True):
        if not math.isfinite(t) or val[0, 0] < t:
            continue
        seen = {(0, 0)}
        todo = [(0, 0)]
        while todo:
            s, l = todo.pop()
            for ds, dl in ((1, -1), (1, 0), (1, 1), (0, -1), (0, 1)):
                n = (s + ds, l + dl)
                if 0 <= n[0] < S and 0 <= n[1] < L and n not in seen and val[n] >= t:
                    seen.add(n)
                    todo.append(n)
        if (S - 1, L - 1) in seen:
            return t
    return best


@pytest.mark.parametrize("seed", range(6))
def test_widest_path_compiled_and_python_match_a_search_oracle(seed):
    from mcdpr_ompl import _kernels
    from mcdpr_ompl.platform_path import _widest_path, _widest_path_python

    assert _kernels.widest_path() is not None, "numba is a dependency: the compiled DP must be used"
    rng = np.random.default_rng(seed)
    S, L = int(rng.integers(2, 14)), int(rng.integers(2, 14))
    val = np.round(rng.normal(1.0, 1.0, (S, L)), 1)          # rounded: many ties
    val[rng.random((S, L)) < 0.2] = -np.inf                   # collisions
    want = _oracle_widest(val)
    got, move = _widest_path(val)
    ref, move_py = _widest_path_python(val)
    assert got == ref == want or (not math.isfinite(want) and got == ref == -math.inf)
    np.testing.assert_array_equal(move, move_py)
    if math.isfinite(want):
        # the move table leads back from the goal to the start through cells no worse than the value
        step = {1: (-1, -1), 2: (-1, 0), 3: (-1, 1), 4: (0, -1), 5: (0, 1)}
        s, l, low = S - 1, L - 1, val[S - 1, L - 1]
        for _ in range(S * L * 4):
            if s == 0 and l == 0:
                break
            ds, dl = step[int(move[s, l])]
            s, l = s + ds, l + dl
            low = min(low, val[s, l])
        assert (s, l) == (0, 0) and low == want
