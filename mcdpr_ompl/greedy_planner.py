"""The greedy segment planner: Algorithm 1 (base search) + smoothing + Algorithm 2 (platform path).

:class:`GreedySegmentPlanner` implements :class:`~mcdpr_ompl.task.SegmentPlanner`. Per segment it
climbs a ladder of attempts and returns the first that passes the re-check:

1. the user's parameters (climb towards intermediate targets ``sub_length`` apart, then
   Algorithm 2 on the smoothed bases, with its safe fallbacks);
2. the same with half the ``sub_length``;
3. the **relay** (not in the paper): the bases re-placed around pieces of the line while the
   platform is held, then the platform moves alone (:func:`_best_relay`);
4. further climb variants (smaller, larger, wider grids; 90° turns; a single target);
5. the user's parameters once more, also re-timing the bases against Algorithm 2's own curve;
6. the same, with the moves to each new placement held too (``GreedyParams.hold_moves``: the
   platform must stay above the threshold somewhere on its line on the way, not only at the
   placement), unless the user's parameters already ask for it.

Measured on the shipped scenes and 100 random ones: the relay right after the first two climbs
solves the same scenes as after all of them, faster. The held moves come last: there they change
no plan an earlier rung solves (tried second, they lengthened the case study by 15-20 s), and they
solve pick_and_carry's first segment at 50 % of the bound (30 % without them). Every attempt that
fails reports why; the first failure is the one returned when every attempt fails.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .evaluator import ValidityEvaluator
from .geometry import CollisionChecker
from .greedy import BaseSearchResult, approach_search, base_search
from .options import GreedyParams, PlanOptions
from .placement import best_placement, segment_placement
from .plan import GreedyHistory
from .platform_path import coordinate, platform_path, samples_needed, straight_curve
from .smoothing import densify, smooth_path, turn_then_drive
from .statics import capacity_margin
from .task import SegmentPlan, SegmentTask, Status

__all__ = ["GreedySegmentPlanner", "RELAY_PIECES", "APPROACH_GOALS", "greedy_variants"]

#: Piece lengths [m] of the relay fallback (:func:`_greedy_relay`); the relay of largest µ min is kept.
RELAY_PIECES = (1.0, 0.5)
#: Goal placements the climb's approach fallback tries in turn (:func:`_climb`): where the climb
#: stalls below the threshold, the bases head for the best of a seeded random draw of placements and
#: climb again from there; the next goal (another draw) where that fails too.
APPROACH_GOALS = 3


class GreedySegmentPlanner:
    """The greedy planner on one segment at a time (see the module docstring).

    Parameters
    ----------
    scene : Scene
    options : PlanOptions — ``greedy``, ``platform``, ``smoothing``, ``mu_min``, ``seed``.
    checker : CollisionChecker — the gate's; the planner plans with ``clearance`` (and at least
        ``greedy.base_clearance`` for the bases) added to it.
    """

    label = "greedy"

    def __init__(self, scene, options: PlanOptions, checker: CollisionChecker):
        margin = max(options.greedy.base_clearance, options.clearance)
        self.checker = (CollisionChecker.from_scene(scene, base_margin=margin, cable_margin=options.clearance)
                        if margin > 0 or options.clearance > 0 else checker)
        self.evaluator = ValidityEvaluator(self.checker, options.mu_min)
        self.options = options

    def plan(self, task: SegmentTask) -> SegmentPlan:
        clock = task.clock
        first = None
        t_failed = 0.0
        variants = greedy_variants(self.options.greedy)
        ladder = ([(gp, False) for gp in variants[:2]] + [(variants[0], "relay")]
                  + [(gp, False) for gp in variants[2:]] + [(variants[0], True)])
        if not variants[0].hold_moves:
            ladder.append((replace(variants[0], hold_moves=True), True))
        for attempt, (gp, mode) in enumerate(ladder):
            task.step(attempt, len(ladder), "attempt")
            t0 = clock()
            if mode == "relay":
                out = _best_relay(task, self.evaluator, gp)
            else:
                out = _climb(task, self.evaluator, gp, allow_coordination=mode)
            if not out.solved:
                first = first or out
                t_failed += clock() - t0
                continue
            out.details["attempt"] = attempt
            out.details["params"] = {"base_step": gp.base_step, "sub_length": gp.sub_length,
                                     "expansions": gp.expansions, "turn_angle": gp.turn_angle}
            out.times["failed_attempts"] = t_failed
            return out
        return first


def greedy_variants(gp: GreedyParams) -> list[GreedyParams]:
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


def _history(res: BaseSearchResult) -> GreedyHistory:
    return GreedyHistory(mu=res.mu, bases=res.keyframes, step_sizes=res.step_sizes,
                         step_reductions=res.step_reductions, refinements=res.refinements,
                         candidates=[[c[:, :2] for c in it] for it in res.candidates])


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


def _best_relay(task: SegmentTask, ev: ValidityEvaluator, gp: GreedyParams) -> SegmentPlan:
    """:func:`_greedy_relay` with every piece length of :data:`RELAY_PIECES`; the relay of largest µ min."""
    best, first = None, None
    for piece in RELAY_PIECES:
        out = _greedy_relay(task, ev, gp, piece)
        if not out.solved:
            first = first or out
            continue
        if best is None or out.mu.min() > best.mu.min():
            best = out
    return best if best is not None else first


def _greedy_relay(task: SegmentTask, ev: ValidityEvaluator, gp: GreedyParams, piece: float) -> SegmentPlan:
    """Relay fallback of the greedy planner (not in the paper): bases and platform move in turn.

    The line p_i -> p_{i+1} is cut into pieces at most ``piece`` long. For each piece, a placement
    that holds the platform along the whole piece is sampled (:func:`~.placement.segment_placement`,
    the one nearest the bases among the good ones); the bases drive there on the greedy grid
    while the platform waits at the start of the piece (:func:`~.greedy.approach_search` with
    ``hold``: every placement on the way holds it, cables included), then the platform moves
    along the piece in a straight line while the bases stand still. Slower motion, but it does
    not depend on the climb towards p_{i+1} finding a path the platform can follow.
    """
    i, start, p0, p1, opts, clock = task.index, task.start_bases, task.p_from, task.p_to, task.options, task.clock
    checker = ev.checker
    t0 = clock()
    dist = float(np.linalg.norm(p1 - p0))
    n = max(1, int(math.ceil(dist / piece - 1e-9)))
    pts = p0 + np.linspace(0.0, 1.0, n + 1)[:, None] * (p1 - p0)
    rng = np.random.default_rng(opts.seed + 7919 * (i + 1))
    parts, holds = [], []
    cur = start
    for k in range(n):
        goal, m = segment_placement(checker, pts[k], pts[k + 1], rng, near=cur, above=opts.mu_min)
        if goal is None or m <= opts.mu_min:
            return SegmentPlan.failed(f"{task.where()}: no placement holds the platform between "
                                      f"{np.round(pts[k], 3).tolist()} and {np.round(pts[k + 1], 3).tolist()}",
                                      "no placement for a piece of the line")
        ap = approach_search(cur, goal, pts[k], checker, gp, anchor=pts[k], hold=True, floor=opts.mu_min)
        parts.append(ap)
        holds.append(ap.keyframes)
        cur = ap.keyframes[-1]
    t1 = clock()
    res = _merge_searches(parts)
    bases_out, plat_out = [start[None]], [p0[None]]
    for k, kf in enumerate(holds):
        raw = turn_then_drive(kf)
        raw.platform = np.broadcast_to(pts[k], (raw.samples.shape[0], 3)).copy()
        sp = smooth_path(raw, ev, enabled=opts.smoothing.enabled, check_platform=True, check_mu=True)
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
    why = ev.path_problem(bases, plat, mu)
    if why:
        return SegmentPlan.failed(f"{task.where()}: relay of the bases failed: {why}", why)
    return SegmentPlan(
        Status.SOLVED, bases, plat, mu, iterations=res.iterations,
        mu_before=float(capacity_margin(start, p1, checker.robot)),
        mu_after=float(capacity_margin(bases[-1], p1, checker.robot)),
        history=_history(res),
        details={"step_reductions": res.step_reductions, "refinements": res.refinements, "relay_pieces": n,
                 "platform_coordinated": False},
        times={"base_search": t1 - t0, "smoothing": t2 - t1, "platform_path": 0.0})


def _climb(task: SegmentTask, ev: ValidityEvaluator, gp: GreedyParams, allow_coordination=True) -> SegmentPlan:
    """Algorithm 1 towards intermediate targets, smoothing, then Algorithm 2 with its fallbacks."""
    i, start, p0, p1, opts, clock = task.index, task.start_bases, task.p_from, task.p_to, task.options, task.clock
    checker = ev.checker
    mu_min = opts.mu_min
    t0 = clock()
    dist = float(np.linalg.norm(p1 - p0))
    n_sub = max(1, int(math.ceil(dist / gp.sub_length - 1e-9))) if gp.sub_length > 0 else 1
    parts = []
    cur = start
    q_prev = p0                      # the last target the bases were placed for
    for k in range(1, n_sub + 1):
        q = p1 if k == n_sub else p0 + (p1 - p0) * (k / n_sub)
        r = base_search(cur, q, checker, gp, cable_targets=(q_prev, 0.5 * (q_prev + q)), anchor=q_prev,
                        floor=mu_min)
        if r.mu[-1] <= mu_min and k < n_sub:
            continue          # an intermediate target is only a guide: head for the next one
        if r.mu[-1] <= mu_min and gp.approach:
            # a few goals, each the best of its own seeded draw: one goal left the plan to luck (the case
            # study's seeds 1 and 2 kept 16 % and 8 % of the bound with one, 64-68 % with three)
            for g in range(APPROACH_GOALS):
                goal, _ = best_placement(checker, q, np.random.default_rng([opts.seed + i, g] if g else opts.seed + i),
                                         n=3000, refine=False)
                if goal is None:
                    continue
                ap = approach_search(r.keyframes[-1], goal, q, checker, gp, anchor=q_prev, floor=mu_min)
                r2 = base_search(ap.keyframes[-1], q, checker, gp, cable_targets=(q_prev,), anchor=q_prev,
                                 floor=mu_min)
                if r2.mu[-1] > mu_min:
                    parts.extend([r, ap])
                    r = r2
                    break
        parts.append(r)
        q_prev = q
        if r.mu[-1] <= mu_min:
            where = f"way-point {i + 1}" if k == n_sub else f"intermediate target {k}/{n_sub} towards way-point {i + 1}"
            return SegmentPlan.failed(
                f"segment {i}: µ stayed at {r.mu[-1]:.2f} N after {sum(x.iterations for x in parts)} iterations "
                f"at {where} (the greedy base search found no wrench-feasible, collision-free placement; it is a "
                f"local method)", f"µ stayed at {r.mu[-1]:.2f} N after {r.iterations} iterations",
                details={"stopped_at": {"target": q, "bases": r.keyframes[-1], "mu": float(r.mu[-1])}})
        cur = r.keyframes[-1]
    res = _merge_searches(parts)
    t1 = clock()
    raw = turn_then_drive(res.keyframes)
    t_smooth = t_plat = 0.0
    last = None
    coordinated = False
    for smooth in ([True, False] if opts.smoothing.enabled else [False]):
        ta = clock()
        sp = smooth_path(raw, ev, enabled=smooth)
        bases, _ = densify(sp.bases, None, samples_needed(p0, p1, opts.platform))
        tb = clock()
        pp = platform_path(bases, p0, p1, checker, opts.platform)
        ok = ev.path_ok(bases, pp.platform, pp.mu)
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
                cb = co.bases if co.bases is not None else bases
                if ev.path_ok(cb, co.platform, co.mu):
                    coordinated = co.bases is not None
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
        why = ev.path_problem(bases, pp.platform, pp.mu)
        return SegmentPlan.failed(f"{task.where()}: platform path failed: {why}", why)
    return SegmentPlan(
        Status.SOLVED, bases, pp.platform, pp.mu, iterations=res.iterations,
        mu_before=float(capacity_margin(start, p1, checker.robot)), mu_after=float(res.mu[-1]),
        history=_history(res),
        details={"step_reductions": res.step_reductions, "refinements": res.refinements,
                 "smoothed_spans": int(sp.smoothed_spans.sum()), "spans": int(sp.smoothed_spans.size),
                 "smoothing_repairs": sp.repairs, "platform_blocked_samples": pp.blocked,
                 "platform_coordinated": coordinated},
        times={"base_search": t1 - t0, "smoothing": t_smooth, "platform_path": t_plat})
