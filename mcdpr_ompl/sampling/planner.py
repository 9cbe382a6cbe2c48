"""The OMPL segment planner: sub-problems along a clearance route, a goal pool, halving, attempts.

:class:`OmplSegmentPlanner` implements :class:`~mcdpr_ompl.task.SegmentPlanner`. Per segment:

1. the platform's way from p_i to p_{i+1} is cut into sub-problems about ``sub_length`` apart
   along a clearance-maximising route (:func:`~mcdpr_ompl.waypoints.clearance_route`): short
   problems are easy for uniform sampling, which these bindings cannot replace;
2. each sub-problem is one :func:`~.solve.plan_segment` call in a box around its targets and the
   bases; its goal is a pool of valid base placements for its platform target, headings aimed
   so that a wheel contact points at the platform, slots matched to the bases, ranked by the
   straight move to them (fewest invalid states, then shortest, µ along it counted in);
3. a sub-problem that fails is halved (a target half-way first), at most ``splits`` times;
4. the segment's path goes through the shared smoothing stage (µ kept above ``mu_min``) and
   the re-check; a segment that still fails is planned again with the next seeds, ``attempts``
   times in all, within ``time_limit``.

The validity checker keeps :data:`OMPL_BASE_MARGIN` of extra base clearance (dropped for a
segment whose start is closer than that: a given ``[start]``, or where greedy or a try at another
clearance left the bases); a start that is not valid for the try at all (clearance, µ above the
try's threshold) fails the try with its reason.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import PlanningFailed
from ..evaluator import ValidityEvaluator
from ..geometry import CollisionChecker, describe
from ..motion import base_steps, wrap_angle
from ..options import PlanOptions
from ..placement import match_slots, pooled_placements, valid_placements
from ..plan import OmplHistory
from ..smoothing import RawPath, repair_headings, smooth_path
from ..statics import capacity_margin
from ..task import SegmentPlan, SegmentTask, Status
from .problem import SegmentProblem
from .solve import plan_segment

__all__ = ["OmplSegmentPlanner", "OMPL_BASE_MARGIN", "GOAL_MU_WORTH"]

#: Extra base clearance inside the sampling planner's validity checker [m]: states are at most
#: 0.05 m apart per base, and a 5 mm margin makes the straight moves between checked states
#: collision-free too (along a chord the distance stays >= sqrt(d^2 - 0.05^2/4)).
OMPL_BASE_MARGIN = 0.005

#: Ranking of the sampling planner's goal placements: one newton of µ along the straight move
#: to a placement is worth this much less base travel [m/N].
GOAL_MU_WORTH = 0.1


class OmplSegmentPlanner:
    """The sampling planner on one segment at a time (see the module docstring).

    Parameters
    ----------
    scene : Scene
    options : PlanOptions — ``ompl``, ``smoothing``, ``mu_min``, ``seed``, ``timings``.
    checker : CollisionChecker — the gate's; smoothing and the re-check use it with ``clearance``
        added, the sampling with :data:`OMPL_BASE_MARGIN` more for the bases.
    """

    def __init__(self, scene, options: PlanOptions, checker: CollisionChecker):
        self.options = options
        self.label = options.label
        c = options.clearance
        if c > 0:
            checker = CollisionChecker.from_scene(scene, base_margin=c, cable_margin=c)
        self.evaluator = ValidityEvaluator(checker, options.mu_min)
        #: the checker the planner samples with (and the initial placement is searched with)
        self.checker = CollisionChecker.from_scene(scene, base_margin=c + OMPL_BASE_MARGIN, cable_margin=c)
        self.strict = ValidityEvaluator(self.checker, options.mu_min)

    def plan(self, task: SegmentTask) -> SegmentPlan:
        strict = self.strict
        start, p_from = np.asarray(task.start_bases, float), np.asarray(task.p_from, float)
        if self.checker.violations(start, p_from) != 0:
            # a start closer than the margin (a given [start], or where greedy or a try at another
            # clearance left the bases): this segment is sampled without the margin
            strict = ValidityEvaluator(self.evaluator.checker, self.options.mu_min)
        if not strict.valid(start[None], p_from[None])[0]:
            mu = float(strict.mu(start[None], p_from[None])[0])
            rules = describe(int(strict.violations(start[None], p_from[None])[0]))
            return SegmentPlan.failed(
                f"{task.where()}: the start placement is not valid for this try ("
                + (", ".join(rules) + f" with a clearance of {self.options.clearance:g} m" if rules else
                   f"µ {mu:.2f} N <= {self.options.mu_min:.2f} N") + ")", "start not valid for the try")
        o = self.options.ompl
        clock = task.clock
        t0 = clock()
        first = None
        cap = math.inf if o.time_limit is None else float(o.time_limit)
        for attempt in range(max(1, int(o.attempts))):
            left = cap - (clock() - t0)
            if left <= 0.05:
                break
            out = self._once(task, attempt, left, strict)
            if not out.solved:
                # keep the attempt that got farthest (what a partial plan shows of the failure)
                if first is None or (out.bases is not None and (first.bases is None or len(out.bases) > len(first.bases))):
                    first = out
                continue
            out.details["attempt"] = attempt
            return out
        return first or SegmentPlan.failed(f"{task.where()}: time limit of {cap:.1f} s used up", "time limit")

    def _once(self, task: SegmentTask, attempt: int, time_limit: float, strict: ValidityEvaluator) -> SegmentPlan:
        i, start, p0, p1, opts, clock = task.index, task.start_bases, task.p_from, task.p_to, task.options, task.clock
        robot = self.evaluator.robot
        checker = self.evaluator.checker
        o = opts.ompl
        mu_min = opts.mu_min
        H = robot.exit_height
        targets = _targets(task.scene, np.asarray(p0, float), np.asarray(p1, float), o.sub_length)
        t0 = clock()
        deadline = t0 + time_limit
        cur_b, cur_p = np.asarray(start, float), np.asarray(p0, float)
        parts_b, parts_p, stats_list = [cur_b[None]], [cur_p[None]], []
        queue = [(np.asarray(q, float), 0) for q in targets]      # (target, times halved)
        k = -1
        while queue:
            q, depth = queue[0]
            k += 1
            task.step(len(stats_list), len(stats_list) + len(queue), "sub-problem")

            def goal_sampler(g, n, q=q, near=cur_b, from_p=cur_p):
                # valid placements for q, taken up in the order nearest the bases. Fewest invalid
                # states on the straight move from the bases first (platform moving along: the same
                # side of every post for each cable), then the shortest move, each newton of µ along
                # it counting as GOAL_MU_WORTH metres less
                found, _ = valid_placements(strict.checker, q, g, n=max(2000, 100 * n), mu_min=mu_min, aim=True)
                if found.shape[0] == 0:
                    # clutter where four random bases are rarely free at once: the pooled search
                    # of the reachability check (bases free one by one, combined per sector)
                    found, _ = pooled_placements(strict.checker, q, g, mu_min=mu_min)
                found, moved = match_slots(found, near)
                misses, worst = _straight_misses(found, near, from_p, q, strict)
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
            problem = SegmentProblem(robot=robot, bounds=region, start_bases=cur_b, start_platform=cur_p,
                                     goal_platform=q, z_range=(z_lo, z_hi), valid_batch=strict.valid,
                                     mu_batch=strict.mu, goal_bases_sampler=goal_sampler)
            remaining = deadline - clock()
            if remaining <= 0.05:
                return SegmentPlan.failed(f"{task.where()}: time limit used up after {len(stats_list)} "
                                          f"sub-problems, {len(queue)} left", "time limit",
                                          **_reached(parts_b, parts_p, q))
            budget = remaining
            if not o.first_solution:
                # an optimising planner uses its whole budget: share what is left among the sub-problems left
                budget = remaining / len(queue)
            res = plan_segment(problem, o, seed=(int(opts.seed) + 1000 * i + 100 * attempt + k) % (2**32 - 1),
                               mu_min=mu_min, time_limit=budget if math.isfinite(budget) else None)
            if not res.solved:
                if depth < o.splits:
                    # a sub-problem too hard for the budget: aim half-way first
                    queue.insert(0, (0.5 * (cur_p + q), depth + 1))
                    queue[1] = (q, depth + 1)
                    continue
                where = (f"way-point {i + 1}" if len(queue) == 1
                         else f"an intermediate target ({len(queue) - 1} more after it)")
                return SegmentPlan.failed(f"{task.where()}, towards {where}: {res.message}", res.reason,
                                          **_reached(parts_b, parts_p, q))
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
        sp = smooth_path(raw, self.evaluator, enabled=opts.smoothing.enabled, check_platform=True, check_mu=True)
        b, plat = sp.bases, sp.platform
        mu = capacity_margin(b, plat, robot)
        if not self.evaluator.path_ok(b, plat, mu) and opts.smoothing.enabled:
            sp = smooth_path(raw, self.evaluator, enabled=False, check_platform=True)
            b, plat = sp.bases, sp.platform
            mu = capacity_margin(b, plat, robot)
        t2 = clock()
        why = self.evaluator.path_problem(b, plat, mu)
        if why:
            return SegmentPlan.failed(f"{task.where()}: the sampling planner's path failed the re-check: {why}",
                                      "re-check failed")
        history = _merge_stats(stats_list, opts.timings)
        return SegmentPlan(
            Status.SOLVED, b, plat, mu, iterations=int(history.iterations),
            mu_before=float(capacity_margin(start, p1, robot)), mu_after=float(mu[-1]), history=history,
            details={"sub_problems": len(targets), "smoothed_spans": int(sp.smoothed_spans.sum()),
                     "spans": int(sp.smoothed_spans.size), "smoothing_repairs": sp.repairs},
            times={"base_search": t1 - t0, "smoothing": t2 - t1, "platform_path": 0.0})


def _reached(parts_b: list, parts_p: list, target: np.ndarray) -> dict:
    """The fields of a failed :class:`SegmentPlan` that say where it stopped: the raw path of the
    solved sub-problems (bases (K, 4, 3), platform (K, 3); not smoothed, not re-checked as a plan)
    and the target it was heading for."""
    bases, plat = np.concatenate(parts_b), np.concatenate(parts_p)
    return {"bases": bases, "platform": plat,
            "details": {"stopped_at": {"target": np.asarray(target, float), "bases": bases[-1],
                                       "platform": plat[-1]}}}


def _straight_misses(goals, bases, p_from, p_to, evaluator: ValidityEvaluator, n: int = 8):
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
    ok = np.asarray(evaluator.valid(ib, ip), dtype=bool).reshape(n, k)
    mu = np.asarray(evaluator.mu(ib, ip), dtype=np.float64).reshape(n, k)
    return (~ok).sum(axis=0), mu.min(axis=0)


def _keyframes_every(bases: np.ndarray, spacing: float) -> np.ndarray:
    """Indices of samples roughly ``spacing`` metres of base travel apart (first and last kept)."""
    step = base_steps(bases).max(axis=1)
    travel = np.concatenate([[0.0], np.cumsum(step)])
    marks = np.floor(travel / spacing)
    idx = np.flatnonzero(np.diff(marks) > 0) + 1
    return np.unique(np.concatenate([[0], idx, [bases.shape[0] - 1]]))


def _targets(scene, p0, p1, sub_length):
    """Intermediate platform targets for the sampling planner, along the clearance route."""
    if sub_length <= 0:
        return [np.asarray(p1, float)]
    from ..waypoints import clearance_route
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


def _merge_stats(stats_list: list[dict], timings: bool) -> OmplHistory:
    """One history record from the sub-problems' OMPL statistics."""
    h = OmplHistory(planner=stats_list[0].get("planner"), sub_problems=len(stats_list))
    for key in ("iterations", "tree_states", "motion_checks", "n_states"):
        setattr(h, key, int(sum(s.get(key, 0) or 0 for s in stats_list)))
    h.exact = all(bool(s.get("exact", True)) for s in stats_list)
    h.mu_min = float(min(s.get("mu_min", math.inf) for s in stats_list))
    edges = [e for s in stats_list for e in s.get("tree_edges", [])]
    h.tree_edges = np.asarray(edges[:: max(1, len(edges) // 2000)][:2000], dtype=np.float64).reshape(-1, 2, 3)
    if timings:
        h.time_to_first_solution_s = float(sum(s.get("time_to_first_solution_s", 0.0) or 0.0 for s in stats_list))
        h.solve_time_s = float(sum(s.get("solve_time_s", 0.0) or 0.0 for s in stats_list))
        t_off, best = 0.0, []
        for s in stats_list:
            for t, c in s.get("best_cost", []):
                best.append([t_off + t, c])
            t_off += float(s.get("solve_time_s", 0.0) or 0.0) + float(s.get("simplify_time_s", 0.0) or 0.0)
        h.best_cost = np.asarray(best, dtype=np.float64).reshape(-1, 2)
    return h
