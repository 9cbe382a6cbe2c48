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
from .motion import wrap_angle
from .options import GreedyParams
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
    arr[:, 2] = wrap_angle(arr[:, 2])
    return arr


def base_search(start: np.ndarray, target: np.ndarray, checker: CollisionChecker,
                params: GreedyParams = GreedyParams(), robot: Robot | None = None,
                cable_targets=(), anchor=None, floor: float = 0.0) -> BaseSearchResult:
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
        positive, a step is only taken if µ stays positive with the platform at the anchor, a
        third or two thirds of the way, or at the target, so that every placement on the way
        holds the platform somewhere on its path (the paper only looks at the target).
    floor : float [N] — the µ that "holds" and "positive" above mean (µ > floor): the threshold
        the caller plans with (0 in the paper).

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
    hits_cur = int(sum(2 * _cable_hits(checker, cur[j], hit_targets)[0] for j in range(4)))
    keyframes, mus, sizes, cands = [cur.copy()], [mu_cur], [steps.copy()], []

    def excess_of(b):
        return float(np.maximum(np.hypot(b[:, 0] - target[0], b[:, 1] - target[1]) - params.max_reach, 0.0).sum())

    anchor = None if anchor is None else np.asarray(anchor, dtype=np.float64)
    anchor_ok = anchor is not None and max(float(capacity_margin(cur, anchor + f * (target - anchor), robot))
                                           for f in (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0)) > floor
    reductions = refinements = expansions = 0
    for _ in range(params.max_iterations):
        per_base, per_excess = [], []
        for j in range(4):
            while True:
                c = candidate_steps(cur[j], steps[j], turn_in_place=params.turn_in_place, turn_angle=params.turn_angle)
                free = checker.swept_free_xy(np.broadcast_to(cur[j, :2], (c.shape[0], 2)), c[:, :2])
                # keep the robot compact: no step beyond max_reach from the target unless it comes closer
                dn = np.hypot(c[:, 0] - target[0], c[:, 1] - target[1])
                free &= (dn <= params.max_reach) | (dn <= math.hypot(cur[j, 0] - target[0], cur[j, 1] - target[1]))
                free[0] = True                     # staying is always allowed
                moving = np.hypot(c[:, 0] - cur[j, 0], c[:, 1] - cur[j, 1]) > 0
                if free[moving].any() or steps[j] <= params.min_step * (1 + 1e-9):
                    break
                steps[j] = max(params.min_step, 0.5 * steps[j])
                reductions += 1
            per_base.append(c[free])
            per_excess.append(np.maximum(dn[free] - params.max_reach, 0.0))
        # cables counted at the end of each move and half-way (thin posts between grid points),
        # every base's candidates in one call
        ends = np.concatenate(per_base)
        owner = np.repeat(np.arange(4), [pb.shape[0] for pb in per_base])
        half_way = ends.copy()
        half_way[:, :2] = 0.5 * (ends[:, :2] + cur[owner, :2])
        h = _cable_hits(checker, np.concatenate([ends, half_way]), hit_targets)
        h = h[:ends.shape[0]] + h[ends.shape[0]:]
        per_hits = np.split(h, np.cumsum([pb.shape[0] for pb in per_base])[:-1])
        it_cands = [pb.copy() for pb in per_base]
        # every combination, scored in one call
        grids = np.meshgrid(*[np.arange(pb.shape[0]) for pb in per_base], indexing="ij")
        idx = np.stack([g.ravel() for g in grids], axis=1)                  # (C, 4)
        combos = np.stack([per_base[j][idx[:, j]] for j in range(4)], axis=1)   # (C, 4, 3)
        hits = sum(per_hits[j][idx[:, j]] for j in range(4))
        excess = sum(per_excess[j][idx[:, j]] for j in range(4))
        mu = capacity_margin(combos, target, robot)
        lazy_anchor = anchor is not None and mu_cur <= floor and anchor_ok
        # fewer cables through obstacles first (the cables at p_{i+1}), then larger µ
        # lexicographic: fewer cables through obstacles, then bases pulled within reach, then µ
        ex_cur = excess_of(cur)
        closer = excess < ex_cur - 1e-9
        same = np.abs(excess - ex_cur) <= 1e-9
        better = (hits < hits_cur) | ((hits == hits_cur) & (closer | (same & (mu > mu_cur + params.mu_tol))))
        cand = np.flatnonzero(better)
        key = hits[cand] * 1e9 + np.round(excess[cand], 9) * 1e4 - mu[cand]
        chosen = None
        # best first, a chunk at a time: only the front of the order is ever needed
        if cand.size > params.chunk:
            front = np.argpartition(key, params.chunk - 1)[:params.chunk]
            rest = np.setdiff1d(np.arange(cand.size), front, assume_unique=True)
            chunks = [cand[front[np.argsort(key[front], kind="stable")]], None]
        else:
            chunks = [cand[np.argsort(key, kind="stable")]]
            rest = None
        k = 0
        while k < len(chunks):
            sel = chunks[k]
            if sel is None:        # the front failed: sort the rest and go on chunk by chunk
                rest_sorted = cand[rest[np.argsort(key[rest], kind="stable")]]
                chunks[k:k + 1] = [rest_sorted[i:i + params.chunk] for i in range(0, rest_sorted.size, params.chunk)]
                continue
            ok = checker.swept_violations(np.broadcast_to(cur[:, :2], (sel.size, 4, 2)), combos[sel, :, :2]) == 0
            if lazy_anchor and ok.any():
                # some platform position on the straight line anchor -> target must stay feasible,
                # at the placement and on the way there (turned half-way, turned, driven)
                on_line = [anchor + f * (target - anchor) for f in (0.0, 1.0 / 3.0, 2.0 / 3.0)] + [target]
                for pose in _move_poses(cur, combos[sel]) if params.hold_moves else [combos[sel]]:
                    adm = np.zeros(sel.size, dtype=bool)
                    for q in on_line:
                        adm |= capacity_margin(pose, q, robot) > floor
                    ok &= adm
            if ok.any():
                chosen = sel[int(np.argmax(ok))]
                break
            k += 1
        if chosen is None:
            if params.refine and steps.max() > params.min_step * (1 + 1e-9):
                steps = np.maximum(params.min_step, 0.5 * steps)
                refinements += 1
                continue
            if mu_cur <= floor and expansions < params.expansions:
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


