"""The planning pipeline shared by both planners.

Per way-point pair (i, i+1):

1. base search — the greedy grid search (:mod:`.greedy`, Algorithm 1) or the OMPL sampling
   planner (:mod:`.sampling`), from the bases' current placement;
2. smoothing — :mod:`.smoothing` (B-splines, re-checked, repaired);
3. platform path — :mod:`.platform_path` (Algorithm 2, guaranteed to arrive) for the greedy
   planner; the sampling planner's own platform path otherwise;
then the whole plan goes through the validation gate (:mod:`.validation`). A plan that fails the
gate raises :class:`~mcdpr_ompl.errors.PlanningFailed`; it is never returned as a plan.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Callable

import numpy as np

from .errors import InputError, PlanningFailed
from .geometry import CollisionChecker, describe
from .greedy import BaseSearchResult, approach_search, base_search
from .placement import best_placement, match_slots, segment_placement
from .planfile import FORMAT
from .options import GreedyParams, PlanOptions
from .platform_path import coordinate, platform_path, samples_needed, straight_curve
from .scene import Scene
from .smoothing import RawPath, densify, repair_headings, smooth_path, turn_then_drive
from .statics import capacity_margin
from .motion import BASE_SPACING, HEADING_TOLERANCE_DEG, PLATFORM_SPACING, base_steps, heading_errors, wrap_angle
from .validation import validate_samples

__all__ = ["PlanOptions", "plan_scene", "initial_placement"]

Progress = Callable[[str, int, int], None]


def initial_placement(scene: Scene, checker: CollisionChecker, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """The scene's ``[start]`` placement, or the best placement found for the first way-point."""
    p0 = scene.waypoint_array[0]
    if scene.start is not None:
        start = np.asarray(scene.start, dtype=np.float64)
        return start, float(capacity_margin(start, p0, checker.robot))
    best, mu = best_placement(checker, p0, rng)
    if best is None or mu <= 0:
        raise PlanningFailed(
            f"no wrench-feasible, collision-free initial base placement found for way-point 0 "
            f"(best µ {mu:.2f} N)", segment=0, reason="initial placement")
    return best, mu


