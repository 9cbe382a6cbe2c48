"""Greedy base search: Algorithm 1 of Rasheed et al. (2019), section 5.1, vectorised.

For a way-point pair (i, i+1) the platform is put at p_{i+1} and, iteration after iteration,
every base j picks among its candidate steps on a circular grid of radius d_j: stay, forward,
backward, and the four diagonals relative to its heading (a differential drive turns by ±45°
in place and then drives, forward or in reverse, so its heading stays along its motion; no
sideways steps). Optionally (on by default, not in the paper) a base may also turn in place by
±``turn_angle``, since the heading changes the footprint and so the tipping limits.

Candidates whose straight move leaves the floor or enters an inflated obstacle are dropped; a base
left with no free move has its step size halved (down to ``min_step``), as in Fig. 3(b). All
s_1·s_2·s_3·s_4 combinations are scored by µ (platform at p_{i+1}) in one vectorised call; the
best one whose simultaneous motion is collision-free (bases against each other, cables and
platform at the new placement) is taken. Cable collisions at p_{i+1} are not forbidden on the way (the platform is only there at the end),
but fewer of them always beats a larger µ. The search stops when µ stops increasing (after
optionally halving every step once µ stalls, ``refine``) or after ``max_iterations``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .geometry import CollisionChecker
from .robot import Robot
from .statics import capacity_margin

__all__ = ["GreedyParams", "BaseSearchResult", "candidate_steps", "base_search"]

# (direction of motion relative to the heading, change of heading)
_MOVES = (
    (0.0, 0.0),                      # forward
    (math.pi, 0.0),                  # backward
    (math.pi / 4, math.pi / 4),      # forward-left: turn +45°, drive forward
    (-math.pi / 4, -math.pi / 4),    # forward-right
    (3 * math.pi / 4, -math.pi / 4),  # backward-left: turn -45°, drive in reverse
    (-3 * math.pi / 4, math.pi / 4),  # backward-right
)


@dataclass(frozen=True)
class GreedyParams:
    """Parameters of the greedy base search (command line ``--base-step`` etc., or ``[planner.greedy]``).

    base_step [m] : initial grid radius d_j of every base.
    min_step [m] : floor of the step-size reduction.
    max_iterations : k_max per segment.
    turn_in_place : offer in-place turns as candidates.
    turn_angle [rad] : angle of those turns.
    refine : when µ stalls, halve every step (down to min_step) before stopping.
    mu_tol [N] : smallest increase of µ that counts as an improvement.
    chunk : combinations collision-checked at a time, best µ first.
    expansions : when µ is still <= 0 at a local maximum, retry with a grid 2x, 4x, ... wider
        (this many times) before stopping (not in the paper).
    sub_length [m] : a segment whose platform travel exceeds this is searched towards
        intermediate targets on the straight line p_i -> p_{i+1}, at most this far apart, one
        after the other (0: the paper's single target). Each intermediate placement must have
        µ > 0 at its target, which keeps the bases' path feasible for the platform in between.
    """

    base_step: float = 0.25
    min_step: float = 0.05
    max_iterations: int = 60
    turn_in_place: bool = True
    turn_angle: float = math.pi / 4
    refine: bool = True
    mu_tol: float = 1e-3
    chunk: int = 64
    sub_length: float = 0.5
    expansions: int = 2

    def __post_init__(self):
        from .errors import InputError
        if not (isinstance(self.sub_length, (int, float)) and math.isfinite(self.sub_length) and self.sub_length >= 0):
            raise InputError(f"greedy.sub_length: must be a finite number >= 0, got {self.sub_length!r}")
        for name in ("base_step", "min_step", "turn_angle", "mu_tol"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
                raise InputError(f"greedy.{name}: must be a finite number > 0, got {v!r}")
        if self.min_step > self.base_step:
            raise InputError(f"greedy.min_step ({self.min_step}) must be <= greedy.base_step ({self.base_step})")
        if isinstance(self.expansions, bool) or not isinstance(self.expansions, int) or self.expansions < 0:
            raise InputError(f"greedy.expansions: must be an integer >= 0, got {self.expansions!r}")
        for name in ("max_iterations", "chunk"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(f"greedy.{name}: must be an integer >= 1, got {v!r}")
        if not isinstance(self.turn_in_place, bool) or not isinstance(self.refine, bool):
            raise InputError("greedy.turn_in_place and greedy.refine must be true or false")


@dataclass
class BaseSearchResult:
    """Output of :func:`base_search` for one segment.

    keyframes : ndarray, shape (K, 4, 3) — base placement at each iteration (K-1 iterations).
    mu : ndarray, shape (K,) — µ at each iteration with the platform at p_{i+1} [N].
    step_sizes : ndarray, shape (K, 4) — d_j used at each iteration [m].
    candidates : list of K-1 lists of 4 arrays (s_j, 3) — each base's free candidates.
    step_reductions : int — how often a blocked base's step was reduced.
    refinements : int — how often the whole grid was refined after a stall.
    """

    keyframes: np.ndarray
    mu: np.ndarray
    step_sizes: np.ndarray
    candidates: list = field(default_factory=list)
    step_reductions: int = 0
    refinements: int = 0

    @property
    def iterations(self) -> int:
        return int(self.keyframes.shape[0] - 1)


def candidate_steps(pose: np.ndarray, step: float, *, turn_in_place: bool = True,
                    turn_angle: float = math.pi / 4) -> np.ndarray:
    """Candidate poses of one base for one iteration (stay first).

    Parameters
    ----------
    pose : array-like, shape (3,) — x [m], y [m], yaw [rad].
    step : float — grid radius d_j [m].

    Returns
    -------
    ndarray, shape (s, 3): stay, the 6 moves of :data:`_MOVES` (position at distance ``step``
    along ``yaw + direction``, heading ``yaw + turn``, so the motion is along the new heading),
    and, with ``turn_in_place``, the two turns ``yaw ± turn_angle`` on the spot.
    """
    x, y, th = (float(v) for v in pose)
    out = [(x, y, th)]
    for direction, turn in _MOVES:
        a = th + direction
        out.append((x + step * math.cos(a), y + step * math.sin(a), th + turn))
    if turn_in_place:
        out.append((x, y, th + turn_angle))
        out.append((x, y, th - turn_angle))
    arr = np.array(out)
    arr[:, 2] = (arr[:, 2] + math.pi) % (2 * math.pi) - math.pi
    return arr


def base_search(start: np.ndarray, target: np.ndarray, checker: CollisionChecker,
                params: GreedyParams = GreedyParams(), robot: Robot | None = None,
                cable_targets=(), anchor=None) -> BaseSearchResult:
    """Run Algorithm 1 for one segment.

    Parameters
    ----------
    start : array-like, shape (4, 3) — base placement at the start of the segment.
    target : array-like, shape (3,) — platform way-point p_{i+1} [m].
    checker : CollisionChecker of the scene.
    params : GreedyParams.
    robot : Robot, default the checker's.
    cable_targets : further platform positions (e.g. p_i) whose cables are counted like those to
        p_{i+1}, so the bases also keep the cables clear where the platform comes from.
    anchor : array-like (3,), optional — where the platform comes from. Until µ at the target is
        positive, a step is only taken if µ stays positive with the platform at the anchor or at
        the target, so that every placement on the way holds the platform somewhere on its
        path (the paper only looks at the target).

    Returns
    -------
    BaseSearchResult (its last keyframe is the best placement found; µ there may still be <= 0,
    the caller decides).
    """
    robot = robot or checker.robot
    cur = np.array(start, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    hit_targets = [target] + [np.asarray(q, dtype=np.float64) for q in cable_targets]
    steps = np.full(4, float(params.base_step))
    mu_cur = float(capacity_margin(cur, target, robot))
    hit_targets = np.array(hit_targets)
    hits_cur = int(sum(_cable_hits(checker, cur[j], hit_targets)[0] for j in range(4)))
    keyframes, mus, sizes, cands = [cur.copy()], [mu_cur], [steps.copy()], []
    anchor = None if anchor is None else np.asarray(anchor, dtype=np.float64)
    anchor_ok = anchor is not None and float(capacity_margin(cur, anchor, robot)) > 0.0
    reductions = refinements = expansions = 0
    for _ in range(params.max_iterations):
        per_base, per_hits = [], []
        for j in range(4):
            while True:
                c = candidate_steps(cur[j], steps[j], turn_in_place=params.turn_in_place, turn_angle=params.turn_angle)
                free = checker.swept_free_xy(np.broadcast_to(cur[j, :2], (c.shape[0], 2)), c[:, :2])
                free[0] = True                     # staying is always allowed
                moving = np.hypot(c[:, 0] - cur[j, 0], c[:, 1] - cur[j, 1]) > 0
                if free[moving].any() or steps[j] <= params.min_step * (1 + 1e-9):
                    break
                steps[j] = max(params.min_step, 0.5 * steps[j])
                reductions += 1
            per_base.append(c[free])
            per_hits.append(_cable_hits(checker, c[free], hit_targets))
        it_cands = [pb.copy() for pb in per_base]
        # every combination, scored in one call
        grids = np.meshgrid(*[np.arange(pb.shape[0]) for pb in per_base], indexing="ij")
        idx = np.stack([g.ravel() for g in grids], axis=1)                  # (C, 4)
        combos = np.stack([per_base[j][idx[:, j]] for j in range(4)], axis=1)   # (C, 4, 3)
        hits = sum(per_hits[j][idx[:, j]] for j in range(4))
        mu = combination_margins(per_base, target, robot).ravel()      # same order as idx
        if anchor is not None and mu_cur <= 0.0 and anchor_ok:
            mu_anchor = combination_margins(per_base, anchor, robot).ravel()
            admissible = (mu_anchor > 0.0) | (mu > 0.0)
        else:
            admissible = True
        # fewer cables through obstacles first (the cables at p_{i+1}), then larger µ
        better = ((hits < hits_cur) | ((hits == hits_cur) & (mu > mu_cur + params.mu_tol))) & admissible
        order = np.lexsort((-mu, hits))
        order = order[better[order]]
        chosen = None
        for s in range(0, order.size, params.chunk):
            sel = order[s:s + params.chunk]
            ok = checker.swept_violations(np.broadcast_to(cur[:, :2], (sel.size, 4, 2)), combos[sel, :, :2]) == 0
            if ok.any():
                chosen = sel[int(np.argmax(ok))]
                break
        if chosen is None:
            if params.refine and steps.max() > params.min_step * (1 + 1e-9):
                steps = np.maximum(params.min_step, 0.5 * steps)
                refinements += 1
                continue
            if mu_cur <= 0.0 and expansions < params.expansions:
                # still infeasible at a local maximum: look further (a wider grid) before giving up
                expansions += 1
                steps = np.full(4, params.base_step * 2.0 ** expansions)
                continue
            break
        if expansions and steps.max() > params.base_step:
            steps = np.full(4, float(params.base_step))
        cur = combos[chosen].copy()
        mu_cur = float(mu[chosen])
        hits_cur = int(hits[chosen])
        keyframes.append(cur.copy())
        mus.append(mu_cur)
        sizes.append(steps.copy())
        cands.append(it_cands)
    if hits_cur:
        mus[-1] = min(mus[-1], -float(hits_cur))   # a cable through an obstacle is not a solution
    return BaseSearchResult(np.array(keyframes), np.array(mus), np.array(sizes), cands, reductions, refinements)


def _cable_hits(checker: CollisionChecker, poses: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """How many of the platform positions ``targets`` (Q, 3) each pose (s, 3) of one base has its
    cable to passing through an obstacle -> int (s,)."""
    poses = np.atleast_2d(poses)
    b = np.repeat(poses[:, None, :], 4, axis=1)                         # (s, 4, 3)
    q = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    hit = checker.cable_violations(np.broadcast_to(b[None], (q.shape[0],) + b.shape),
                                   np.broadcast_to(q[:, None, :], (q.shape[0], b.shape[0], 3)))[..., 0]
    return hit.sum(axis=0).astype(np.int64)


def combination_margins(per_base: list[np.ndarray], target: np.ndarray, robot: Robot) -> np.ndarray:
    """µ of every combination of per-base candidate poses, exactly, without forming the combinations.

    Equal to ``capacity_margin(combos, target)`` on the s_0·s_1·s_2·s_3 combinations, but factorised:
    cable vectors and tipping caps depend on one base only, a facet normal on one pair, and each
    facet's signed distance splits into terms of the pair plus one other base
    (``statics`` module docstring), so the 4-D table is a broadcast sum of 3-D tables.

    Parameters
    ----------
    per_base : list of 4 arrays, shapes (s_j, 3) — candidate poses of base j.
    target : array-like, shape (3,) — platform position [m].

    Returns
    -------
    mu : ndarray, shape (s_0, s_1, s_2, s_3) [N]
    """
    from .statics import PARALLEL_TOL, capacity_margin, tension_caps_from_tipping
    target = np.asarray(target, dtype=np.float64)
    sizes = [c.shape[0] for c in per_base]
    allc = np.concatenate(per_base)
    d = allc[:, :2] - target[:2]
    d = np.concatenate([d, np.full((allc.shape[0], 1), robot.exit_height - target[2])], axis=1)
    length = np.linalg.norm(d, axis=1)
    u_all = d / np.where(length > 0, length, 1.0)[:, None]
    caps = tension_caps_from_tipping(np.repeat(allc[:, None, :], 4, axis=1),
                                     np.broadcast_to(target, (allc.shape[0], 3)), robot)[:, 0]
    tmin = robot.tension_min
    cuts = np.cumsum([0] + sizes)
    letters = "abcd"

    def on(arr, axis):                         # 1-D array of base `axis` -> broadcastable 4-D
        shape = [1, 1, 1, 1]
        shape[axis] = arr.shape[0]
        return arr.reshape(shape)

    us = [u_all[cuts[j]:cuts[j + 1]] for j in range(4)]
    span = [caps[cuts[j]:cuts[j + 1]] - tmin for j in range(4)]
    half = [on(0.5 * np.maximum(sp, 0.0), j) for j, sp in enumerate(span)]
    mid = [tmin + h for h in half]
    dx, dy, dz = robot.rws_half_width
    wp = robot.platform_weight
    mu = np.full(tuple(sizes), np.inf)
    any_valid = np.zeros(tuple(sizes), dtype=bool)
    for j, k, l, m in ((0, 1, 2, 3), (0, 2, 1, 3), (0, 3, 1, 2), (1, 2, 0, 3), (1, 3, 0, 2), (2, 3, 0, 1)):
        n = np.cross(us[j][:, None, :], us[k][None, :, :])             # (s_j, s_k, 3), j < k
        norm = np.sqrt(np.einsum("jkx,jkx->jk", n, n))
        valid = norm > PARALLEL_TOL
        n /= np.where(valid, norm, 1.0)[..., None]
        shape2 = [1, 1, 1, 1]
        shape2[j], shape2[k] = sizes[j], sizes[k]
        rest = (np.abs(n[..., 0]) * dx + np.abs(n[..., 1]) * dy + np.abs(n[..., 2]) * dz).reshape(shape2)
        z = (n[..., 2] * wp).reshape(shape2)
        valid4 = valid.reshape(shape2)
        out = {}
        for o in (l, m):
            sub = "".join(sorted(letters[j] + letters[k] + letters[o]))
            dot = np.einsum(f"{letters[j]}{letters[k]}x,{letters[o]}x->{sub}", n, us[o])
            out[o] = np.expand_dims(dot, axis=({l, m} - {o}).pop())
        s = (np.abs(out[l]) * half[l] + np.abs(out[m]) * half[m] - rest
             - np.abs(z - out[l] * mid[l] - out[m] * mid[m]))
        s = np.where(valid4, s, np.inf)
        np.minimum(mu, s, out=mu)
        any_valid |= valid4
    worst = np.minimum(np.minimum(on(span[0], 0), on(span[1], 1)), np.minimum(on(span[2], 2), on(span[3], 3)))
    worst = np.broadcast_to(worst, mu.shape)
    mu = np.where(worst < 0.0, np.minimum(mu, worst), mu)
    if not any_valid.all():                   # every cable parallel: defer to the general routine
        idx = np.argwhere(~any_valid)
        combos = np.stack([per_base[j][idx[:, j]] for j in range(4)], axis=1)
        mu[tuple(idx.T)] = capacity_margin(combos, np.broadcast_to(target, (idx.shape[0], 3)), robot)
    return mu