def _move_poses(cur: np.ndarray, combos: np.ndarray, drive_step: float = 0.05) -> list:
    """Poses along the turn-then-drive motion from ``cur`` (4, 3) to each of ``combos`` (C, 4, 3):
    half-turned and turned, then along the drive at most ``drive_step`` [m] apart, arrived last
    -> list of arrays (C, 4, 3)."""
    dyaw = wrap_angle(combos[..., 2] - cur[None, :, 2])
    half = np.broadcast_to(cur, combos.shape).copy()
    half[..., 2] = cur[None, :, 2] + 0.5 * dyaw
    turned = half.copy()
    turned[..., 2] = combos[..., 2]
    dist = float(np.hypot(combos[..., 0] - cur[None, :, 0], combos[..., 1] - cur[None, :, 1]).max(initial=0.0))
    n = max(1, int(math.ceil(dist / drive_step - 1e-9)))
    out = [half, turned]
    for f in np.arange(1, n + 1) / n:
        pose = combos.copy()
        pose[..., :2] = cur[None, :, :2] + f * (combos[..., :2] - cur[None, :, :2])
        out.append(pose)
    return out


def _cable_hits(checker: CollisionChecker, poses: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """How many of the platform positions ``targets`` (Q, 3) each pose (s, 3) of one base has its
    cable to passing through an obstacle -> int (s,)."""
    poses = np.atleast_2d(poses)
    b = np.repeat(poses[:, None, :], 4, axis=1)                         # (s, 4, 3)
    q = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    hit = checker.cable_violations(np.broadcast_to(b[None], (q.shape[0],) + b.shape),
                                   np.broadcast_to(q[:, None, :], (q.shape[0], b.shape[0], 3)))[..., 0]
    return hit.sum(axis=0).astype(np.int64)


def geodesic_fields(checker: CollisionChecker, goals_xy, *, resolution: float = 0.05, cable_to=None) -> list:
    """Shortest-path distances [m] to each of ``goals_xy`` (k, 2) for a base centre, around the
    inflated obstacles.

    An 8-connected grid over the floor whose free nodes are the base centres allowed by
    ``checker.base_free_xy`` (and, with ``cable_to`` (3,), whose cable to that platform position
    clears every obstacle); distances by one ``scipy.sparse.csgraph.dijkstra`` call.

    A goal whose nearest node is blocked (a slot squeezed between obstacles) is measured from the
    free node nearest to it.

    Returns
    -------
    list of k callables ``f(xy (..., 2)) -> (...)`` — the distance at the nearest grid node plus the
    offset to it, ``inf`` where blocked or unreachable.
    """
    from scipy.sparse.csgraph import dijkstra

    from .waypoints import grid_graph

    xmin, ymin, xmax, ymax = checker.bounds
    xs = np.arange(xmin, xmax + 1e-9, resolution)
    ys = np.arange(ymin, ymax + 1e-9, resolution)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    free = checker.base_free_xy(np.stack([gx, gy], axis=-1))
    if cable_to is not None:
        nodes = np.flatnonzero(free.ravel())
        poses = np.zeros((nodes.size, 3))
        poses[:, 0], poses[:, 1] = gx.ravel()[nodes], gy.ravel()[nodes]
        hit = _cable_hits(checker, poses, np.asarray(cable_to, dtype=np.float64)[None]) > 0
        free.ravel()[nodes[hit]] = False
    nx, ny = gx.shape
    ids = np.arange(nx * ny).reshape(nx, ny)
    graph = grid_graph(free, resolution)
    goals = np.atleast_2d(np.asarray(goals_xy, dtype=np.float64))
    # each goal from the free node nearest to it (the one it rounds to can be blocked: a goal in a
    # narrow gap, which would leave the whole field at inf)
    fi, fj = np.nonzero(free)
    sources = np.zeros(goals.shape[0], dtype=int)          # no free node at all: every distance is inf below
    if fi.size:
        for n, g in enumerate(goals):
            k = int(np.argmin(np.hypot(gx[fi, fj] - g[0], gy[fi, fj] - g[1])))
            sources[n] = ids[fi[k], fj[k]]
    dists = dijkstra(graph, indices=sources).reshape(-1, nx, ny)
    dists[:, ~free] = np.inf

    def make(dist):
        def field(xy):
            xy = np.asarray(xy, dtype=np.float64)
            i = np.clip(np.round((xy[..., 0] - xmin) / resolution).astype(int), 0, nx - 1)
            j = np.clip(np.round((xy[..., 1] - ymin) / resolution).astype(int), 0, ny - 1)
            return dist[i, j] + np.hypot(xy[..., 0] - gx[i, j], xy[..., 1] - gy[i, j])
        return field

    return [make(d) for d in dists]


def approach_search(start: np.ndarray, goal: np.ndarray, target: np.ndarray, checker: CollisionChecker,
                    params: GreedyParams = GreedyParams(), anchor=None, *, hold: bool = False,
                    floor: float = 0.0) -> BaseSearchResult:
    """Drive the bases towards a known good placement ``goal`` for ``target`` (a fallback of Algorithm 1).

    When the µ climb stalls with µ <= 0 at p_{i+1} (a local maximum: a base would have to go
    around an obstacle first), the bases instead descend the sum of their shortest-path
    distances to the slots of ``goal`` (assigned to minimise that sum), on the same candidate
    grid and with the same collision rules, keeping µ > 0 with the platform at ``anchor`` or at
    ``target`` on the way; they stop as soon as µ at ``target`` is positive.

    With ``hold`` the platform stays at ``target`` the whole time: every placement on the way must
    hold it (µ > 0, every collision rule including the cables), the distances are measured on
    the floor where a base's cable to ``target`` is free, and the bases go all the way to the
    slots of ``goal`` (as close as the grid gets), then turn to its headings if that is free.
    ``floor`` [N]: the µ that "holds" and "positive" mean here (µ > floor), 0 by default.

    Returns
    -------
    BaseSearchResult (keyframes of the approach; µ at ``target`` per keyframe).
    """
    from itertools import permutations

    robot = checker.robot
    cur = np.array(start, dtype=np.float64)
    goal = np.asarray(goal, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    fields = geodesic_fields(checker, goal[:, :2], cable_to=target if hold else None)
    cost = np.array([[float(fields[k](cur[j, :2])) for k in range(4)] for j in range(4)])
    perm = min(permutations(range(4)), key=lambda p: sum(cost[j, p[j]] for j in range(4)))
    field_of = [fields[perm[j]] for j in range(4)]
    anchor = None if anchor is None else np.asarray(anchor, dtype=np.float64)
    anchor_ok = anchor is not None and float(capacity_margin(cur, anchor, robot)) > floor
    mu_cur = float(capacity_margin(cur, target, robot))
    d_cur = sum(float(field_of[j](cur[j, :2])) for j in range(4))
    steps = np.full(4, float(params.base_step))
    keyframes, mus, sizes, cands = [cur.copy()], [mu_cur], [steps.copy()], []
    tq = target[None, :]

    def done(b):
        if hold:
            return False
        return (float(capacity_margin(b, target, robot)) > floor
                and not any(_cable_hits(checker, b[j], tq)[0] for j in range(4)))

    for _ in range(4 * params.max_iterations):
        if done(cur):
            break
        per_base, per_d = [], []
        for j in range(4):
            c = candidate_steps(cur[j], steps[j], turn_in_place=False)
            free = checker.swept_free_xy(np.broadcast_to(cur[j, :2], (c.shape[0], 2)), c[:, :2])
            free[0] = True
            per_base.append(c[free])
            per_d.append(field_of[j](c[free][:, :2]))
        grids = np.meshgrid(*[np.arange(pb.shape[0]) for pb in per_base], indexing="ij")
        idx = np.stack([g.ravel() for g in grids], axis=1)
        combos = np.stack([per_base[j][idx[:, j]] for j in range(4)], axis=1)
        dsum = sum(per_d[j][idx[:, j]] for j in range(4))
        ok = dsum < d_cur - 1e-6
        if hold:
            # the motion between keyframes too: turn in place (half-way and done), then drive (half-way, done)
            for pose in _move_poses(cur, combos):
                ok &= capacity_margin(pose, target, robot) > floor
        elif anchor is not None and anchor_ok:
            ok &= (capacity_margin(combos, anchor, robot) > floor) | (capacity_margin(combos, target, robot) > floor)
        order = np.argsort(np.where(ok, dsum, np.inf), kind="stable")
        order = order[ok[order]]
        chosen = None
        for s0 in range(0, order.size, params.chunk):
            sel = order[s0:s0 + params.chunk]
            good = checker.swept_violations(np.broadcast_to(cur[:, :2], (sel.size, 4, 2)), combos[sel, :, :2]) == 0
            if hold:
                for pose in _move_poses(cur, combos[sel])[2:]:
                    good &= checker.violations(pose, np.broadcast_to(target, (sel.size, 3))) == 0
            if good.any():
                chosen = sel[int(np.argmax(good))]
                break
        if chosen is None:
            if steps.max() > params.min_step * (1 + 1e-9):
                steps = np.maximum(params.min_step, 0.5 * steps)
                continue
            break
        cur = combos[chosen].copy()
        d_cur = float(dsum[chosen])
        mu_cur = float(capacity_margin(cur, target, robot))
        keyframes.append(cur.copy())
        mus.append(mu_cur)
        sizes.append(steps.copy())
        cands.append([pb.copy() for pb in per_base])
    if hold:
        slots = goal[list(perm)]
        turned = cur.copy()
        turned[:, 2] = slots[:, 2]
        poses = np.concatenate(_move_poses(cur, turned[None]))
        if ((capacity_margin(poses, target, robot) > floor).all()
                and (checker.violations(poses, np.broadcast_to(target, (poses.shape[0], 3))) == 0).all()):
            keyframes.append(turned)
            mus.append(float(capacity_margin(turned, target, robot)))
            sizes.append(steps.copy())
            cands.append([turned[j:j + 1].copy() for j in range(4)])
    return BaseSearchResult(np.array(keyframes), np.array(mus), np.array(sizes), cands, 0, 0)