def _hold_still(bases: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Bases that do not translate between samples keep their position exactly.

    Spline evaluation leaves ~1e-15 m of drift on parked bases; a verifier that only accepts an
    exactly zero translation as "turning in place" would read a direction of motion into it.
    Every run of steps shorter than ``tol`` [m] whose total displacement is also below ``tol`` is
    set to the position at its start; a run that adds up to more (the slow start of a real
    motion) is kept as it is, so no sub-``tol`` motion is ever gathered into one jump.
    (T, 4, 3) -> same.
    """
    out = bases.copy()
    step = base_steps(bases)      # (T-1, 4)
    for j in range(bases.shape[1]):
        small = np.concatenate([[False], step[:, j] < tol, [False]])
        edges = np.flatnonzero(np.diff(small.astype(np.int8)))
        for a, b in zip(edges[::2], edges[1::2]):       # steps a .. b-1 are small: samples a .. b
            if math.hypot(*(bases[b, j, :2] - bases[a, j, :2])) < tol:
                out[a + 1:b + 1, j, :2] = bases[a, j, :2]
    return out


def path_lengths(bases: np.ndarray, plat: np.ndarray) -> tuple[np.ndarray, float]:
    """Per-base planar path lengths (4,) and the platform's 3-D path length [m]."""
    lb = base_steps(bases).sum(axis=0)
    lp = float(np.linalg.norm(np.diff(plat, axis=0), axis=1).sum())
    return lb, lp


def _greedy_history(res: BaseSearchResult) -> dict:
    return {
        "mu": res.mu,
        "bases": res.keyframes,
        "step_sizes": res.step_sizes,
        "step_reductions": res.step_reductions,
        "refinements": res.refinements,
        "candidates": [[c[:, :2] for c in it] for it in res.candidates],
    }


def _merge_searches(parts: list[BaseSearchResult]) -> BaseSearchResult:
    """One search record from the consecutive searches towards a segment's intermediate targets."""
    if len(parts) == 1:
        return parts[0]
    kf = [parts[0].keyframes] + [p.keyframes[1:] for p in parts[1:]]
    mu = [parts[0].mu] + [p.mu[1:] for p in parts[1:]]
    st = [parts[0].step_sizes] + [p.step_sizes[1:] for p in parts[1:]]
    return BaseSearchResult(np.concatenate(kf), np.concatenate(mu), np.concatenate(st),
                            [c for p in parts for c in p.candidates],
                            sum(p.step_reductions for p in parts), sum(p.refinements for p in parts))


def _segment_problem(bases, plat, mu, checker, mu_min) -> str | None:
    """The first of the gate's sample rules that the segment breaks, or None: collision-free
    samples with µ > mu_min, free straight moves between samples, differential-drive motion and
    the sample spacing."""
    if base_steps(bases).max(initial=0.0) > BASE_SPACING:
        return f"a base moves more than {BASE_SPACING} m between samples"
    if np.linalg.norm(np.diff(plat, axis=0), axis=1).max(initial=0.0) > PLATFORM_SPACING:
        return f"the platform moves more than {PLATFORM_SPACING} m between samples"
    bad = np.flatnonzero(mu <= mu_min)
    if bad.size:
        return f"µ <= {mu_min} N at {bad.size} samples (min {mu.min():.2f} N)"
    mask = checker.violations(bases, plat)
    if mask.any():
        return "collision: " + ", ".join(describe(int(np.bitwise_or.reduce(mask))))
    if checker.swept_violations(bases[:-1, :, :2], bases[1:, :, :2]).any():
        return "collision: a base's straight move between samples"
    err = heading_errors(bases)[0].max(initial=0.0)
    if err > HEADING_TOLERANCE_DEG:
        return f"a base moves {err:.1f}° off its heading (differential drive allows {HEADING_TOLERANCE_DEG}°)"
    return None


def _segment_ok(bases, plat, mu, checker, mu_min) -> bool:
    """The segment passes the gate's sample rules (:func:`_segment_problem`)."""
    return _segment_problem(bases, plat, mu, checker, mu_min) is None


def _greedy_variants(gp: GreedyParams) -> list[GreedyParams]:
    """The user's parameters first, then variants tried when a local search gets stuck."""
    out = [gp]
    if gp.sub_length > 0:
        out.append(replace(gp, sub_length=gp.sub_length / 2))
    out.append(replace(gp, base_step=max(gp.min_step, gp.base_step * 0.6)))
    out.append(replace(gp, turn_angle=math.pi / 2))
    out.append(replace(gp, base_step=gp.base_step * 1.4))
    out.append(replace(gp, sub_length=0.0))
    out.append(replace(gp, base_step=gp.base_step * 2, expansions=gp.expansions + 1))
    return out


def _greedy_segment(i, start, p0, p1, checker, opts: PlanOptions, clock):
    first_error = None
    t_failed = 0.0
    variants = _greedy_variants(opts.greedy)
    # the user's parameters and the finer sub-targets first; then the relay (bases re-placed around
    # pieces of the line while the platform is held); then the other climb variants (measured: the
    # same 80 of 100 random scenes solved either way, warehouse_posts 9.8 -> 5.3 s); the slower
    # coordination against Algorithm 2's own curve last
    plans = ([(gp, False) for gp in variants[:2]] + [(variants[0], "relay")] + [(gp, False) for gp in variants[2:]]
             + [(variants[0], True)])
    for attempt, (gp, mode) in enumerate(plans):
        t0 = clock()
        try:
            if mode == "relay":
                b, p, m, info, times = _best_relay(i, start, p0, p1, checker, replace(opts, greedy=gp), clock)
            else:
                b, p, m, info, times = _greedy_segment_once(i, start, p0, p1, checker, replace(opts, greedy=gp),
                                                            clock, allow_coordination=mode)
        except PlanningFailed as exc:
            first_error = first_error or exc
            t_failed += clock() - t0
            continue
        info["attempt"] = attempt
        info["params"] = {"base_step": gp.base_step, "sub_length": gp.sub_length, "expansions": gp.expansions,
                          "turn_angle": gp.turn_angle}
        times["failed_attempts"] = t_failed
        return b, p, m, info, times
    raise first_error


#: Piece lengths [m] of the relay fallback (:func:`_greedy_relay`); the relay of largest µ min is kept.
RELAY_PIECES = (1.0, 0.5)


def _best_relay(i, start, p0, p1, checker, opts: PlanOptions, clock):
    """:func:`_greedy_relay` with every piece length of :data:`RELAY_PIECES`; the relay of largest µ min."""
    best, first_error = None, None
    for piece in RELAY_PIECES:
        try:
            out = _greedy_relay(i, start, p0, p1, checker, opts, clock, piece)
        except PlanningFailed as exc:
            first_error = first_error or exc
            continue
        if best is None or out[2].min() > best[2].min():
            best = out
    if best is None:
        raise first_error
    return best


def _greedy_relay(i, start, p0, p1, checker, opts: PlanOptions, clock, piece: float):
    """Relay fallback of the greedy planner (not in the paper): bases and platform move in turn.

    The line p_i -> p_{i+1} is cut into pieces at most ``piece`` long. For each piece, a placement
    that holds the platform along the whole piece is sampled (:func:`~.placement.segment_placement`,
    the one nearest the bases among the good ones); the bases drive there on the greedy grid
    while the platform waits at the start of the piece (:func:`~.greedy.approach_search` with
    ``hold``: every placement on the way holds it, cables included), then the platform moves
    along the piece in a straight line while the bases stand still. Slower motion, but it does
    not depend on the climb towards p_{i+1} finding a path the platform can follow.
    """
    t0 = clock()
    dist = float(np.linalg.norm(p1 - p0))
    n = max(1, int(math.ceil(dist / piece - 1e-9)))
    pts = p0 + np.linspace(0.0, 1.0, n + 1)[:, None] * (p1 - p0)
    rng = np.random.default_rng(opts.seed + 7919 * (i + 1))
    gp = opts.greedy
    parts, holds = [], []
    cur = start
    for k in range(n):
        goal, m = segment_placement(checker, pts[k], pts[k + 1], rng, near=cur)
        if goal is None or m <= opts.mu_min:
            raise PlanningFailed(f"segment {i} (way-point {i} -> {i + 1}): no placement holds the platform between "
                                 f"{np.round(pts[k], 3).tolist()} and {np.round(pts[k + 1], 3).tolist()}",
                                 segment=i, reason="no placement for a piece of the line")
        ap = approach_search(cur, goal, pts[k], checker, gp, anchor=pts[k], hold=True)
        parts.append(ap)
        holds.append(ap.keyframes)
        cur = ap.keyframes[-1]
    t1 = clock()
    res = _merge_searches(parts)
    bases_out, plat_out = [start[None]], [p0[None]]
    for k, kf in enumerate(holds):
        raw = turn_then_drive(kf)
        raw.platform = np.broadcast_to(pts[k], (raw.samples.shape[0], 3)).copy()
        sp = smooth_path(raw, checker, enabled=opts.smoothing.enabled, check_platform=True, mu_min=opts.mu_min)
        park = sp.bases[-1]
        m_line = max(2, int(math.ceil(float(np.linalg.norm(pts[k + 1] - pts[k])) / opts.platform.step - 1e-9)) + 1)
        line = pts[k] + np.linspace(0.0, 1.0, m_line)[:, None] * (pts[k + 1] - pts[k])
        bases_out += [sp.bases[1:], np.broadcast_to(park, (m_line - 1, 4, 3))]
        plat_out += [np.broadcast_to(pts[k], (sp.bases.shape[0] - 1, 3)), line[1:]]
    bases = np.concatenate(bases_out)
    plat = np.concatenate(plat_out)
    plat[-1] = p1
    mu = capacity_margin(bases, plat, checker.robot)
    t2 = clock()
    why = _segment_problem(bases, plat, mu, checker, opts.mu_min)
    if why:
        raise PlanningFailed(f"segment {i} (way-point {i} -> {i + 1}): relay of the bases failed: {why}",
                             segment=i, reason=why)
    info = {
        "from": i, "to": i + 1,
        "iterations": res.iterations,
        "mu_before": float(capacity_margin(start, p1, checker.robot)),
        "mu_after": float(capacity_margin(bases[-1], p1, checker.robot)),
        "step_reductions": res.step_reductions,
        "refinements": res.refinements,
        "relay_pieces": n,
        "platform_coordinated": False,
        "history": _greedy_history(res),
    }
    times = {"base_search": t1 - t0, "smoothing": t2 - t1, "platform_path": 0.0}
    return bases, plat, mu, info, times


def _greedy_segment_once(i, start, p0, p1, checker, opts: PlanOptions, clock, allow_coordination=True):
    t0 = clock()
    dist = float(np.linalg.norm(p1 - p0))
    n_sub = max(1, int(math.ceil(dist / opts.greedy.sub_length - 1e-9))) if opts.greedy.sub_length > 0 else 1
    parts = []
    cur = start
    q_prev = p0                      # the last target the bases were placed for
    for k in range(1, n_sub + 1):
        q = p1 if k == n_sub else p0 + (p1 - p0) * (k / n_sub)
        r = base_search(cur, q, checker, opts.greedy, cable_targets=(q_prev, 0.5 * (q_prev + q)), anchor=q_prev)
        if r.mu[-1] <= opts.mu_min and k < n_sub:
            continue          # an intermediate target is only a guide: head for the next one
        if r.mu[-1] <= opts.mu_min and opts.greedy.approach:
            goal, _ = best_placement(checker, q, np.random.default_rng(opts.seed + i), n=3000, refine=False)
            if goal is not None:
                ap = approach_search(r.keyframes[-1], goal, q, checker, opts.greedy, anchor=q_prev)
                r2 = base_search(ap.keyframes[-1], q, checker, opts.greedy, cable_targets=(q_prev,), anchor=q_prev)
                if r2.mu[-1] > opts.mu_min:
                    parts.extend([r, ap])
                    r = r2
        parts.append(r)
        q_prev = q
        if r.mu[-1] <= opts.mu_min:
            where = f"way-point {i + 1}" if k == n_sub else f"intermediate target {k}/{n_sub} towards way-point {i + 1}"
            raise PlanningFailed(
                f"segment {i}: µ stayed at {r.mu[-1]:.2f} N after {sum(x.iterations for x in parts)} iterations at {where} "
                f"(the greedy base search found no wrench-feasible, collision-free placement; it is a local method)",
                segment=i, reason=f"µ stayed at {r.mu[-1]:.2f} N after {r.iterations} iterations")
        cur = r.keyframes[-1]
    res = _merge_searches(parts)
    t1 = clock()
    raw = turn_then_drive(res.keyframes)
    t_smooth = t_plat = 0.0
    last = None
    coordinated = False
    for smooth in ([True, False] if opts.smoothing.enabled else [False]):
        ta = clock()
        sp = smooth_path(raw, checker, enabled=smooth)
        bases, _ = densify(sp.bases, None, samples_needed(p0, p1, opts.platform))
        tb = clock()
        pp = platform_path(bases, p0, p1, checker, opts.platform)
        ok = _segment_ok(bases, pp.platform, pp.mu, checker, opts.mu_min)
        if not ok:
            # safe fallback: re-time the bases against the straight platform line
            # (bottleneck dynamic programming), then Algorithm 2 at every sample, then
            # re-time against Algorithm 2's own curve
            tries = [lambda: coordinate(sp.bases, straight_curve(p0, p1, opts.platform.step), checker),
                     lambda: platform_path(bases, p0, p1, checker, opts.platform, stride=1)]
            if allow_coordination:
                tries.append(lambda: coordinate(sp.bases, pp.platform, checker))
            for attempt in tries:
                co = attempt()
                if co is None:
                    continue
                cb = getattr(co, "bases", bases)
                if _segment_ok(cb, co.platform, co.mu, checker, opts.mu_min):
                    coordinated = hasattr(co, "bases")
                    bases, pp, ok = cb, co, True
                    break
        tc = clock()
        t_smooth += tb - ta
        t_plat += tc - tb
        last = (sp, bases, pp)
        if ok:
            break
    else:
        sp, bases, pp = last
        why = _segment_problem(bases, pp.platform, pp.mu, checker, opts.mu_min)
        raise PlanningFailed(f"segment {i} (way-point {i} -> {i + 1}): platform path failed: {why}",
                             segment=i, reason=why)
    info = {
        "from": i, "to": i + 1,
        "iterations": res.iterations,
        "mu_before": float(capacity_margin(start, p1, checker.robot)), "mu_after": float(res.mu[-1]),
        "step_reductions": res.step_reductions,
        "refinements": res.refinements,
        "smoothed_spans": int(sp.smoothed_spans.sum()), "spans": int(sp.smoothed_spans.size),
        "smoothing_repairs": sp.repairs,
        "platform_blocked_samples": pp.blocked,
        "platform_coordinated": coordinated,
        "history": _greedy_history(res),
    }
    times = {"base_search": t1 - t0, "smoothing": t_smooth, "platform_path": t_plat}
    return bases, pp.platform, pp.mu, info, times


#: Extra base clearance inside the sampling planner's validity checker [m]: states are at most
#: 0.05 m apart per base, and a 5 mm margin makes the straight moves between checked states
#: collision-free too (along a chord the distance stays >= sqrt(d^2 - 0.05^2/4)).
OMPL_BASE_MARGIN = 0.005


def _keyframes_every(bases: np.ndarray, spacing: float) -> np.ndarray:
    """Indices of samples roughly ``spacing`` metres of base travel apart (first and last kept)."""
    step = base_steps(bases).max(axis=1)
    travel = np.concatenate([[0.0], np.cumsum(step)])
    marks = np.floor(travel / spacing)
    idx = np.flatnonzero(np.diff(marks) > 0) + 1
    return np.unique(np.concatenate([[0], idx, [bases.shape[0] - 1]]))


def _ompl_targets(scene, p0, p1, sub_length):
    """Intermediate platform targets for the sampling planner, along the clearance route."""
    if sub_length <= 0:
        return [np.asarray(p1, float)]
    from .waypoints import clearance_route
    try:
        route = clearance_route(scene, p0, p1)
    except PlanningFailed:
        return [np.asarray(p1, float)]
    seg = np.linalg.norm(np.diff(route, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(1, int(math.ceil(s[-1] / sub_length - 1e-9)))
    out = []
    for k in range(1, n):
        m = s[-1] * k / n
        out.append(np.array([np.interp(m, s, route[:, 0]), np.interp(m, s, route[:, 1]),
                             p0[2] + (p1[2] - p0[2]) * m / s[-1]]))
    return out + [np.asarray(p1, float)]


def _ompl_segment(i, start, p0, p1, checker, opts: PlanOptions, clock, strict: CollisionChecker, scene):
    """The sampling planner on one segment; a failed attempt is retried with the next seeds."""
    o = opts.ompl
    t0 = clock()
    first = None
    cap = math.inf if o.time_limit is None else float(o.time_limit)
    for attempt in range(max(1, int(o.attempts))):
        left = cap - (clock() - t0)
        if left <= 0.05:
            break
        try:
            out = _ompl_segment_once(i, start, p0, p1, checker, opts, clock, strict, scene, attempt, left)
        except PlanningFailed as exc:
            first = first or exc
            continue
        out[3]["attempt"] = attempt
        return out
    raise first or PlanningFailed(f"segment {i} (way-point {i} -> {i + 1}): time limit of "
                                  f"{cap:.1f} s used up", segment=i, reason="time limit")


#: Ranking of the sampling planner's goal placements: one newton of µ along the straight move
#: to a placement is worth this much less base travel [m/N].
GOAL_MU_WORTH = 0.1


def _straight_misses(goals, bases, p_from, p_to, valid_batch, mu_batch, n: int = 8):
    """How many of ``n`` interior states of the straight move (bases -> each goal placement,
    platform p_from -> p_to, all linear) are invalid -> int (k,), and the smallest µ over them
    -> (k,) [N]. Headings interpolate along the shortest turn; this only ranks goals, the
    planner checks its own motions."""
    k = goals.shape[0]
    if k == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    f = (np.arange(1, n + 1) / (n + 1))[:, None, None, None]                     # (n, 1, 1, 1)
    b0 = np.broadcast_to(np.asarray(bases, float), goals.shape)
    dyaw = wrap_angle(goals[..., 2] - b0[..., 2])
    inter = b0[None] + f * (goals - b0)[None]
    inter[..., 2] = b0[None, ..., 2] + f[..., 0] * dyaw[None]                     # (n, k, 4, 3)
    plat = np.asarray(p_from, float) + f[:, :, 0, 0, None] * (np.asarray(p_to, float) - np.asarray(p_from, float))
    plat = np.broadcast_to(plat, (n, k, 3))
    ib, ip = inter.reshape(-1, 4, 3), plat.reshape(-1, 3)
    ok = np.asarray(valid_batch(ib, ip), dtype=bool).reshape(n, k)
    mu = np.asarray(mu_batch(ib, ip), dtype=np.float64).reshape(n, k)
    return (~ok).sum(axis=0), mu.min(axis=0)


def _ompl_segment_once(i, start, p0, p1, checker, opts: PlanOptions, clock, strict: CollisionChecker, scene,
                       attempt: int, time_limit: float):
    from . import sampling  # the only module that imports ompl
    from .placement import valid_placements
    robot = checker.robot
    o = opts.ompl
    mu_min = opts.mu_min

    # the planner asks for validity and then µ of the same states: compute µ once
    last = {"b": None, "p": None, "mu": None}

    def mu_batch(b, p):
        if b is last["b"] and p is last["p"]:
            return last["mu"]
        return capacity_margin(b, p, robot)

    def valid_batch(b, p):
        mu = capacity_margin(b, p, robot)
        last.update(b=b, p=p, mu=mu)
        return (strict.violations(b, p) == 0) & (mu > mu_min)

    H = robot.exit_height
    targets = _ompl_targets(scene, np.asarray(p0, float), np.asarray(p1, float), o.sub_length)
    t0 = clock()
    deadline = t0 + time_limit
    cur_b, cur_p = np.asarray(start, float), np.asarray(p0, float)
    parts_b, parts_p, stats_list = [cur_b[None]], [cur_p[None]], []
    queue = [(np.asarray(q, float), 0) for q in targets]      # (target, times halved)
    k = -1
    while queue:
        q, depth = queue[0]
        k += 1

        def goal_sampler(g, n, q=q, near=cur_b, from_p=cur_p):
            # valid placements for q, taken up in the order nearest the bases. Fewest invalid
            # states on the straight move from the bases first (platform moving along: the same
            # side of every post for each cable), then the shortest move, each newton of µ along
            # it counting as GOAL_MU_WORTH metres less
            found, _ = valid_placements(strict, q, g, n=max(2000, 100 * n), mu_min=mu_min, aim=True)
            found, moved = match_slots(found, near)
            misses, worst = _straight_misses(found, near, from_p, q, valid_batch, mu_batch)
            return found[np.lexsort((moved - GOAL_MU_WORTH * np.minimum(worst, 10.0), misses))[:n]]

        z_lo = max(0.05, min(cur_p[2], q[2]) - 0.3)
        z_hi = min(H - 0.05, max(cur_p[2], q[2]) + 0.2)
        # sample where the robot can be useful: a box around the sub-problem and the bases
        pts = np.vstack([cur_p[:2], q[:2], cur_b[:, :2]])
        margin = o.region_margin
        fx0, fy0, fx1, fy1 = checker.bounds
        lo = np.minimum(pts.min(axis=0) - margin, pts.min(axis=0) - robot.base_radius)
        hi = np.maximum(pts.max(axis=0) + margin, pts.max(axis=0) + robot.base_radius)
        region = (max(fx0, lo[0]), max(fy0, lo[1]), min(fx1, hi[0]), min(fy1, hi[1]))
        problem = sampling.SegmentProblem(robot=robot, bounds=region, start_bases=cur_b, start_platform=cur_p,
                                          goal_platform=q, z_range=(z_lo, z_hi), valid_batch=valid_batch,
                                          mu_batch=mu_batch, goal_bases_sampler=goal_sampler)
        remaining = deadline - clock()
        if remaining <= 0.05:
            raise PlanningFailed(f"segment {i} (way-point {i} -> {i + 1}): time limit used up after {len(stats_list)} "
                                 f"sub-problems, {len(queue)} left", segment=i, reason="time limit")
        try:
            res = sampling.plan_segment(problem, planner=o.planner, base_model=o.base_model,
                                        turning_radius=o.turning_radius, objective=o.objective,
                                        time_limit=remaining if math.isfinite(remaining) else None,
                                        iterations=o.iterations, simplify=o.simplify,
                                        seed=(int(opts.seed) + 1000 * i + 100 * attempt + k) % (2**32 - 1),
                                        mu_min=mu_min,
                                        goal_tolerance=o.goal_tolerance, debug=o.debug,
                                        improve_rounds=o.improve_rounds, direct=o.direct)
        except PlanningFailed as exc:
            if depth < o.splits:
                # a sub-problem too hard for the budget: aim half-way first
                queue.insert(0, (0.5 * (cur_p + q), depth + 1))
                queue[1] = (q, depth + 1)
                continue
            where = f"way-point {i + 1}" if len(queue) == 1 else f"an intermediate target ({len(queue) - 1} more after it)"
            raise PlanningFailed(f"segment {i} (way-point {i} -> {i + 1}), towards {where}: {exc}", segment=i,
                                 reason=getattr(exc, "reason", str(exc))) from None
        b = res.bases.copy()
        b[:, :, 2] = wrap_angle(b[:, :, 2])
        parts_b.append(b[1:])
        parts_p.append(res.platform[1:])
        stats_list.append(res.stats)
        cur_b, cur_p = b[-1], res.platform[-1]
        queue.pop(0)
    t1 = clock()
    bases, platform = repair_headings(np.concatenate(parts_b), np.concatenate(parts_p))
    raw = RawPath(bases, _keyframes_every(bases, 0.3), platform)
    sp = smooth_path(raw, checker, enabled=opts.smoothing.enabled, check_platform=True, mu_min=mu_min)
    b, plat = sp.bases, sp.platform
    mu = capacity_margin(b, plat, robot)
    if not _segment_ok(b, plat, mu, checker, mu_min) and opts.smoothing.enabled:
        sp = smooth_path(raw, checker, enabled=False, check_platform=True)
        b, plat = sp.bases, sp.platform
        mu = capacity_margin(b, plat, robot)
    t2 = clock()
    why = _segment_problem(b, plat, mu, checker, mu_min)
    if why:
        raise PlanningFailed(f"segment {i} (way-point {i} -> {i + 1}): the sampling planner's path failed the "
                             f"re-check: {why}", segment=i, reason="re-check failed")
    stats = _merge_ompl_stats(stats_list, opts.timings)
    info = {"from": i, "to": i + 1, "iterations": int(stats.get("iterations", 0)),
            "mu_before": float(capacity_margin(start, p1, robot)), "mu_after": float(mu[-1]),
            "sub_problems": len(targets),
            "smoothed_spans": int(sp.smoothed_spans.sum()), "spans": int(sp.smoothed_spans.size),
            "smoothing_repairs": sp.repairs, "history": stats}
    times = {"base_search": t1 - t0, "smoothing": t2 - t1, "platform_path": 0.0}
    return b, plat, mu, info, times


def _merge_ompl_stats(stats_list: list[dict], timings: bool) -> dict:
    """One history record from the sub-problems' OMPL statistics."""
    out = {"planner": stats_list[0].get("planner"), "sub_problems": len(stats_list)}
    for key in ("iterations", "tree_states", "motion_checks", "n_states"):
        out[key] = int(sum(s.get(key, 0) or 0 for s in stats_list))
    out["exact"] = all(bool(s.get("exact", True)) for s in stats_list)
    out["mu_min"] = float(min(s.get("mu_min", math.inf) for s in stats_list))
    edges = [e for s in stats_list for e in s.get("tree_edges", [])]
    out["tree_edges"] = edges[:: max(1, len(edges) // 2000)][:2000]
    if timings:
        out["time_to_first_solution_s"] = float(sum(s.get("time_to_first_solution_s", 0.0) or 0.0 for s in stats_list))
        out["solve_time_s"] = float(sum(s.get("solve_time_s", 0.0) or 0.0 for s in stats_list))
        t_off, best = 0.0, []
        for s in stats_list:
            for t, c in s.get("best_cost", []):
                best.append([t_off + t, c])
            t_off += float(s.get("solve_time_s", 0.0) or 0.0) + float(s.get("simplify_time_s", 0.0) or 0.0)
        out["best_cost"] = best
    return out


def plan_scene(scene: Scene, opts: PlanOptions = PlanOptions(), *, progress: Progress | None = None) -> dict:
    """Plan the whole scene and return the plan dict (``mcdpr-plan/1``), validated.

    Raises
    ------
    PlanningFailed
        naming the segment, the way-point and the reason, when no feasible plan is found or
        the validation gate rejects the result.
    """
    if not isinstance(opts, PlanOptions):
        raise InputError(f"opts: expected a PlanOptions, got {type(opts).__name__}")
    clock = time.perf_counter
    t_start = clock()
    rng = np.random.default_rng(opts.seed)
    checker = CollisionChecker.from_scene(scene)
    strict = CollisionChecker.from_scene(scene, base_margin=OMPL_BASE_MARGIN) if opts.planner == "ompl" else None
    # the greedy planner may keep extra clearance of its own on the bases (the gate uses none)
    planning = (CollisionChecker.from_scene(scene, base_margin=opts.greedy.base_clearance)
                if opts.greedy.base_clearance > 0 else checker)
    wps = scene.waypoint_array
    n_seg = wps.shape[0] - 1
    pv = checker.platform_violations(wps)
    for k in np.flatnonzero(pv):
        raise PlanningFailed(f"segment {max(int(k) - 1, 0)}: way-point {int(k)} {wps[k].tolist()} is unreachable: "
                             f"{', '.join(describe(int(pv[k])))}", segment=max(int(k) - 1, 0),
                             reason="way-point inside an obstacle")
    stage = {"initial_placement": 0.0, "base_search": 0.0, "smoothing": 0.0, "platform_path": 0.0,
             "failed_attempts": 0.0, "validation": 0.0}
    t0 = clock()
    start, mu0 = initial_placement(scene, strict or (planning if opts.planner == "greedy" else checker), rng)
    if strict is not None and strict.violations(start, wps[0]) != 0:
        strict = checker        # a given [start] closer than the margin: plan without the margin
    stage["initial_placement"] = clock() - t0
    if mu0 <= opts.mu_min or checker.violations(start, wps[0]) != 0:
        raise PlanningFailed(f"segment 0: the start placement is not valid at way-point 0 (µ {mu0:.2f} N, "
                             f"{', '.join(describe(int(checker.violations(start, wps[0])))) or 'no collision'})",
                             segment=0, reason="invalid start")
    all_b, all_p, all_mu, all_seg, segments = [start[None]], [wps[0][None]], [np.array([mu0])], [np.array([0])], []
    cur = start
    for i in range(n_seg):
        if progress:
            progress("segment", i, n_seg)
        if opts.planner == "greedy":
            b, p, m, info, times = _greedy_segment(i, cur, wps[i], wps[i + 1], planning, opts, clock)
        else:
            b, p, m, info, times = _ompl_segment(i, cur, wps[i], wps[i + 1], checker, opts, clock, strict, scene)
        n_before = sum(x.shape[0] for x in all_b)
        all_b.append(b[1:])
        all_p.append(p[1:])
        all_mu.append(m[1:])
        all_seg.append(np.full(b.shape[0] - 1, i))
        info["sample_start"] = 0 if i == 0 else n_before
        info["sample_stop"] = n_before + b.shape[0] - 1
        info["mu_min"] = float(m.min())
        if opts.timings:
            info["time_s"] = times
        for k, v in times.items():
            stage[k] = stage.get(k, 0.0) + v
        segments.append(info)
        cur = b[-1]
    if progress:
        progress("segment", n_seg, n_seg)
    bases = _hold_still(np.concatenate(all_b))
    plat = np.concatenate(all_p)
    mu = capacity_margin(bases, plat, checker.robot)
    seg = np.concatenate(all_seg)
    samples = {"t": np.arange(bases.shape[0], dtype=np.float64), "segment": seg, "bases": bases,
               "platform": plat, "mu": mu}
    t0 = clock()
    report = validate_samples(samples, wps, checker)
    stage["validation"] = clock() - t0
    if not report.ok:
        v = report.first(1)[0]
        raise PlanningFailed(f"the validation gate rejected the plan: {v} ({report.summary()})",
                             segment=v.segment, reason=str(v))
    lb, lp = path_lengths(bases, plat)
    stats = {
        "success": True,
        "mu_min": float(mu.min()),
        "mu_mean": float(mu.mean()),
        "base_path_length": lb,
        "platform_path_length": lp,
        "n_samples": int(bases.shape[0]),
        "seed": int(opts.seed),
        "timed": False,
        "validated": True,
    }
    if opts.timings:
        stats["plan_time_s"] = clock() - t_start
        stats["stage_time_s"] = stage
    return {
        "format": FORMAT,
        "scene": scene.name,
        "planner": opts.label,
        "robot": scene.robot.to_dict(),
        "waypoints": wps,
        "tasks": [w.task for w in scene.waypoints],
        "floor": {"bounds": list(scene.bounds)},
        "obstacles": [{"name": o.name, "center": list(o.center), "radius": o.radius, "height": o.height}
                      for o in scene.obstacles],
        "samples": samples,
        "segments": segments,
        "stats": stats,
    }
