"""Platform path: Algorithm 2 of Rasheed et al. (2019), section 5.2, made to arrive.

For each sample r of the (smoothed) base path, the platform takes its next position on a
circular grid of radius d_MP around its current one — stay, or one of the 8 horizontal
directions, with the height interpolated between the way-points (``neighbourhood="planar"``),
or additionally up and down (``"3d"``) — choosing the collision-free candidate of largest µ.
The paper's platform may fail to arrive (its section 6); here a candidate is admitted only if
p_{i+1} stays reachable in the remaining steps (distance <= remaining · d_MP), a step straight
towards p_{i+1} is always offered, and the last sample is p_{i+1} exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _kernels
from .geometry import CollisionChecker
from .options import PlatformParams
from .statics import capacity_margin

__all__ = ["PlatformParams", "PlatformPathResult", "samples_needed", "platform_path", "coordinate", "straight_curve"]

_DIRS8 = np.array([(math.cos(a), math.sin(a), 0.0) for a in np.arange(8) * math.pi / 4])


@dataclass
class PlatformPathResult:
    """platform (T, 3) [m]; mu (T,) [N]; blocked: samples where no candidate was collision-free;
    bases (T, 4, 3) or None: the re-timed bases of :func:`coordinate` (None: the bases given)."""

    platform: np.ndarray
    mu: np.ndarray
    blocked: int
    bases: np.ndarray | None = None


def samples_needed(p_start, p_goal, params: PlatformParams) -> int:
    """Number of samples (both ends included) the segment should have for the platform."""
    d = float(np.linalg.norm(np.asarray(p_goal, float) - np.asarray(p_start, float)))
    n_min = int(math.ceil(d / params.step)) + 1
    return max(2, int(math.ceil(params.slack * n_min)))


def platform_path(bases: np.ndarray, p_start, p_goal, checker: CollisionChecker,
                  params: PlatformParams = PlatformParams(), *, stride: int | None = None) -> PlatformPathResult:
    """Choose the platform position along the base samples (Algorithm 2 with guaranteed arrival).

    Decisions are taken every ``stride`` base samples (default: as many decisions as the
    platform needs samples, :func:`samples_needed`; ``stride=1`` decides at every sample): at each
    decision the platform's next position is the collision-free candidate of largest µ on a
    circle of radius ``step`` times the samples until the next decision, and between decisions
    it moves in a straight line, so no sample moves more than ``step``. µ is then evaluated at
    every sample.

    Parameters
    ----------
    bases : ndarray, shape (T, 4, 3) — base samples of the segment (first: at p_start).
    p_start, p_goal : array-like, shape (3,) — way-points p_i and p_{i+1} [m].
    checker : CollisionChecker (cables and platform are checked for each candidate).
    stride : int, optional — base samples per decision.

    Returns
    -------
    PlatformPathResult; ``platform[0] == p_start`` and ``platform[-1] == p_goal`` exactly.

    Raises
    ------
    ValueError if T is too small for the platform to arrive (see :func:`samples_needed`).
    """
    robot = checker.robot
    T = bases.shape[0]
    p0 = np.asarray(p_start, dtype=np.float64)
    p1 = np.asarray(p_goal, dtype=np.float64)
    d = params.step
    dist = float(np.linalg.norm(p1 - p0))
    if dist > (T - 1) * d * (1 + 1e-12):
        raise ValueError(f"{T} samples cannot carry the platform {dist:.3f} m at {d} m per sample")
    if stride is None:
        stride = max(1, (T - 1) // max(1, samples_needed(p0, p1, params) - 1))
    idx = np.unique(np.concatenate([np.arange(0, T - 1, stride), [T - 1]]))
    gaps = np.diff(idx)                                  # samples per decision interval
    rad = d * gaps                                       # largest platform move per decision
    dz = (p1[2] - p0[2]) * gaps / max(T - 1, 1)          # scheduled height change per decision
    planar = params.neighbourhood == "planar"
    if planar:
        reach_r = np.sqrt(np.maximum(rad * rad - dz * dz, 0.0))   # horizontal radius per decision
    else:
        up = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
        diag = np.concatenate([_DIRS8[:, :2] / math.sqrt(2), np.full((8, 1), 1 / math.sqrt(2))], axis=1)
        unit3 = np.concatenate([_DIRS8, up, diag, diag * [1, 1, -1]])
        reach_r = rad
    # reach still available after decision r: sum of the later radii
    after = np.concatenate([np.cumsum(reach_r[::-1])[::-1][1:], [0.0]])
    n_dec = idx.size
    dec = np.empty((n_dec, 3))
    dec[0] = p0
    blocked = 0
    cur = p0.copy()
    z = p0[2]
    for r in range(1, n_dec):
        if r == n_dec - 1:
            dec[r] = p1
            break
        h = reach_r[r - 1]
        z += dz[r - 1]
        if planar:
            base = np.array([cur[0], cur[1], z])
            horiz = p1[:2] - cur[:2]
            hd = float(np.hypot(*horiz))
            toward = base.copy()
            if hd > 0:
                toward[:2] += horiz * min(1.0, h / hd)
            cands = np.concatenate([base[None], base[None] + _DIRS8 * h, toward[None]])
            reach = np.hypot(cands[:, 0] - p1[0], cands[:, 1] - p1[1]) <= after[r - 1] * (1 + 1e-12) + 1e-12
        else:
            delta = p1 - cur
            dd = float(np.linalg.norm(delta))
            toward = cur + (delta * min(1.0, h / dd) if dd > 0 else 0.0)
            cands = np.concatenate([cur[None], cur[None] + unit3 * h, toward[None]])
            reach = np.linalg.norm(cands - p1, axis=1) <= after[r - 1] * (1 + 1e-12) + 1e-12
        cands = cands[reach]
        b = np.broadcast_to(bases[idx[r]], (cands.shape[0], 4, 3))
        # the bases were checked already: only cables and platform depend on the candidate;
        # check them lazily, best µ first
        order = np.argsort(-capacity_margin(b, cands, robot), kind="stable")
        k = -1
        for sel in (order[:3], order[3:]):
            if sel.size == 0:
                continue
            free = ~checker.cable_violations(b[sel], cands[sel]).any(axis=1) & (checker.platform_violations(cands[sel]) == 0)
            if free.any():
                k = int(sel[int(np.argmax(free))])
                break
        if k < 0:
            blocked += 1
            k = cands.shape[0] - 1          # the step towards the goal (always reachable)
        cur = cands[k]
        dec[r] = cur
    # straight moves between decisions
    plat = np.empty((T, 3))
    for r in range(n_dec - 1):
        a, g = idx[r], gaps[r]
        f = (np.arange(g) / g)[:, None]
        plat[a:a + g] = dec[r] + f * (dec[r + 1] - dec[r])
    plat[0], plat[-1] = p0, p1
    mu = capacity_margin(bases, plat, robot)
    plat, mu = _settle(bases, plat, mu, p1, checker)
    return PlatformPathResult(plat, mu, blocked)


def _settle(bases, plat, mu, p1, checker):
    """A platform that reaches p_{i+1} before the last sample stays there, when it can.

    Algorithm 2 may arrive early and leave again for a larger µ; the way-point is then passed
    twice. Holding it at p_{i+1} from the first arrival on is kept when every later sample stays
    collision-free with µ > 0 (or µ does not get smaller). Returns (plat, mu), maybe unchanged.
    """
    at = np.flatnonzero(np.all(plat == p1, axis=1))
    k = int(at[0])
    if k == plat.shape[0] - 1 or at.size == plat.shape[0] - k:
        return plat, mu
    b = bases[k:]
    held = np.broadcast_to(p1, (b.shape[0], 3))
    mu_h = capacity_margin(b, held, checker.robot)
    if checker.cable_violations(b, held).any() or checker.platform_violations(p1) != 0:
        return plat, mu
    if mu_h.min() > 0.0 or mu_h.min() >= mu[k:].min():
        plat, mu = plat.copy(), mu.copy()
        plat[k:], mu[k:] = p1, mu_h
    return plat, mu


def coordinate(bases: np.ndarray, curve: np.ndarray, checker: CollisionChecker) -> PlatformPathResult | None:
    """Re-time a base path against a platform curve so that µ stays as large as possible.

    The bases follow their samples ``bases[s]`` (forwards only) and the platform moves along its
    curve ``curve[l]``, one point forwards or backwards or not at all, per sample; while the
    bases wait the platform may also slide on its own. Of all such coordinations from (0, 0) to
    (S-1, L-1), the one that maximises the smallest µ along it is found by dynamic programming (a
    widest path), with µ and the cable/platform collisions evaluated in one batch over the whole
    S × L grid. This is the safe fallback of Algorithm 2: if a coordination with µ > 0 exists on
    these two discretised paths, it is found.

    Parameters
    ----------
    bases : ndarray, shape (S, 4, 3) — checked base samples.
    curve : ndarray, shape (L, 3) — platform curve, consecutive points <= the platform step apart.

    Returns
    -------
    PlatformPathResult with the re-timed bases in ``bases``, or None when every coordination
    meets a collision.
    """
    robot = checker.robot
    S, L = bases.shape[0], curve.shape[0]
    bb = np.broadcast_to(bases[:, None], (S, L, 4, 3))
    pp = np.broadcast_to(curve[None, :], (S, L, 3))
    mu = capacity_margin(bb, pp, robot)
    val = np.where(checker.platform_violations(curve)[None, :] != 0, -np.inf, mu)
    # cables only matter where the cell could be used at all (µ > 0): check those alone
    live = np.flatnonzero(val.ravel() > 0.0)
    if live.size:
        si, li = np.unravel_index(live, (S, L))
        hit = checker.cable_violations(bases[si], curve[li]).any(axis=-1)
        val.ravel()[live[hit]] = -np.inf
    if not (val > 0).any():
        return None
    widest, move = _widest_path(val)
    if not np.isfinite(widest):
        return None
    s, l = S - 1, L - 1
    path = [(s, l)]
    step = {1: (-1, -1), 2: (-1, 0), 3: (-1, 1), 4: (0, -1), 5: (0, 1)}
    while s or l:
        ds, dl = step[int(move[s, l])]
        s, l = s + ds, l + dl
        path.append((s, l))
    path.reverse()
    si = np.array([p[0] for p in path])
    li = np.array([p[1] for p in path])
    return PlatformPathResult(curve[li].copy(), mu[si, li].copy(), 0, bases[si].copy())


def _widest_path(val: np.ndarray):
    """Bottleneck DP on the S × L grid; moves (s-1, l-1|l|l+1) -> (s, l) and (s, l∓1) -> (s, l).

    Returns the widest value at (S-1, L-1) and the move table (codes 1..5, see :func:`coordinate`).
    Two sweeps per row (left to right, right to left) reach the fixed point of the in-row moves.
    """
    kernel = _kernels.widest_path()
    if kernel is None:
        return _widest_path_python(val)
    move = np.zeros(val.shape, dtype=np.int8)      # the same loops, compiled
    return float(kernel(np.require(val, np.float64, ("C", "W")), move)), move


def _widest_path_python(val: np.ndarray):
    """:func:`_widest_path` in plain Python (where numba is missing; the reference of its test)."""
    S, L = val.shape
    move = np.zeros((S, L), dtype=np.int8)
    ninf = -math.inf
    prev = [ninf] * L
    for s in range(S):
        v = val[s].tolist()
        row = [ninf] * L
        mv = [0] * L
        if s == 0:
            row[0] = v[0]
        else:
            for l in range(L):
                best, m = prev[l], 2
                if l > 0 and prev[l - 1] > best:
                    best, m = prev[l - 1], 1
                if l < L - 1 and prev[l + 1] > best:
                    best, m = prev[l + 1], 3
                row[l] = v[l] if v[l] < best else best
                mv[l] = m
        for l in range(1, L):                      # slide right while the bases wait
            c = row[l - 1] if row[l - 1] < v[l] else v[l]
            if c > row[l]:
                row[l], mv[l] = c, 4
        for l in range(L - 2, -1, -1):             # slide left
            c = row[l + 1] if row[l + 1] < v[l] else v[l]
            if c > row[l]:
                row[l], mv[l] = c, 5
        move[s] = mv
        prev = row
    return prev[L - 1], move


def straight_curve(p_start, p_goal, step: float) -> np.ndarray:
    """Points from p_start to p_goal on a straight line, at most ``step`` apart, ends exact. (L, 3)"""
    p0 = np.asarray(p_start, dtype=np.float64)
    p1 = np.asarray(p_goal, dtype=np.float64)
    n = max(1, int(math.ceil(np.linalg.norm(p1 - p0) / step)))
    f = np.linspace(0.0, 1.0, n + 1)[:, None]
    out = p0 + f * (p1 - p0)
    out[0], out[-1] = p0, p1
    return out
