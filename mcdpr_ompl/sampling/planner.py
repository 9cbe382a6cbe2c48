"""The OMPL segment planner: sub-problems along a clearance route, a goal pool, halving, attempts.

:class:`OmplSegmentPlanner` implements :class:`~mcdpr_ompl.task.SegmentPlanner`. Per segment:

1. the platform's way from p_i to p_{i+1} is cut into sub-problems about ``sub_length`` apart
   along a clearance-maximising route (:func:`~mcdpr_ompl.waypoints.clearance_route`): short
   problems are easy for uniform sampling, which these bindings cannot replace;
2. each sub-problem is one :func:`~.solve.plan_segment` call in a box around its targets and the
   bases; its goal is a pool of valid base placements for its platform target, headings aimed
   so that a wheel contact points at the platform, slots matched to the bases, ranked by the
   straight move to them (fewest invalid states, then shortest, µ along it counted in);
3. an optimising planner (RRTstar, BITstar, ...) gets a share of the segment's time left per
   sub-problem left; where it finds no solution within :data:`FIRST_SOLUTION_SHARE` of its share
   (time or iterations), RRTConnect plans that
   sub-problem (stopping at its first solution) within what the segment has left
   (:data:`FIRST_SOLUTION_FALLBACK`; the record counts these hand-overs);
   a sub-problem that still fails is halved (a target half-way first), at most ``splits`` times;
   an intermediate target that no base placement holds (none found by the goal sampler, valid at
   the try's threshold) is skipped: the next target is aimed at from where the bases are (a
   skipped half-way target makes the halving a new try of the sub-problem it halved);
4. the segment's path goes through the shared smoothing stage (µ kept above ``mu_min``) and
   the re-check; a segment that still fails is planned again with the next seeds, ``attempts``
   times in all, within ``time_limit``.

Each base is sampled in a box of its own (``base_box``, see
:class:`~mcdpr_ompl.options.OmplOptions`) in the lift and on every attempt but the last of two or
more; the last samples every base anywhere in the sub-problem's region (a detour the boxes leave no
room for).

The validity checker keeps :data:`OMPL_BASE_MARGIN` of extra base clearance (dropped for a
segment whose start is closer than that: a given ``[start]``, or where greedy or a try at another
clearance left the bases); a start that is not valid for the try at all (clearance, µ above the
try's threshold) fails the try with its reason.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import PlanningFailed
from ..evaluator import ValidityEvaluator
from ..geometry import CollisionChecker, describe
from ..motion import base_steps, wrap_angle
from ..options import PlanOptions
from ..placement import match_slots, pooled_placements, refine_placement, search_placement, valid_placements
from ..plan import OmplHistory
from ..smoothing import RawPath, repair_headings, smooth_path
from ..statics import capacity_margin
from ..task import SegmentPlan, SegmentTask, Status
from .problem import SegmentProblem
from .solve import NO_GOAL, plan_segment

__all__ = ["OmplSegmentPlanner", "OMPL_BASE_MARGIN", "GOAL_MU_WORTH"]

#: Extra base clearance inside the sampling planner's validity checker [m]: states are at most
#: 0.05 m apart per base, and a 5 mm margin makes the straight moves between checked states
#: collision-free too (along a chord the distance stays >= sqrt(d^2 - 0.05^2/4)).
OMPL_BASE_MARGIN = 0.005

#: Ranking of the sampling planner's goal placements: one newton of µ along the straight move
#: to a placement is worth this much less base travel [m/N].
GOAL_MU_WORTH = 0.1

#: Where the pipeline asks for an end placement of µ >= ``SegmentTask.end_mu`` (the next segment's
#: highest threshold) and no placement found at the way-point has this much more, the best
#: ``GOAL_REFINED`` found are raised by a short greedy climb and join the goal pool (a start just
#: above a threshold leaves the next segment a thin valid set around it).
GOAL_END_MARGIN = 1.25
GOAL_REFINED = 3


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
            if task.lift_to:
                out = self._lift(task, out, strict)
            return out
        return first or SegmentPlan.failed(f"{task.where()}: time limit of {cap:.1f} s used up", "time limit")

    def lift(self, task: SegmentTask, out: SegmentPlan) -> SegmentPlan:
        """Raise another planner's solved segment ``out`` (from ``task.start_bases``) towards the
        thresholds ``task.lift_to``, as this planner lifts its own (:meth:`_lift`). Its path is valid
        with the run's clearance but not necessarily with :data:`OMPL_BASE_MARGIN` more, so the
        stretches are sampled without that margin (the result is re-checked as always). Returns
        ``out`` with its samples replaced where a threshold was reached, ``details["lift"]`` saying
        what was tried."""
        return self._lift(task, out, self.evaluator)

    def _lift(self, task: SegmentTask, out: SegmentPlan, strict: ValidityEvaluator) -> SegmentPlan:
        """Raise a solved segment's smallest µ towards the thresholds ``task.lift_to`` (ascending:
        the ones its raised tries failed at), warm-started from its path: for each threshold τ in
        turn, every stretch of samples with µ <= τ is planned again at µ > τ, from the last sample
        before it that is valid at τ to the first one after it (an exact goal state; where the
        stretch reaches the segment's end, a new end placement nearest the bases), in a box around
        the stretch; a stretch that fails is widened (``LIFT_WIDENINGS`` times). Once a threshold
        fails (its stretches do not all succeed, or its spliced path fails the re-check at τ), the
        lift bisects: the next threshold lies half-way between the path's smallest µ and the lowest
        threshold that failed, until ``LIFT_FAILURES`` thresholds have failed or that step is less
        than ``LIFT_HALF_GAP`` of the failed threshold; then the lowest threshold that failed is tried
        once more if the path has since risen at least half-way to it from where it stood when that
        threshold failed (fewer, shorter stretches lie below it now). The segment keeps the last
        path that passed. Each threshold gets the
        quick budget of the raised tries in iterations (``margin.trial_iterations`` per stretch) and
        ``LIFT_TIME_FACTOR`` times their time (``margin.trial_time_limit``) in all, with
        :data:`LIFT_PLANNER` whatever the segment's planner."""
        opts, clock = task.options, task.clock
        t_start = clock()
        m = opts.margin
        robot = self.evaluator.robot
        # a repair, not an optimisation: RRTConnect (the first solution), whatever planner the segment used
        quick = replace(opts.ompl, planner=LIFT_PLANNER,
                        iterations=min(opts.ompl.iterations or m.trial_iterations, m.trial_iterations))
        b, plat, mu = out.bases, out.platform, out.mu
        reached, tries = None, []
        levels = sorted(float(t) for t in task.lift_to)
        failed, hi = 0, None          # hi: the lowest threshold that failed
        mu_at_hi, retried = None, False
        j = 0
        while j < len(levels):
            tau = levels[j]
            j += 1
            if tau <= float(mu.min()):
                continue
            at_tau = ValidityEvaluator(strict.checker, tau)
            deadline = clock() + LIFT_TIME_FACTOR * m.trial_time_limit
            new_b, new_p = _lifted(b, plat, mu, at_tau, robot, quick, deadline, clock, self.checker.bounds,
                                   seed=(int(opts.seed) + 1000 * task.index + 7919 * (j + 1)) % (2**32 - 1),
                                   pooled=task.final)
            why = None
            if new_b is not None:
                new_mu = capacity_margin(new_b, new_p, robot)
                why = ValidityEvaluator(self.evaluator.checker, tau).path_problem(new_b, new_p, new_mu)
            if new_b is None or why:
                tries.append({"mu_floor": tau, "reason": new_p if new_b is None else f"re-check: {why}"})
                if hi is None or tau <= hi:
                    mu_at_hi = float(mu.min())
                failed, hi = failed + 1, tau if hi is None else min(hi, tau)
            else:
                b, plat, mu, reached = new_b, new_p, new_mu, tau
                tries.append({"mu_floor": tau, "reason": "lifted"})
                if hi is None:
                    continue
            # since a threshold failed: bisection between the path's smallest µ and the lowest
            # threshold that failed, until LIFT_FAILURES thresholds failed or the gap is small
            mid = 0.5 * (float(mu.min()) + hi)
            if failed >= LIFT_FAILURES or mid - float(mu.min()) < LIFT_HALF_GAP * hi:
                # the lowest failed threshold once more, if the path has since risen at least half-way
                # to it: fewer and shorter stretches lie below it now
                if not retried and float(mu.min()) >= 0.5 * (mu_at_hi + hi):
                    retried = True
                    levels[j:] = [hi]
                    continue
                break
            levels[j:] = [mid]
        if reached is None and not tries:
            return out
        out.bases, out.platform, out.mu = b, plat, mu
        out.mu_after = float(mu[-1])
        out.details["lift"] = {"reached": reached, "tries": tries}
        out.times = {**(out.times or {}), "lift": clock() - t_start}
        return out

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
        last = queue[-1][0]
        wish = GOAL_END_MARGIN * task.end_mu
        k = -1
        fallbacks = skipped = 0
        thin: dict = {}                   # per target: the reachability check's search (the last resort's)
        while queue:
            q, depth = queue[0]
            k += 1
            task.step(len(stats_list), len(stats_list) + len(queue), "sub-problem")

            def goal_sampler(g, n, q=q, near=cur_b, from_p=cur_p):
                # valid placements for q, taken up in the order nearest the bases. Fewest invalid
                # states on the straight move from the bases first (platform moving along: the same
                # side of every post for each cable), then the shortest move, each newton of µ along
                # it counting as GOAL_MU_WORTH metres less
                found, g_mu = valid_placements(strict.checker, q, g, n=max(2000, 100 * n), mu_min=mu_min, aim=True)
                if found.shape[0] == 0:
                    # clutter where four random bases are rarely free at once: the pooled search
                    # of the reachability check (bases free one by one, combined per sector)
                    found, g_mu = pooled_placements(strict.checker, q, g, mu_min=mu_min)
                if found.shape[0] == 0 and task.last_resort:
                    # a thin set (a platform just below the exits: a base almost under it): on the try at
                    # the run's floor, the whole search of the reachability check, refined by the greedy
                    # base search (at raised thresholds it changed plans, for worse as often as not)
                    if tuple(q) not in thin:
                        thin[tuple(q)] = search_placement(strict.checker, q, g, mu_min=mu_min)
                    b, b_mu, _ = thin[tuple(q)]
                    if b is not None and b_mu > mu_min:
                        found, g_mu = b[None], np.array([b_mu])
                if wish > 0 and found.shape[0] and q is last and g_mu[0] < wish:
                    # the end placement is the next segment's start, whose raised thresholds must lie
                    # below its µ: where no placement found keeps the wish, the best few are raised
                    # by a short greedy climb and join the pool
                    found, g_mu = _climbed(strict.checker, q, found, g_mu)
                found, moved = match_slots(found, near)
                misses, worst = _straight_misses(found, near, from_p, q, strict)
                return found[np.lexsort((moved - GOAL_MU_WORTH * np.minimum(worst, 10.0), misses))[:n]]

            z_lo, z_hi = platform_z_range((cur_p[2], q[2]), H, below=0.3, above=0.2)
            # sample where the robot can be useful: a box around the sub-problem and the bases
            pts = np.vstack([cur_p[:2], q[:2], cur_b[:, :2]])
            margin = o.region_margin
            fx0, fy0, fx1, fy1 = checker.bounds
            lo = np.minimum(pts.min(axis=0) - margin, pts.min(axis=0) - robot.base_radius)
            hi = np.maximum(pts.max(axis=0) + margin, pts.max(axis=0) + robot.base_radius)
            region = (max(fx0, lo[0]), max(fy0, lo[1]), min(fx1, hi[0]), min(fy1, hi[1]))
            problem = SegmentProblem(robot=robot, bounds=region, start_bases=cur_b, start_platform=cur_p,
                                     goal_platform=q, z_range=(z_lo, z_hi), valid_batch=strict.valid,
                                     mu_batch=strict.mu, goal_bases_sampler=goal_sampler,
                                     base_margin=(o.base_box or None) if attempt < max(1, o.attempts - 1) else None)
            remaining = deadline - clock()
            if remaining <= 0.05:
                return SegmentPlan.failed(f"{task.where()}: time limit used up after {len(stats_list)} "
                                          f"sub-problems, {len(queue)} left", "time limit",
                                          **_reached(parts_b, parts_p, q))
            budget = remaining
            if not o.first_solution:
                # an optimising planner uses its whole budget: share what is left among the sub-problems left
                budget = remaining / len(queue)
            sub_seed = (int(opts.seed) + 1000 * i + 100 * attempt + k) % (2**32 - 1)
            res = plan_segment(problem, o, seed=sub_seed, mu_min=mu_min,
                               time_limit=budget if math.isfinite(budget) else None,
                               first_solution_share=None if o.first_solution else FIRST_SOLUTION_SHARE)
            if res.reason == NO_GOAL and q is not last:
                # no placement holds this intermediate target (the route passes where bases cannot
                # stand around the platform, e.g. near a wall): the next target is aimed at instead
                queue.pop(0)
                skipped += 1
                continue
            if not res.solved and not o.first_solution:
                # no first solution within FIRST_SOLUTION_SHARE of its share (or none at all):
                # RRTConnect finds one (it stops there), within what the segment has left
                left = deadline - clock()
                if left > 0.05:
                    fb = plan_segment(problem, replace(o, planner=FIRST_SOLUTION_FALLBACK), seed=sub_seed,
                                      mu_min=mu_min, time_limit=left if math.isfinite(left) else None)
                    if fb.solved:
                        res = fb
                        fallbacks += 1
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
            details={"sub_problems": len(targets), **({"first_solution_fallbacks": fallbacks} if fallbacks else {}),
                     **({"targets_skipped": skipped} if skipped else {}),
                     "smoothed_spans": int(sp.smoothed_spans.sum()),
                     "spans": int(sp.smoothed_spans.size), "smoothing_repairs": sp.repairs},
            times={"base_search": t1 - t0, "smoothing": t2 - t1, "platform_path": 0.0})


