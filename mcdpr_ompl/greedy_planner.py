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

All of these follow the straight line p_i -> p_{i+1}. Where they all fail on the try at the run's own
floor (:attr:`~mcdpr_ompl.task.SegmentTask.last_resort`; on the greedy rung of ``auto`` too, before
its sampling rungs), the **routed attempt** (not in the paper;
``GreedyParams.route``) plans the segment again through via points about :data:`ROUTE_SPACING` apart
along the clearance route of :func:`~mcdpr_ompl.waypoints.clearance_route` (the paper's section 4),
each leg with the ladder above, from where the bases stopped; it is tried at the raised thresholds the
segment failed first (``SegmentTask.lift_to``), highest first, so that µ stays the objective. Where
the straight line crosses an obstacle taller than the cable exits, no attempt along it can pass, and
every try is routed. Only there and on the last resort: the shipped scenes' plans, which never need
it, do not change (routing every raised try that failed instead made pick_and_carry's plan 18 s
longer for the same µ min).
"""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np

from .errors import PlanningFailed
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
from .waypoints import clearance_route, line_blockers, points_along, route_length

__all__ = ["GreedySegmentPlanner", "RELAY_PIECES", "APPROACH_GOALS", "ROUTE_SPACING", "ROUTE_DEVIATION", "greedy_variants",
           "route_vias"]

#: Piece lengths [m] of the relay fallback (:func:`_greedy_relay`); the relay of largest µ min is kept.
RELAY_PIECES = (1.0, 0.5)
#: Goal placements the climb's approach fallback tries in turn (:func:`_climb`): where the climb
#: stalls below the threshold, the bases head for the best of a seeded random draw of placements and
#: climb again from there; the next goal (another draw) where that fails too.
APPROACH_GOALS = 3
#: Spacing [m] along the clearance route of the routed attempt's via points (:func:`route_vias`).
ROUTE_SPACING = 1.0
#: The routed attempt is made only where the clearance route leaves the straight line by more than this [m].
ROUTE_DEVIATION = 0.1
_LEG_PREFIX = re.compile(r"^segment \d+( \(way-point \d+ -> \d+\))?: ")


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
        route = self.options.greedy.route
        if route and line_blockers(task.scene, task.p_from, task.p_to):
            # the platform's straight line crosses an obstacle taller than the cable exits: no
            # attempt along it can pass
            routed = self._routed(task, (self.options.mu_min,), always=True)
            if routed is not None:
                return routed
        t0 = task.clock()
        out = self._straight(task, self.evaluator)
        if out.solved or not route or not task.last_resort:
            return out
        t_straight = task.clock() - t0
        # the last resort: the routed attempt, at the raised thresholds the segment failed first
        routed = self._routed(task, tuple(sorted({t for t in task.lift_to if t > self.options.mu_min}, reverse=True))
                              + (self.options.mu_min,))
        if routed is None:
            return out
        if not routed.solved:
            # the straight line's failure, and why the detour failed too
            return replace(out, message=f"{out.message}; the routed attempt failed too: "
                                        f"{_LEG_PREFIX.sub('', routed.message)}")
        routed.times["failed_attempts"] = routed.times.get("failed_attempts", 0.0) + t_straight
        return routed

    def _straight(self, task: SegmentTask, ev: ValidityEvaluator, what: str = "attempt") -> SegmentPlan:
        """The ladder of attempts along the straight line (module docstring, 1-6), valid for ``ev``;
        progress reports count them as ``what``."""
        clock = task.clock
        first = None
        t_failed = 0.0
        variants = greedy_variants(self.options.greedy)
        ladder = ([(gp, False) for gp in variants[:2]] + [(variants[0], "relay")]
                  + [(gp, False) for gp in variants[2:]] + [(variants[0], True)])
        if not variants[0].hold_moves:
            ladder.append((replace(variants[0], hold_moves=True), True))
        for attempt, (gp, mode) in enumerate(ladder):
            task.step(attempt, len(ladder), what)
            t0 = clock()
            if mode == "relay":
                out = _best_relay(task, ev, gp)
            else:
                out = _climb(task, ev, gp, allow_coordination=mode)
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

    def _routed(self, task: SegmentTask, taus: tuple, always: bool = False) -> SegmentPlan | None:
        """The routed attempt: the segment through via points along the clearance route
        (:func:`route_vias`), one leg after the other, each by the ladder of :meth:`_straight` from
        where the bases stopped, re-checked as one path; at each threshold of ``taus`` [N] in turn
        (the legs and the via points valid above it), the first that passes. None where there are
        no via points; else the first threshold's failure when none passes."""
        clock = task.clock
        t0 = clock()
        vias, vmu = route_vias(task.scene, task.p_from, task.p_to, self.checker,
                               np.random.default_rng([self.options.seed, task.index, 31]), always=always)
        if vias is None:
            return None
        first = None
        for tau in taus:
            keep = vmu > tau
            if not keep.any():
                continue
            out = self._legs(task, vias[keep], float(tau), t0)
            if out.solved:
                return out
            first = first or out
        return first or SegmentPlan.failed(f"{task.where()}: routed attempt: no via point along the clearance "
                                           f"route holds the platform", "no via point holds the platform")

    def _legs(self, task: SegmentTask, vias: np.ndarray, tau: float, t0: float) -> SegmentPlan:
        clock = task.clock
        ev = self.evaluator if tau == self.options.mu_min else ValidityEvaluator(self.checker, tau)
        opts = task.options if tau == task.options.mu_min else replace(task.options, mu_min=tau)
        pts = [np.asarray(task.p_from, float), *vias, np.asarray(task.p_to, float)]
        cur = task.start_bases
        legs = []
        for k in range(len(pts) - 1):
            last = k == len(pts) - 2
            head = (f"{task.where()}: routed through {len(vias)} via point(s) along the clearance route, "
                    f"leg {k + 1} of {len(pts) - 1} ({np.round(pts[k], 3).tolist()} -> "
                    f"{np.round(pts[k + 1], 3).tolist()})")
            wall = line_blockers(task.scene, pts[k], pts[k + 1])
            if wall:
                # a via point left out (no placement above tau) can join two others across a tall obstacle
                return SegmentPlan.failed(f"{head} crosses {', '.join(wall)}, taller than the cable exits",
                                          "a leg of the route crosses a tall obstacle")
            leg = self._straight(replace(task, start_bases=cur, p_from=pts[k], p_to=pts[k + 1], options=opts,
                                         end_mu=task.end_mu if last else 0.0, final=task.final and last,
                                         goal_label=task.goal_label if last else f"via point {k + 1}"), ev,
                                 what=f"routed leg {k + 1} of {len(pts) - 1} (µ > {tau:.2f} N), attempt")
            if not leg.solved:
                return SegmentPlan.failed(f"{head} failed: {_LEG_PREFIX.sub('', leg.message)}", leg.reason,
                                          details=leg.details)
            legs.append(leg)
            cur = leg.bases[-1]
        bases = np.concatenate([legs[0].bases] + [g.bases[1:] for g in legs[1:]])
        plat = np.concatenate([legs[0].platform] + [g.platform[1:] for g in legs[1:]])
        plat[-1] = task.p_to
        mu = capacity_margin(bases, plat, self.checker.robot)
        why = ev.path_problem(bases, plat, mu)
        if why:
            return SegmentPlan.failed(f"{task.where()}: routed through {len(vias)} via point(s): {why}", why)
        times: dict = {}
        for g in legs:
            for key, v in (g.times or {}).items():
                times[key] = times.get(key, 0.0) + v
        times["route"] = max(0.0, clock() - t0 - sum(times.values()))
        hist = _merge_histories([g.history for g in legs])
        return SegmentPlan(
            Status.SOLVED, bases, plat, mu, iterations=sum(g.iterations for g in legs),
            mu_before=float(capacity_margin(task.start_bases, task.p_to, self.checker.robot)),
            mu_after=float(mu[-1]), history=hist,
            details={"routed": {"via_points": np.round(vias, 4).tolist(), "mu_floor": tau,
                                "leg_attempts": [g.details.get("attempt") for g in legs]},
                     "step_reductions": hist.step_reductions, "refinements": hist.refinements},
            times=times)


def route_vias(scene, p0, p1, checker: CollisionChecker, rng: np.random.Generator, *,
               always: bool = False) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Via points for the greedy planner's routed attempt, and the best µ found at each.

    Along the clearance route between the platform positions ``p0`` and ``p1`` (3,) [m]
    (:func:`~.waypoints.clearance_route`), ``ceil(length / ROUTE_SPACING) - 1`` points (at least
    one), spread evenly, their height interpolated along the route; for each, the best µ of a
    draw of :func:`~.placement.best_placement` (-inf where no placement is free).

    Returns
    -------
    vias : ndarray (n, 3) [m]; mu : ndarray (n,) [N] — (None, None) where the route stays within
        :data:`ROUTE_DEVIATION` of the straight line (unless ``always``) or there is no route.
    """
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    try:
        route = clearance_route(scene, p0, p1)
    except PlanningFailed:
        return None, None
    d = p1[:2] - p0[:2]
    rel = route - p0[:2]
    t = np.clip(rel @ d / max(float(d @ d), 1e-300), 0.0, 1.0)
    if not always and float(np.linalg.norm(rel - t[:, None] * d, axis=1).max()) < ROUTE_DEVIATION:
        return None, None
    length = route_length(route)
    if length <= 0.0:
        return None, None
    vias = points_along(route, max(1, int(math.ceil(length / ROUTE_SPACING - 1e-9)) - 1), p0[2], p1[2])
    mu = np.array([best_placement(checker, q, rng, n=2000, refine=False)[1] for q in vias])
    return vias, mu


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


def _merge_histories(hist: list[GreedyHistory]) -> GreedyHistory:
    """One history from the legs' consecutive histories (each leg's iteration 0 is where the one before
    ended: kept once); the candidates only where their count still matches the iterations. Each
    leg's µ is taken with the platform at that leg's target (a via point, the way-point last)."""
    def cat(name):
        parts = [getattr(h, name) for h in hist]
        if any(p is None for p in parts):
            return None
        return np.concatenate([parts[0]] + [p[1:] for p in parts[1:]])

    mu = cat("mu")
    cands = None if any(h.candidates is None for h in hist) else [c for h in hist for c in h.candidates]
    if cands is not None and len(cands) not in (mu.shape[0] - 1, mu.shape[0]):
        cands = None
    return GreedyHistory(mu=mu, bases=cat("bases"), step_sizes=cat("step_sizes"),
                         step_reductions=sum(h.step_reductions for h in hist),
                         refinements=sum(h.refinements for h in hist), candidates=cands)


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
            where = task.goal_name() if k == n_sub else f"intermediate target {k}/{n_sub} towards {task.goal_name()}"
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