#: Where an optimising planner finds no first solution for a sub-problem within its share of the
#: segment's time, this planner finds one (it stops there), within what the segment has left.
FIRST_SOLUTION_FALLBACK = "RRTConnect"
#: An optimising planner that has no solution of a sub-problem after this share of its budget (time
#: or iterations) gives up there and the sub-problem is handed over (the rest of its share is
#: left to the segment).
FIRST_SOLUTION_SHARE = 0.25
#: The OMPL planner of the lift's stretches (each is a short repair: the first solution is what counts).
LIFT_PLANNER = "RRTConnect"
#: How many times a stretch that the lift fails to plan again is widened (doubled) before it gives up.
LIFT_WIDENINGS = 2
#: After a threshold that fails, the lift bisects between the path's smallest µ and the lowest
#: threshold that failed, while the next step is at least this share of that threshold ...
LIFT_HALF_GAP = 0.1
#: ... and until this many thresholds have failed.
LIFT_FAILURES = 3
#: Each threshold of the lift may take this many times the raised tries' time (``margin.trial_time_limit``):
#: its stretches start from a solved path, so a success is quick, and more time turned failures on
#: time into lifts (warehouse_posts segment 4: 1.67 -> 2.82 N with 6 s instead of 3 s).
LIFT_TIME_FACTOR = 2.0
#: Samples added on each side of a low stretch before the lift plans it again.
LIFT_PAD = 5


#: Height [m] the platform's sampled states keep from the floor and from the cable exits (beyond the
#: sub-problem's own end points, which may lie closer).
Z_MARGIN = 0.05


def platform_z_range(zs, exit_height: float, *, below: float, above: float) -> tuple[float, float]:
    """Heights (zmin, zmax) [m] the platform may take in a sub-problem whose platform passes through
    the heights ``zs`` [m]: ``below`` under the lowest and ``above`` over the highest, kept
    :data:`Z_MARGIN` from the floor and the exits, but never excluding ``zs`` themselves (a scene's
    way-point may lie anywhere in 0 < z < exit_height)."""
    z0, z1 = float(np.min(zs)), float(np.max(zs))
    lo = min(z0, max(Z_MARGIN, z0 - below))
    hi = max(z1, min(exit_height - Z_MARGIN, z1 + above))
    if hi <= lo:                               # only for exits within 2 Z_MARGIN of the floor
        lo, hi = 0.5 * z0, 0.5 * (z1 + exit_height)
    return lo, hi


def _lifted(bases, plat, mu, at_tau: ValidityEvaluator, robot, options, deadline, clock, floor_bounds, *, seed,
            pooled=False):
    """``bases`` (K, 4, 3), ``plat`` (K, 3) with every stretch of µ <= τ (``at_tau.mu_min``) planned
    again at µ > τ (see :meth:`OmplSegmentPlanner._lift`) -> (bases, platform), or (None, reason).
    ``pooled``: a new end placement may come from the pooled search (:func:`_end_placements`)."""
    tau = at_tau.mu_min
    k_last = bases.shape[0] - 1
    ok = at_tau.valid(bases, plat)
    if not ok[0]:
        return None, "the segment's start is not valid at the threshold"
    parts_b, parts_p, prev = [], [], 0
    low = np.flatnonzero(~ok)
    n_pieces = 0
    while low.size:
        s = int(low[0])
        e = s
        for k in low[1:]:
            if k - e > 2 * LIFT_PAD:
                break
            e = int(k)
        low = low[low > e]
        pad, solved = LIFT_PAD, None
        for _ in range(LIFT_WIDENINGS + 1):
            # every sample from ``prev`` (the last stretch's valid end, or the start) to s is valid
            a, z = max(prev, s - pad), min(k_last, e + pad)
            while z < k_last and not ok[z]:
                z += 1
            free_end = z == k_last and not ok[z]      # the end placement itself is too low: a new one
            left = deadline - clock()
            if left <= 0.05:
                return None, "time limit"
            goal = bases[z].copy()
            pts = np.vstack([plat[a:z + 1, :2], bases[a:z + 1, :, :2].reshape(-1, 2)])
            fx0, fy0, fx1, fy1 = floor_bounds
            lo, hi = pts.min(axis=0) - options.region_margin, pts.max(axis=0) + options.region_margin
            zs = plat[a:z + 1, 2]
            problem = SegmentProblem(
                robot=robot, bounds=(max(fx0, lo[0]), max(fy0, lo[1]), min(fx1, hi[0]), min(fy1, hi[1])),
                start_bases=bases[a], start_platform=plat[a], goal_platform=plat[z],
                z_range=platform_z_range(zs, robot.exit_height, below=0.2, above=0.2),
                valid_batch=at_tau.valid, mu_batch=at_tau.mu,
                goal_bases_sampler=(lambda g, n, goal=goal: goal[None]) if not free_end else
                (lambda g, n, near=bases[a]: _end_placements(at_tau, plat[-1], near, g, n, pooled=pooled)),
                base_margin=options.base_box or None)
            res = plan_segment(problem, options, seed=(seed + 31 * n_pieces) % (2**32 - 1), mu_min=tau,
                               time_limit=left)
            n_pieces += 1
            if res.solved and (free_end or np.allclose(res.bases[-1, :, :2], goal[:, :2], atol=1e-6)
                               and np.allclose(wrap_angle(res.bases[-1, :, 2] - goal[:, 2]), 0.0, atol=1e-6)):
                solved = (a, z, res, free_end)
                break
            pad *= 2
        if solved is None:
            return None, "a stretch below the threshold could not be planned again"
        a, z, res, free_end = solved
        piece = res.bases.copy()
        piece[:, :, 2] = wrap_angle(piece[:, :, 2])
        piece[0] = bases[a]
        pp = res.platform.copy()
        pp[-1], pp[0] = plat[z], plat[a]
        if not free_end:
            piece[-1] = bases[z]
        piece, pp = repair_headings(piece, pp)
        parts_b += [bases[prev:a], piece[:-1]]
        parts_p += [plat[prev:a], pp[:-1]]
        prev = z
        low = low[low > z]
        if free_end:
            parts_b.append(piece[-1:])
            parts_p.append(pp[-1:])
            return np.concatenate(parts_b), np.concatenate(parts_p)
    parts_b.append(bases[prev:])
    parts_p.append(plat[prev:])
    return np.concatenate(parts_b), np.concatenate(parts_p)


def _end_placements(at_tau: ValidityEvaluator, p, near, rng, n, *, pooled=False):
    """Placements for the segment's last platform position ``p`` (3,) valid at the lift's threshold
    (random ones; with ``pooled``, where none is free, the pooled search's, as for the goal pool; the
    best few raised by a short greedy climb), slots matched to ``near`` (4, 3), the least base travel
    first -> (<= n, 4, 3). ``pooled`` is for the plan's last segment (``SegmentTask.final``): at an
    inner segment's end, the next segment's start, the pooled search's placements (bases free one by
    one, combined per sector) changed the next segment both ways (measured for every segment:
    pick_and_carry seed 2 53 -> 40 % of the bound, seed 3 52 -> 62 %). (Preferring the next
    segment's wish here, µ >= 1.25 end_mu, was measured: far placements that the stretch then fails
    to reach; custom_robot seeds 1 and 3 kept 12 and 11 % of the bound instead of 26 and 24 %.)"""
    found, mu = valid_placements(at_tau.checker, p, rng, n=max(2000, 100 * n), mu_min=at_tau.mu_min, aim=True)
    if found.shape[0] == 0 and pooled:
        # clutter where four random bases are rarely free at once: the pooled search, as the goal pool's
        found, mu = pooled_placements(at_tau.checker, p, rng, mu_min=at_tau.mu_min)
    found, mu = _climbed(at_tau.checker, p, found, mu)
    found, moved = match_slots(found, near)
    return found[np.argsort(moved, kind="stable")[:n]]


def _climbed(checker: CollisionChecker, p, found: np.ndarray, mu: np.ndarray):
    """The placements ``found`` (m, 4, 3) with µ ``mu`` (m,) for platform ``p``, best first, with
    the best ``GOAL_REFINED`` raised by a short greedy climb put in front where it raised them."""
    up = [refine_placement(checker, p, found[j], float(mu[j])) for j in range(min(GOAL_REFINED, found.shape[0]))]
    up = [(b, m) for j, (b, m) in enumerate(up) if m > mu[j]]
    if not up:
        return found, mu
    return np.concatenate([np.stack([b for b, _ in up]), found]), np.concatenate([[m for _, m in up], mu])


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
