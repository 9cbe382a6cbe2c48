"""The planning run: initial placement, one segment planner over every way-point pair, the gate.

:func:`plan_scene` reads top to bottom:

1. the options (:meth:`PlanOptions.from_scene` when none are given) and the gate's collision
   checker; every way-point's platform position must be free, and the placement search of
   ``mcdpr check`` must find a valid base placement at every way-point (a fast, honest failure
   before any planning; its best µ per way-point also gives the µ bound), and no segment may be
   sealed off by obstacles taller than the cable exits (:func:`~.waypoints.sealed_off`, a proof);
2. the segment planners (:func:`ladder`): :class:`~mcdpr_ompl.greedy_planner.GreedySegmentPlanner`
   (Algorithm 1, smoothing, Algorithm 2, fallbacks) or :class:`~mcdpr_ompl.sampling.planner.OmplSegmentPlanner`
   (imported only then: it loads ``ompl``), or for ``planner="auto"`` greedy, then the sampling
   planner with growing budgets, segment by segment; each runs the shared smoothing stage on its segments;
3. the initial placement: the scene's ``[start]``, or the best placement found for way-point 0;
   where obstacles and walls close off parts of the floor from it (:func:`~.waypoints.base_reach`,
   a proof), every way-point must hold the platform with every base where the bases can drive (the
   reachability check's placement where it is so, else the placement search again, restricted), and
   one that finds no such placement fails at once;
4. one :class:`~mcdpr_ompl.task.SegmentTask` per way-point pair, from where the bases stopped,
   with the clearance (``opts.clearance``; a preferred one dropped where the segment cannot keep
   it; where the segment before it dropped it and ended within it, the preferred one is tried from a
   nearby placement that keeps it, :func:`~.placement.clear_placement`, the move there appended to
   the segment before where that succeeds) and µ as the objective: the segment is tried with the
   validity threshold raised to fractions of the scene's µ bound first (:func:`thresholds`),
   ``mu_min`` last, by each rung of the ladder in turn; a segment that fails at ``mu_min`` on every rung raises :class:`~mcdpr_ompl.errors.PlanningFailed`
   naming it, the reason and a diagnosis, with the run so far (``partial``, ``success`` False);
   for ``auto``, a segment greedy solved with a smallest µ below the first sampling rung's highest
   threshold is lifted by that rung (``AutoOptions.lift_greedy``: its low stretches planned again
   at the thresholds above, warm-started from greedy's path);
5. the shared post-optimisation of each solved segment (:mod:`.optimise`: shortcuts, corner
   smoothing, µ kept above the segment's floor), with its own seeded generator per segment; once
   all are solved, each segment above the plan's smallest µ is optimised again down to it
   (``OptimiseOptions.plan_floor``) and kept where that is faster;
6. assembly: the samples (parked bases held exactly still), legs driven forward or in reverse,
   adjacent in-place turns merged across segment ends (not segment by segment, below), small
   turns between drives spread into arcs (:func:`~.optimise.relax_headings`; with a payload, or
   where the segments' clearances differ, segment by segment,
   :func:`~.optimise.relax_headings_by_segment`, each with its own), one base at a time shortcut
   (:func:`~.optimise.base_shortcuts`), the platform shortcut alone
   (:func:`~.optimise.platform_shortcuts`), stretches whose components move together
   (:func:`~.optimise.coordinated_shortcuts`) in rounds (each changed sample above its own
   segment's smallest µ, with its own segment's platform mass; kept only if no segment's smallest µ drops),
   µ recomputed; with a sampling rung (``ompl``, ``auto``), the bottleneck lift: the segment that
   holds the plan's smallest µ has its low stretches planned again above it by the sampling
   planner's lift (its way-point samples kept), is optimised again and polished by the passes above
   (with the segments whose smallest µ lies within :data:`BOTTLENECK_GAIN` of it, as one group),
   and is kept where the plan's smallest µ rises by :data:`BOTTLENECK_GAIN` or more and by a larger
   share than the plan's cost (``MarginOptions.bottleneck_lifts`` segments in turn at most, within
   :data:`BOTTLENECK_TIME_FACTOR` times ``margin.trial_time_limit``); the validation gate
   (:mod:`.validation`); a plan that fails it is never returned;
7. the typed :class:`~mcdpr_ompl.plan.Plan` with its segment records and statistics.

For ``planner="auto"``, a run whose ladder fails after search is followed by one plain run of the
sampling planner over the whole task (:func:`whole_plan_options`, ``AutoOptions.whole_plan``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from os import PathLike
from typing import Callable

import numpy as np

from .errors import InputError, PlanningFailed
from .geometry import CollisionChecker, describe
from .motion import base_steps, path_lengths, true_runs
from .evaluator import ValidityEvaluator
from .optimise import (base_shortcuts, coordinated_shortcuts, direct_motion, optimise_segment, path_cost,
                       platform_shortcuts, relax_headings, relax_headings_by_segment)
from .options import MAX_SEED, PlanOptions
from .placement import (clear_placement, payload_margins, reach_margins, search_placement, waypoint_placements,
                        with_payloads)
from .plan import Obstacle, Plan, PlanStats, Samples, SegmentRecord
from .robot import Robot
from .scene import Scene, check_scene, load_scene
from .statics import capacity_margin
from .task import ProgressEvent, SegmentPlan, SegmentPlanner, SegmentTask, Status
from .validation import segment_margins, validate_samples
from .waypoints import line_blockers, sealed_off, within_clearance

__all__ = ["plan_scene", "initial_placement", "segment_planner", "thresholds", "raised_options", "ladder", "Rung",
           "whole_plan_options"]

#: The assembled plan's rounds of partial shortcuts stop when one lowers the plan's cost
#: (:func:`~.optimise.path_cost`) by less than this share.
ROUND_GAIN = 0.005

#: The assembled plan's lowest segment is lifted towards this share of the way from its smallest µ
#: to the least of its end placements' µ (a segment cannot keep more than its ends; see
#: ``lift_bottleneck`` in :func:`_plan_run`), beside the schedule's levels in between.
BOTTLENECK_SHARE = 0.97
#: ... and at most this factor above the next lowest segment's smallest µ (higher gains the plan nothing);
BOTTLENECK_ABOVE = 1.05
#: The stage lifts for at most this many times ``margin.trial_time_limit`` (each threshold of a lift within
#: what is left);
BOTTLENECK_TIME_FACTOR = 2.0
#: a lift is kept where it raises the plan's smallest µ by at least this share (and by more than the
#: share by which it lengthens the plan's cost, :func:`~.optimise.path_cost`).
BOTTLENECK_GAIN = 0.05

#: ``progress(event)``, called with a :class:`~mcdpr_ompl.task.ProgressEvent` as the run goes.
Progress = Callable[[ProgressEvent], None]


#: The share of the previous segment's smallest µ that the move to a placement with the preferred
#: clearance keeps (``clearing_move`` in :func:`plan_scene`'s run): where that segment's smallest µ
#: is at its end (the placement the next segment starts from, which caps the next one's µ anyway),
#: any move loses a little.
CLEAR_MU_SHARE = 0.97


def plan_scene(scene: Scene | str | PathLike, opts: PlanOptions | None = None, *,
               progress: Progress | None = None) -> Plan:
    """Plan the whole scene; returns the validated :class:`~mcdpr_ompl.plan.Plan`.

    Parameters
    ----------
    scene : Scene or path of a scene file
    opts : PlanOptions, optional
        Default: ``PlanOptions.from_scene(scene)`` (the scene's ``[planner.*]`` tables).
    progress : optional callback, given a :class:`~mcdpr_ompl.task.ProgressEvent` when a segment starts,
        at each step inside it (sub-problem, ladder attempt), and when it is solved or fails.

    Raises
    ------
    PlanningFailed
        Naming the segment, the way-point and the reason, when no feasible plan is found or the
        validation gate rejects the result.
    InputError
        Bad scene or options.
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    else:
        check_scene(scene)            # one built in code: the rules of a scene file
    if opts is None:
        opts = PlanOptions.from_scene(scene)
    if not isinstance(opts, PlanOptions):
        raise InputError(f"opts: expected a PlanOptions, got {type(opts).__name__}")
    t_start = time.perf_counter()
    try:
        return _plan_run(scene, opts, progress, t_start)
    except PlanningFailed as failed:
        rungs = ladder(opts) if opts.planner == "auto" else []
        same = len(rungs) == 1 and rungs[0].raise_mu and rungs[0].options == whole_plan_options(opts)
        if opts.planner != "auto" or not opts.auto.whole_plan or failed.partial is None or same:
            raise                                     # (same: the fallback would be the very same run)
        ladder_failure = failed
    # the ladder failed after search: the whole task to the sampling planner alone (AutoOptions.whole_plan)
    t_ladder = time.perf_counter() - t_start
    name = rungs[-1].name + " (whole plan)"

    def relabel(plan: Plan) -> Plan:
        """The whole-plan run's plan (or partial run) as auto's: its rung on every segment record."""
        segs = tuple(replace(r, details={**r.details, "rung": name, "fallback": len(rungs)}) for r in plan.segments)
        if segs:
            segs = (replace(segs[0], details={**segs[0].details, "ladder_failure": str(ladder_failure)}), *segs[1:])
        stats = plan.stats
        if stats.stage_time_s is not None:
            stats = replace(stats, stage_time_s={"ladder": t_ladder, **stats.stage_time_s})
        return replace(plan, planner=opts.label, segments=segs, stats=stats)

    if progress:
        progress(ProgressEvent("restart", 0, scene.waypoint_array.shape[0] - 1, t_ladder,
                               message=f"the ladder failed at segment {ladder_failure.segment}; the whole task "
                                       f"goes to {name}, from the start"))
    try:
        plan = _plan_run(scene, whole_plan_options(opts), progress, t_start)
    except PlanningFailed as again:
        if again.partial is not None and again.segment > ladder_failure.segment:      # it got further
            raise PlanningFailed(f"{again} ({name}; the ladder of --planner auto failed before, at segment "
                                 f"{ladder_failure.segment}: {ladder_failure.reason})", segment=again.segment,
                                 reason=again.reason, partial=relabel(again.partial)) from None
        raise PlanningFailed(f"{ladder_failure} (then {name}, from the start, failed too, at segment "
                             f"{again.segment}: {again.reason})", segment=ladder_failure.segment,
                             reason=ladder_failure.reason, partial=ladder_failure.partial) from None
    return relabel(plan)


def whole_plan_options(opts: PlanOptions) -> PlanOptions:
    """The options of ``auto``'s whole-plan fallback: the sampling planner alone, the budget of the
    ladder's last rung (``ompl`` budgets times ``auto.growth[-1]``), the run's own seed."""
    return replace(opts, planner="ompl", ompl=_grown(opts.ompl, opts.auto.growth[-1]))


def _plan_run(scene: Scene, opts: PlanOptions, progress: Progress | None, t_start: float) -> Plan:
    """One run of :func:`plan_scene` with the planners of ``ladder(opts)``; times count from ``t_start``
    (``time.perf_counter``)."""
    clock = time.perf_counter
    rng = np.random.default_rng(opts.seed)
    checker = CollisionChecker.from_scene(scene)
    wps = scene.waypoint_array
    n_seg = wps.shape[0] - 1
    pv = checker.platform_violations(wps)
    for k in np.flatnonzero(pv):
        raise PlanningFailed(f"segment {max(int(k) - 1, 0)}: way-point {int(k)} {wps[k].tolist()} is unreachable: "
                             f"{', '.join(describe(int(pv[k])))}", segment=max(int(k) - 1, 0),
                             reason="way-point inside an obstacle")
    stage = {"initial_placement": 0.0, "base_search": 0.0, "smoothing": 0.0, "platform_path": 0.0,
             "failed_attempts": 0.0, "validation": 0.0}
    # reachability, before any planning: the placement search of `mcdpr check` at every way-point
    t0 = clock()
    found = waypoint_placements(scene, mu_min=opts.mu_min)
    margins = np.array([mu for _, mu in found], dtype=np.float64)
    # unreachable without a payload first: a payload cannot help
    for k in np.flatnonzero(margins <= opts.mu_min):
        if k == 0 and scene.start is not None:
            continue                                  # the start placement's check below names what fails
        best = (f"best µ found {margins[k]:.2f} N" if math.isfinite(margins[k])
                else "none of the placements tried is collision-free")
        raise PlanningFailed(
            f"segment {max(int(k) - 1, 0)}: way-point {int(k)} {wps[k].tolist()} is unreachable: the placement search "
            f"found no base placement with µ > {opts.mu_min:g} N there ({best}; `mcdpr check` lists every way-point)",
            segment=max(int(k) - 1, 0), reason="way-point unreachable")
    robots = scene.segment_robots()
    payload = any(r != scene.robot for r in robots)      # a payload on some segment (maybe every one)
    if payload:
        # a way-point touched by a loaded segment must also hold the platform with that load
        payloads = payload_margins(scene, mu_min=opts.mu_min)
        for r, loaded, touched in payloads:
            for k in range(wps.shape[0]):
                if touched[k] and loaded[k] <= opts.mu_min:
                    how = ("the scene's [start] placement keeps µ = " + f"{loaded[k]:.2f} N" if k == 0 and
                           scene.start is not None else "the placement search found no base placement with µ > "
                           + f"{opts.mu_min:g} N")
                    raise PlanningFailed(
                        f"segment {max(k - 1, 0)}: way-point {k} {wps[k].tolist()} cannot hold the payload: {how} "
                        f"for a platform of {r.platform_mass:g} kg there", segment=max(k - 1, 0),
                        reason="payload too heavy")
        margins = with_payloads(margins, payloads)
    stage["reachability"] = clock() - t0
    for i in range(n_seg):
        wall = sealed_off(scene, wps[i], wps[i + 1])
        if wall:
            raise PlanningFailed(
                f"segment {i}: way-point {i + 1} {wps[i + 1].tolist()} cannot be reached from way-point {i} "
                f"{wps[i].tolist()}: obstacles at least as tall as the cable exits ({scene.robot.exit_height:g} m) "
                f"close every route between them ({_names(wall)}); neither the platform nor a cable passes over them",
                segment=i, reason="sealed off by tall obstacles")
    # the clearance: required (one value) or preferred (then none where a segment cannot keep it)
    levels = [opts.clearance] if opts.clearance_required or opts.clearance == 0 else [opts.clearance, 0.0]
    rungs = ladder(opts)
    planners: dict[tuple, SegmentPlanner] = {}
    keepers: dict[tuple, CollisionChecker] = {(0.0, scene.robot): checker}
    scenes = {scene.robot: scene}

    def scene_of(robot: Robot) -> Scene:
        """The scene with the platform mass of a segment (its payload)."""
        if robot not in scenes:
            scenes[robot] = replace(scene, robot=robot)
        return scenes[robot]

    def planner_for(tau: float, c: float, robot: Robot | None = None, rung: int = 0) -> tuple[SegmentPlanner, PlanOptions]:
        robot = scene.robot if robot is None else robot
        o = raised_options(replace(rungs[rung].options, clearance=c), tau)
        if (rung, tau, c, robot) not in planners:
            planners[(rung, tau, c, robot)] = segment_planner(scene_of(robot), o, keeper(0.0, robot))
        return planners[(rung, tau, c, robot)], o

    def keeper(c: float, robot: Robot | None = None) -> CollisionChecker:
        """The collision rules with clearance c (what the post-optimisation keeps)."""
        robot = scene.robot if robot is None else robot
        if (c, robot) not in keepers:
            keepers[(c, robot)] = CollisionChecker.from_scene(scene_of(robot), base_margin=c, cable_margin=c)
        return keepers[(c, robot)]

    if opts.clearance_required and opts.clearance > 0:
        for k in range(wps.shape[0]):
            near = within_clearance(scene, wps[k], opts.clearance)
            if near:
                raise PlanningFailed(
                    f"segment {max(k - 1, 0)}: way-point {k} {wps[k].tolist()} is within the clearance "
                    f"{opts.clearance:g} m of obstacle {near!r}: no cable can keep it there (plan with a smaller "
                    f"--clearance)", segment=max(k - 1, 0), reason="way-point within the clearance")
    t0 = clock()
    for c in levels:
        planner = planner_for(opts.mu_min, c, robots[0])[0]
        try:
            start, mu0 = initial_placement(scene, planner.checker, rng)
            break
        except PlanningFailed:
            if c == levels[-1]:
                raise
    stage["initial_placement"] = clock() - t0
    if opts.clearance_required and scene.start is not None and keeper(opts.clearance).violations(start, wps[0]):
        raise PlanningFailed(f"segment 0: the scene's [start] placement is closer to an obstacle or another base "
                             f"than the clearance {opts.clearance:g} m", segment=0, reason="start within the clearance")
    if mu0 <= opts.mu_min or checker.violations(start, wps[0]) != 0:
        raise PlanningFailed(f"segment 0: the start placement is not valid at way-point 0 (µ {mu0:.2f} N, "
                             f"{', '.join(describe(int(checker.violations(start, wps[0])))) or 'no collision'})",
                             segment=0, reason="invalid start")
    # the reachability check searched the whole floor; where obstacles and walls close off parts of it
    # from the start placement, a way-point whose every placement found needs a base there is unreachable
    t0 = clock()
    reach = reach_margins(scene, checker, start, seed=opts.seed, mu_min=opts.mu_min, found=found)
    for k in range(1, wps.shape[0]) if reach is not None else ():
        mu_k, closed = reach[0][k], reach[1]
        if mu_k <= opts.mu_min:
            best = (f"best µ {mu_k:.2f} N" if math.isfinite(mu_k)
                    else "none of the placements tried is collision-free")
            chosen = "" if scene.start is not None else (" (the scene gives no [start]: the one found at "
                                                         "way-point 0; a [start] with a base there may do)")
            raise PlanningFailed(
                f"segment {k - 1}: way-point {k} {wps[k].tolist()} is unreachable from the start placement: every "
                f"base placement with µ > {opts.mu_min:g} N that the search found there puts a base in a part of "
                f"the floor that obstacles and walls close off from the start placement{chosen} "
                f"({len(closed)} such part(s), the largest {closed[0]:.3g} m² of room for a base centre); with "
                f"every base where the bases can drive: {best}", segment=k - 1,
                reason="way-point unreachable from the start")
    stage["reachability"] += clock() - t0

    def tell(kind, i, **kw):
        if progress:
            progress(ProgressEvent(kind, i, n_seg, clock() - t_start, **kw))

    # µ as the objective: each segment is tried with raised thresholds first (MarginOptions)
    bound = float(margins.min()) if opts.margin.enabled else None

    parts_b, parts_p, parts_seg, records, used = [start[None]], [wps[0][None]], [np.array([0])], [], []
    cur, n_before = start, 1
    # the platform mass each segment is planned with: its own, or the next segment's where the bases it
    # left could not hold the next mass (a pick): that segment is planned again, ending where they can
    plan_robot, starts, sizes = list(robots), [], []
    raws = []                         # per segment: the planner's output before the post-optimisation, c, robot,
    #                                   forward only (a sampling rung with the dubins model)
    def clearing_move(i, cur):
        """Where segment i - 1 was planned with a smaller clearance than the preferred one and ended within
        the preferred one: a move of its bases, the platform held at way-point i, to a nearby placement
        that keeps it (:func:`~.placement.clear_placement`), by the direct motion of the post-optimisation
        (:func:`~.optimise.direct_motion`: every base turns onto its chord, drives it and turns back;
        forward only for the ``dubins`` model), valid with segment i - 1's clearance, µ above
        :data:`CLEAR_MU_SHARE` of its smallest. Segment i is then tried with the preferred clearance
        from there; only where that solves it is the move appended to segment i - 1
        (:func:`commit_move`): without it the smaller clearance would pass from segment to segment. None where no such move is needed or found; else
        (bases (k + 1, 4, 3), platform (k + 1, 3), µ (k + 1,), the clearance, µ of the placement)."""
        c_prev, c = used[-1], levels[0]
        if (payload or c <= c_prev or not keeper(c).violations(cur, wps[i])
                or within_clearance(scene, wps[i], c) or within_clearance(scene, wps[i + 1], c)):
            return None
        floor = max(opts.mu_min, CLEAR_MU_SHARE * records[-1].mu_min)
        new, mu_new = clear_placement(keeper(c), wps[i], cur, np.random.default_rng([opts.seed, i, 47]),
                                      above=floor)
        if new is None:
            return None
        path, plat = direct_motion(cur, wps[i], new, wps[i], forward_only=raws[-1][5])
        mu = capacity_margin(path, plat, robots[i - 1])
        if not ValidityEvaluator(keeper(c_prev), floor).path_ok(path, plat, mu):
            return None
        return path, plat, mu, c, mu_new

    def commit_move(i, move):
        """Append :func:`clearing_move`'s move to segment i - 1 (its samples, planner output, record)."""
        nonlocal n_before
        path, plat, mu, c, mu_new = move
        k = path.shape[0] - 1
        prev = records[-1]
        parts_b[-1] = np.concatenate([parts_b[-1], path[1:]])
        parts_p[-1] = np.concatenate([parts_p[-1], plat[1:]])
        parts_seg[-1] = np.concatenate([parts_seg[-1], np.full(k, i - 1)])
        rb, rp, rmu, *rest = raws[-1]
        raws[-1] = (np.concatenate([rb, path[1:]]), np.concatenate([rp, plat[1:]]), np.concatenate([rmu, mu[1:]]),
                    *rest)
        sizes[-1] += k
        n_before += k
        details = {**prev.details, "cleared": {"clearance": c, "samples": k, "mu": mu_new}}
        if "optimise" in details:
            # the segment as it stands now: the cost its second pass (plan_floor) must beat
            whole_b = np.concatenate([starts[i - 1][None], parts_b[-1]])
            whole_p = np.concatenate([wps[i - 1][None], parts_p[-1]])
            details["optimise"] = {**details["optimise"],
                                   "cost_after": path_cost(whole_b, whole_p, plan_robot[i - 1])}
        records[-1] = replace(prev, sample_stop=prev.sample_stop + k, mu_min=min(prev.mu_min, float(mu.min())),
                              details=details)

    i = 0
    while i < n_seg:
        tell("segment", i)
        move = clearing_move(i, cur) if i > 0 else None
        report = (lambda done, total, what, i=i: tell("step", i, done=done, total=total, what=what)) if progress else None
        trials = []
        rob = plan_robot[i]
        starts[i:] = [cur]
        mu_start = float(capacity_margin(cur, wps[i], robots[i]))
        stop, mu_stop = cur, mu_start          # where segment i - 1 stopped (a move may start it elsewhere)
        if payload and mu_start <= opts.mu_min:
            if i > 0 and plan_robot[i - 1] == robots[i - 1] != robots[i]:
                plan_robot[i - 1] = robots[i]
                for part in (parts_b, parts_p, parts_seg):
                    part.pop()
                raws.pop()
                records.pop()
                used.pop()
                n_before -= sizes.pop()
                i -= 1
                cur = starts[i]
                continue
            raise PlanningFailed(
                f"segment {i}: the bases that reached way-point {i} {wps[i].tolist()} cannot hold the platform with "
                f"its payload ({robots[i].platform_mass:g} kg): µ = {mu_start:.3f} N <= {opts.mu_min:g} N there"
                + (f" (segment {i - 1} was planned again with that mass, in vain)" if i > 0 else ""),
                segment=i, reason="payload too heavy")
        failures = []                 # (rung, the failed SegmentPlan) at mu_min, for the message
        # the next segment's highest threshold, below the µ of its start placement (the one this
        # segment ends at): a wish for where the planner picks the end placement
        end_mu = max(thresholds(opts, bound, math.inf)) if i < n_seg - 1 and opts.margin.enabled else 0.0
        wall = line_blockers(scene, wps[i], wps[i + 1])
        moved = False
        for r, rung in enumerate(rungs):
            if wall and len(rungs) > 1 and rung.options.planner == "greedy":
                # the greedy climb and its platform path follow the straight line, which a tall obstacle
                # stops (minutes of local search that cannot succeed): the ladder goes on without it (greedy's
                # routed attempt could pass, but on the hard scenes' such segments the sampling rungs kept
                # as much µ or more, mostly sooner: docs/quality_history.md)
                why = f"skipped: the straight line passes {_names(wall)}, taller than the cable exits"
                trials.append({"rung": rung.name, "reason": why})
                failures.append((rung, SegmentPlan.failed(f"segment {i}: greedy {why}", why)))
                continue
            for c in levels:
                # with the preferred clearance from where the move to a placement that keeps it ends
                moved = move is not None and c == levels[0]
                cur, mu_start = (move[0][-1], float(capacity_margin(move[0][-1], wps[i], robots[i]))) if moved \
                    else (stop, mu_stop)
                # a preferred clearance that the segment's start or target cannot have is skipped
                if c != levels[-1] and (keeper(c).violations(cur, wps[i]) or within_clearance(scene, wps[i + 1], c)):
                    if r == 0:
                        trials.append({"clearance": c,
                                       "reason": "the segment's start or target is within the clearance"})
                    continue
                missed = []           # the raised thresholds that failed: a solved path may be lifted to them
                for tau in thresholds(rung.options, bound, mu_start) if rung.raise_mu else [opts.mu_min]:
                    p, o = planner_for(tau, c, rob, r)
                    t0 = clock()
                    # progress names the try: the planners count their attempts afresh at each threshold
                    step = (None if report is None else
                            lambda done, total, what, tau=tau, c=c: report(
                                done, total, f"µ > {tau:.2f} N" + (f", clearance {c:g} m" if c else "") + f": {what}"))
                    out = p.plan(SegmentTask(i, cur, wps[i], wps[i + 1], scene_of(rob), o, clock, step,
                                             end_mu=end_mu, lift_to=tuple(missed), last_resort=tau == opts.mu_min,
                                             final=i == n_seg - 1))
                    if out.solved:
                        break
                    missed.append(tau)
                    trials.append({**({"rung": rung.name} if len(rungs) > 1 else {}), "mu_floor": tau,
                                   "clearance": c, "reason": out.reason,
                                   **({"time_s": clock() - t0} if opts.timings else {})})
                    if tau == opts.mu_min and c == levels[-1]:
                        failures.append((rung, out))
                if out.solved:
                    break
                if r < len(rungs) - 1 and rung.options.planner == "ompl" and _budget_failure(out.reason):
                    # the sampling budget ran out: the ladder's next rung grows it (dropping the
                    # preferred clearance is what its last rung tries)
                    if not failures or failures[-1][1] is not out:
                        failures.append((rung, out))
                    break
            if out.solved:
                break
        if not out.solved:
            message = _failure_message(i, failures, margins, wps, scene, n_rungs=len(rungs))
            tell("failed", i, message=message)
            partial = _partial_plan(scene, opts, wps, parts_b, parts_p, parts_seg, records, robots, bound, i,
                                    message, failures, trials, stop, margins)
            raise PlanningFailed(message, segment=i, reason=failures[-1][1].reason, partial=partial)
        if moved:
            commit_move(i, move)
        starts[i] = cur
        if (opts.auto.lift_greedy and rung.options.planner == "greedy" and r + 1 < len(rungs)
                and rungs[r + 1].raise_mu):
            # greedy's segment keeps less than the ladder's top: the sampling planner's lift raises its
            # low stretches, warm-started from greedy's path (µ stays the objective)
            mu_was = float(out.mu.min())
            above = [t for t in thresholds(rungs[r + 1].options, bound, mu_start) if t > mu_was]
            if above:
                t0 = clock()
                lifter, lo = planner_for(opts.mu_min, c, rob, r + 1)
                out = lifter.lift(SegmentTask(i, cur, wps[i], wps[i + 1], scene_of(rob), lo, clock, report,
                                              end_mu=end_mu, lift_to=tuple(above), final=i == n_seg - 1), out)
                trials.append({"rung": rungs[r + 1].name, "lift_of": rung.name, "clearance": c,
                               "mu_before": mu_was, "mu_after": float(out.mu.min()),
                               **({"time_s": clock() - t0} if opts.timings else {})})
        if len(rungs) > 1:
            out.details["rung"] = rung.name
            out.details["fallback"] = r
        out.details["clearance"] = c
        if payload:
            out.details["platform_mass"] = robots[i].platform_mass
        used.append(c)
        if opts.margin.enabled or len(levels) > 1 or len(rungs) > 1:
            # a routed greedy segment was planned above the threshold its legs were given
            out.details.update(mu_floor=max(tau, out.details.get("routed", {}).get("mu_floor", tau)),
                               margin_trials=trials)
            out.times["margin_trials"] = sum(t.get("time_s", 0.0) for t in trials)
        forward = rung.options.planner == "ompl" and rung.options.ompl.base_model == "dubins"
        raw = (out.bases, out.platform, out.mu, c, rob, forward)
        if opts.optimise.enabled:
            t0 = clock()
            opt = optimise_segment(out.bases, out.platform, out.mu, ValidityEvaluator(keeper(c, rob), opts.mu_min),
                                   np.random.default_rng([opts.seed, i]), opts.optimise, forward_only=forward)
            out.bases, out.platform, out.mu = opt.bases, opt.platform, opt.mu
            out.details["optimise"] = opt.details
            out.times["optimise"] = clock() - t0
        if rob != robots[i]:
            # planned with the next segment's mass: it must hold its own too, all the way
            out.mu = capacity_margin(out.bases, out.platform, robots[i])
            if not (out.mu > opts.mu_min).all():
                raise PlanningFailed(
                    f"segment {i + 1}: the bases that reached way-point {i + 1} {wps[i + 1].tolist()} cannot hold the "
                    f"platform with its payload ({rob.platform_mass:g} kg), and segment {i} planned with that mass "
                    f"loses µ with its own ({robots[i].platform_mass:g} kg): {float(out.mu.min()):.3f} N",
                    segment=i + 1, reason="payload too heavy")
            out.details["planned_with_mass"] = rob.platform_mass
        k = out.bases.shape[0] - 1
        sizes.append(k)
        raws.append(raw)
        parts_b.append(out.bases[1:])
        parts_p.append(out.platform[1:])
        parts_seg.append(np.full(k, i))
        records.append(SegmentRecord(
            index=i, to=i + 1, planner=p.label, sample_start=0 if i == 0 else n_before,
            sample_stop=n_before + k, iterations=int(out.iterations), mu_before=out.mu_before,
            mu_after=out.mu_after, mu_min=float(out.mu.min()), history=out.history,
            time_s=out.times if opts.timings else None, details=out.details))
        for key, v in out.times.items():
            stage[key] = stage.get(key, 0.0) + v
        cur, n_before = out.bases[-1], n_before + k
        tell("segment-done", i, record=records[-1])
        i += 1

    if opts.optimise.enabled and opts.optimise.plan_floor and n_seg > 1:
        t0 = clock()
        records = _lower_to_plan_floor(records, raws, parts_b, parts_p, parts_seg, robots, keeper, opts)
        stage["optimise"] = stage.get("optimise", 0.0) + clock() - t0
    bases = _hold_still(np.concatenate(parts_b))
    plat = np.concatenate(parts_p)
    seg = np.concatenate(parts_seg)
    mu = segment_margins(bases, plat, seg, robots)
    if opts.optimise.enabled:
        # legs driven forward or in reverse, whichever turns less; one turn where a segment's last turn
        # meets the next one's first (every changed sample keeps µ above its own segment's minimum;
        # with a payload segment by segment, each with its own platform mass)
        t0 = clock()
        seg_floor = np.full(int(seg.max()) + 1, np.inf)
        np.minimum.at(seg_floor, seg, mu)
        forward = np.array([bool(raw[5]) for raw in raws])              # per segment: the dubins model's
        # where segments were planned with different clearances (a preferred one dropped where it could
        # not be kept), each keeps its own: the passes then go segment by segment, as with a payload
        mixed = len(set(used)) > 1
        by_segment = payload or mixed
        seg_ev = [ValidityEvaluator(keeper(used[k], r), opts.mu_min) for k, r in enumerate(robots)]
        if not by_segment:
            relax_ev = ValidityEvaluator(keeper(min(used)), opts.mu_min)
            nb, npl, origin = relax_headings(bases, plat, relax_ev, scene.robot, floor=seg_floor[seg] - 1e-9,
                                             forward_only=forward[seg])
        else:
            nb, npl, origin = relax_headings_by_segment(bases, plat, seg, seg_ev, scene.robot,
                                                        floor=seg_floor[seg] - 1e-9, forward_only=forward[seg])
        nseg = seg[origin]
        # then, in rounds while a round still gains (each opens shortcuts for the next): one base at a
        # time straightens what the compound shortcuts had to keep, the platform moves while the bases
        # do where the planners held it, and the components of a stretch move together where they moved
        # one after the other (with a payload each within a segment, with its own platform mass)
        nb, npl, nseg = _shortcut_rounds(nb, npl, nseg, seg_ev if by_segment else relax_ev, seg_ev, scene.robot,
                                         seg_floor - 1e-9, forward, opts,
                                         lambda kind, rnd: np.random.default_rng([opts.seed, 1 << (20 + kind), rnd]),
                                         by_segment=by_segment)
        # µ depends on the headings (the wheel contacts) and on the shortcut bases' positions: recompute,
        # and keep the relaxed plan only if no segment loses margin (as the per-segment optimisation)
        nmu = segment_margins(nb, npl, nseg, robots)
        kept = all(np.any(nseg == r.index) and nmu[nseg == r.index].min() >= seg_floor[r.index] - 1e-9
                   for r in records)
        if kept:
            bases, plat, mu, seg = nb, npl, nmu, nseg
            records = [replace(r, sample_start=0 if r.index == 0 else int(np.flatnonzero(seg == r.index)[0]),
                               sample_stop=int(np.flatnonzero(seg == r.index)[-1]) + 1,
                               mu_min=float(nmu[seg == r.index].min())) for r in records]
        stage["optimise"] = stage.get("optimise", 0.0) + clock() - t0
    def polish(b, p, first_seg, i, c, forward):
        """The assembly's passes (turns relaxed, then the rounds of partial shortcuts) on segment
        ``i`` alone: ``b`` (K, 4, 3), ``p`` (K, 3) from the sample it starts at (segment
        ``first_seg``'s last, or the plan's first) to its end; every sample keeps the segment's
        smallest µ, the end points stay. Returns the bases and platform, as they came where the
        passes would move an end point or lower µ."""
        ev = ValidityEvaluator(keeper(c, robots[i]), opts.mu_min)
        floor = float(capacity_margin(b, p, robots[i]).min()) - 1e-9
        k = b.shape[0]
        nb, npl, origin = relax_headings(b, p, ev, robots[i], floor=np.full(k, floor), forward_only=forward)
        if not (origin[0] == 0 and origin[-1] == k - 1 and np.array_equal(nb[0], b[0])
                and np.array_equal(nb[-1], b[-1])):
            nb, npl = b, p
        sseg = np.full(nb.shape[0], i)
        sseg[0] = first_seg
        n_ids = max(i, int(first_seg)) + 1
        nb, npl, _ = _shortcut_rounds(nb, npl, sseg, ev, ev, robots[i], np.full(n_ids, floor),
                                      np.full(n_ids, forward), opts,
                                      lambda kind, rnd: np.random.default_rng([opts.seed, 1 << 23, i, kind, rnd]))
        if (np.array_equal(nb[0], b[0]) and np.array_equal(nb[-1], b[-1]) and np.array_equal(npl[0], p[0])
                and np.array_equal(npl[-1], p[-1]) and float(capacity_margin(nb, npl, robots[i]).min()) >= floor):
            return nb, npl
        return b, p

    def lift_one(bases, plat, seg, i, level, second, share, r, deadline):
        """Segment ``i`` of the plan lifted (its stretches below thresholds up to what its end
        placements allow, at most :data:`BOTTLENECK_ABOVE` x ``second``, planned again), optimised
        again and polished; each threshold of the lift within ``share`` of the stage's time left
        (a soft budget: the optimisation and the passes are not timed). Returns (bases, plat, seg,
        note), the arrays None where its µ min does not rise above ``level`` (its end points stay),
        the note too where no threshold lies between its µ min and what it can keep."""
        from .sampling.planner import LIFT_TIME_FACTOR          # (the rung's planner has loaded it)
        lo, hi, m = span(bases, plat, seg, i)
        b, p = bases[lo:hi], plat[lo:hi]
        cur = float(m.min())
        note = {"mu_before": cur, "kept": False}
        cap = min(end_cap(m, i), BOTTLENECK_ABOVE * second)
        levels = {t for t in thresholds(rungs[r].options, bound, math.inf) if cur < t < cap}
        if math.isfinite(cap) and cap > cur:
            levels.add(cur + BOTTLENECK_SHARE * (cap - cur))
        if not levels:
            return None, None, None, None
        c = used[i]
        lifter, lo_opts = planner_for(opts.mu_min, c, robots[i], r)
        # each threshold of the lift within its share of what the stage has left
        lo_opts = replace(lo_opts, margin=replace(lo_opts.margin, trial_time_limit=min(
            lo_opts.margin.trial_time_limit, share * (deadline - clock()) / LIFT_TIME_FACTOR)))
        out = lifter.lift(SegmentTask(i, b[0], wps[i], wps[i + 1], scene_of(robots[i]), lo_opts, clock, None,
                                      lift_to=tuple(sorted(levels)), final=i == n_seg - 1),
                          SegmentPlan(Status.SOLVED, b.copy(), p.copy(), m.copy()))
        note["tries"] = (out.details.get("lift") or {}).get("tries", [])
        # (the last segment may end at another placement: no segment starts there)
        if not (float(out.mu.min()) > level and np.array_equal(out.platform[-1], p[-1])
                and (i == n_seg - 1 or np.array_equal(out.bases[-1], b[-1]))):
            return None, None, None, note
        forward = bool(raws[i][5])
        opt = optimise_segment(out.bases, out.platform, out.mu, ValidityEvaluator(keeper(c, robots[i]), opts.mu_min),
                               np.random.default_rng([opts.seed, i, 2]), opts.optimise, forward_only=forward)
        nb, npl = polish(opt.bases, opt.platform, seg[lo], i, c, forward)
        new_b = _hold_still(np.concatenate([bases[:lo], nb, bases[hi:]]))
        new_p = np.concatenate([plat[:lo], npl, plat[hi:]])
        new_s = np.concatenate([seg[:lo], [seg[lo]], np.full(nb.shape[0] - 1, i), seg[hi:]])
        return new_b, new_p, new_s, note

    def span(bases, plat, seg, i):
        """Segment ``i`` of the plan: (lo, hi, m), its samples ``bases[lo:hi]`` from its start
        placement's (the previous segment's last) to its end placement's, and µ there (hi - lo,) [N]."""
        idx = np.flatnonzero(seg == i)
        lo, hi = max(int(idx[0]) - 1, 0), int(idx[-1]) + 1
        return lo, hi, capacity_margin(bases[lo:hi], plat[lo:hi], robots[i])

    def end_cap(m, i):
        """The most segment ``i`` (µ ``m`` along its :func:`span`) can keep with its end points fixed:
        µ at its start placement and (but the last segment's) at its end placement [N]."""
        return min(float(m[0]), float(m[-1]) if i < n_seg - 1 else math.inf)

    def lift_bottleneck(bases, plat, mu, seg, records, r):
        """µ as the objective once more, on the assembled plan: the segment that holds its smallest µ
        is lifted by the sampling rung ``r`` (its stretches below thresholds up to what its end
        placements allow planned again, :meth:`~.sampling.planner.OmplSegmentPlanner.lift`), optimised
        again (:func:`~.optimise.optimise_segment`) and spliced in, together with every other segment
        whose µ min lies within :data:`BOTTLENECK_GAIN` of it (the plan's smallest µ rises only if they
        all do); then the next lowest, ``margin.bottleneck_lifts`` segments at most, until a lift gains
        nothing (a segment's own samples between the way-points change, its end points never but the
        last segment's end placement)."""
        done = set()
        deadline = clock() + BOTTLENECK_TIME_FACTOR * opts.margin.trial_time_limit
        while len(done) < opts.margin.bottleneck_lifts:
            if deadline - clock() <= 0.05:
                break
            i = int(seg[int(np.argmin(mu))])
            seg_mu = [float(mu[seg == q].min()) for q in range(n_seg)]
            cur = float(span(bases, plat, seg, i)[2].min())
            level = (1.0 + BOTTLENECK_GAIN) * cur
            # the segments that hold the plan's µ min about as low rise together, or the plan's does not
            group = [i] + sorted((q for q in range(n_seg) if q != i and seg_mu[q] <= level), key=lambda q: seg_mu[q])
            second = min((seg_mu[q] for q in range(n_seg) if q not in group), default=math.inf)
            if (len(done) + len(group) > opts.margin.bottleneck_lifts
                    or any(q in done or plan_robot[q] != robots[q] for q in group)
                    or any(end_cap(span(bases, plat, seg, q)[2], q) <= level for q in group)):
                break                 # (a segment whose end placements hold no more cannot rise above the level)
            done.update(group)
            t0 = clock()
            new_b, new_p, new_s, new_mu, notes = bases, plat, seg, mu, {}
            for k, q in enumerate(group):
                if deadline - clock() <= 0.05:
                    new_b = None      # the stage's time is up: the group fails, the plan stays
                    break
                new_b, new_p, new_s, note = lift_one(new_b, new_p, new_s, q, level, second, 1.0 / (len(group) - k),
                                                     r, deadline)
                if note is not None:
                    notes[q] = note
                if new_b is None:
                    break
                new_mu = segment_margins(new_b, new_p, new_s, robots)
            if not notes:
                break                 # no threshold between the bottleneck's µ and what it can keep
            gained = new_b is not None
            if gained:
                cost, new_cost = path_cost(bases, plat, scene.robot), path_cost(new_b, new_p, scene.robot)
                mu_gain = float(new_mu.min()) / float(mu.min()) - 1.0
                for q in group:
                    notes[q].update(mu_after=float(new_mu[new_s == q].min()), cost_before=cost, cost_after=new_cost)
                # kept where the plan's smallest µ rises by BOTTLENECK_GAIN of it at least, and by a larger
                # share than the plan's cost (the time law's duration and the reversals, path_cost) grows:
                # a stretch planned again may bring turns and reversals that the passes cannot take out
                gained = mu_gain >= BOTTLENECK_GAIN and mu_gain > new_cost / cost - 1.0
                if gained:
                    # the gate's rules on the candidate: a lift never turns a plan into a rejected one
                    cand = Samples(np.arange(new_b.shape[0], dtype=np.float64), new_s, new_b, new_p, new_mu)
                    gained = validate_samples(cand, wps, checker, robots=robots if payload else None).ok
                if gained:
                    bases, plat, seg, mu = new_b, new_p, new_s, new_mu
                    for q in group:
                        notes[q]["kept"] = True
            if opts.timings:
                for q in notes:
                    notes[q]["time_s"] = clock() - t0
            if len(group) > 1:
                for q in notes:
                    notes[q]["with"] = [g for g in group if g != q]
            records = [replace(q, sample_start=0 if q.index == 0 else int(np.flatnonzero(seg == q.index)[0]),
                               sample_stop=int(np.flatnonzero(seg == q.index)[-1]) + 1,
                               mu_min=float(mu[seg == q.index].min()),
                               details={**q.details, "bottleneck_lift": notes[q.index]} if q.index in notes
                               else q.details)
                       for q in records]
            if not gained:
                break
        return bases, plat, mu, seg, records

    lifter_rung = next((k for k, g in enumerate(rungs) if g.options.planner == "ompl" and g.raise_mu), None)
    if opts.margin.enabled and opts.optimise.enabled and lifter_rung is not None and opts.margin.bottleneck_lifts:
        t0 = clock()
        bases, plat, mu, seg, records = lift_bottleneck(bases, plat, mu, seg, records, lifter_rung)
        stage["bottleneck_lift"] = clock() - t0
    # µ before and after each segment as the final plan has them (the post-optimisation may have turned
    # the bases at the way-points): the start placement with the platform at the target, and the last sample
    records = [replace(r, mu_before=float(capacity_margin(bases[max(r.sample_start - 1, 0)], wps[r.to], robots[r.index])),
                       mu_after=float(mu[r.sample_stop - 1])) for r in records]
    samples = Samples(np.arange(bases.shape[0], dtype=np.float64), seg, bases, plat, mu)
    t0 = clock()
    report = validate_samples(samples, wps, checker, robots=robots if payload else None)
    stage["validation"] = clock() - t0
    if not report.ok:
        v = report.first(1)[0]
        raise PlanningFailed(f"the validation gate rejected the plan: {v} ({report.summary()})",
                             segment=v.segment, reason=str(v))
    lb, lp = path_lengths(bases, plat)
    stats = PlanStats(success=True, mu_min=float(mu.min()), mu_mean=float(mu.mean()), base_path_length=lb,
                      platform_path_length=lp, n_samples=int(bases.shape[0]), seed=int(opts.seed), timed=False,
                      validated=True, mu_bound=None if bound is None else float(bound), clearance=float(min(used)))
    if opts.timings:
        stats.plan_time_s = clock() - t_start
        stats.stage_time_s = stage
    return Plan(scene=scene.name, planner=opts.label, robot=scene.robot, waypoints=wps,
                tasks=tuple(w.task for w in scene.waypoints), bounds=np.asarray(scene.bounds, dtype=np.float64),
                obstacles=tuple(Obstacle(o.name, tuple(o.center), o.radius, o.height) for o in scene.obstacles),
                samples=samples, segments=tuple(records), stats=stats)


def _shortcut_rounds(bases, plat, seg, base_ev, seg_ev, robot, floor, fixed, opts: PlanOptions, rng, *,
                     by_segment: bool = False):
    """The rounds of partial shortcuts, while a round still gains :data:`ROUND_GAIN` of the plan's
    cost (each opens shortcuts for the next): one base at a time (``base_ev``; ``by_segment``: each
    within its segment), the platform while the bases move (``seg_ev``, one evaluator or one per
    segment), and the components of a stretch together. ``bases`` (T, 4, 3), ``plat`` (T, 3),
    ``seg`` (T,) segment ids; ``floor`` and ``fixed`` (forward only) per segment id; ``rng(kind,
    round)`` the generator of pass ``kind`` (0 bases, 1 platform, 2 coordinated). Returns the bases,
    platform and segment ids (the coordinated shortcuts change the number of samples)."""
    cost = path_cost(bases, plat, robot)
    for rnd in range(opts.optimise.rounds):
        bases, _ = base_shortcuts(bases, plat, base_ev, robot, rng(0, rnd),
                                  int(round(opts.optimise.base_tries * bases.shape[0])),
                                  floor=floor[seg], fixed=fixed[seg], segment=seg if by_segment else None)
        if opts.optimise.platform_tries > 0:
            plat, _ = platform_shortcuts(bases, plat, seg, seg_ev, robot, rng(1, rnd),
                                         int(round(opts.optimise.platform_tries * bases.shape[0])),
                                         floor=floor[seg])
        if opts.optimise.coordinated_tries > 0:
            bases, plat, seg, _ = coordinated_shortcuts(bases, plat, seg, seg_ev, robot, rng(2, rnd),
                                                        int(round(opts.optimise.coordinated_tries * bases.shape[0])),
                                                        floor=floor)
        new_cost = path_cost(bases, plat, robot)
        gain, cost = cost - new_cost, new_cost
        if gain < ROUND_GAIN * cost:
            break
    return bases, plat, seg


@dataclass(frozen=True)
class Rung:
    """One step of the ladder a segment is given to: ``name`` (as the segment record names it),
    the run's ``options`` for it (``planner`` "greedy" or "ompl"), and whether it first tries the
    raised thresholds of µ as the objective (``raise_mu``) or only asks for ``mu_min``."""

    name: str
    options: PlanOptions
    raise_mu: bool = True


def ladder(opts: PlanOptions) -> list[Rung]:
    """The planners each segment is given to, in order, until one solves it.

    ``planner="greedy"`` or ``"ompl"``: that planner alone. ``"auto"`` (:class:`~.options.AutoOptions`):
    the greedy planner (when ``auto.greedy``), then the sampling planner once per budget factor of
    ``auto.growth``: ``ompl.iterations`` and ``ompl.time_limit`` times the factor, with seeds
    ``auto.seed_stride`` apart from one rung to the next; the first sampling rung keeps µ as the
    objective, the later ones only look for a path with µ > ``mu_min``.
    """
    if opts.planner != "auto":
        return [Rung(opts.label, opts)]
    out = [Rung("greedy", replace(opts, planner="greedy"))] if opts.auto.greedy else []
    o = opts.ompl
    for k, g in enumerate(opts.auto.growth):
        seed = (opts.seed + k * opts.auto.seed_stride) % (MAX_SEED + 1)
        name = f"ompl:{o.planner}" + ("" if g == 1 else f" x{g:g}")
        budget = _grown(o, g)
        out.append(Rung(name, replace(opts, planner="ompl", ompl=budget, seed=seed), raise_mu=k == 0))
    return out


def _grown(o, g: float):
    """The sampling budget ``o`` (OmplOptions) with its iterations and time limit times ``g``."""
    return replace(o, iterations=None if o.iterations is None else max(1, int(round(o.iterations * g))),
                   time_limit=None if o.time_limit is None else o.time_limit * g)


#: The threshold at ``margin.start_share`` of the start's µ is tried where it lies more than this
#: share of the µ bound above the next threshold down (the highest level kept, else ``mu_min``).
START_LEVEL_GAP = 0.05


def thresholds(opts: PlanOptions, bound: float | None, mu_start: float) -> list[float]:
    """The validity thresholds τ [N] a segment is tried with, largest first; ``opts.mu_min`` last.

    The raised ones are the fractions ``opts.margin.schedule`` of the scene's µ bound (for
    ``opts.planner == "greedy"`` with ``opts.margin.greedy_extra`` merged in) that lie above
    ``mu_min`` and below µ of the segment's start placement (a path cannot keep more than its start);
    where the start's µ (> 0) lies at or below a level, ``opts.margin.start_share`` of it comes first
    if it lies more than :data:`START_LEVEL_GAP` of the bound above the next threshold (the highest
    level kept, else ``mu_min``).
    """
    if not opts.margin.enabled or bound is None or not math.isfinite(bound):
        return [opts.mu_min]
    fracs = set(opts.margin.schedule) | (set(opts.margin.greedy_extra) if opts.planner == "greedy" else set())
    raised = [f * bound for f in sorted(fracs, reverse=True)]
    out = [t for t in raised if opts.mu_min < t < mu_start]
    share = opts.margin.start_share
    if share > 0 and 0 < mu_start < math.inf and bound > 0 and raised[0] >= mu_start:
        # the start caps the schedule: a threshold just below its µ first, where the next level
        # down lies far below it
        t = share * mu_start
        if t > (out[0] if out else opts.mu_min) + START_LEVEL_GAP * bound:
            out.insert(0, t)
    return out + [opts.mu_min]


def raised_options(opts: PlanOptions, tau: float) -> PlanOptions:
    """The options of a try with threshold ``tau``: ``mu_min = tau`` and, above the user's floor, the
    sampling planner's quick budget of :class:`~mcdpr_ompl.options.MarginOptions`."""
    if tau == opts.mu_min:
        return opts
    m, o = opts.margin, opts.ompl
    quick = replace(o, iterations=min(o.iterations or m.trial_iterations, m.trial_iterations), attempts=1,
                    time_limit=min(o.time_limit or m.trial_time_limit, m.trial_time_limit))
    return replace(opts, mu_min=float(tau), ompl=quick)


def segment_planner(scene: Scene, opts: PlanOptions, checker: CollisionChecker) -> SegmentPlanner:
    """The segment planner ``opts.planner`` names, for this scene (the OMPL one loads ``ompl``)."""
    if opts.planner == "greedy":
        from .greedy_planner import GreedySegmentPlanner
        return GreedySegmentPlanner(scene, opts, checker)
    from .sampling.planner import OmplSegmentPlanner
    return OmplSegmentPlanner(scene, opts, checker)


def initial_placement(scene: Scene, checker: CollisionChecker, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """The scene's ``[start]`` placement, or the best placement found for the first way-point.

    Returns bases (4, 3) and their µ [N] with the platform at way-point 0.
    """
    p0 = scene.waypoint_array[0]
    if scene.start is not None:
        start = np.asarray(scene.start, dtype=np.float64)
        return start, float(capacity_margin(start, p0, checker.robot))
    best, mu, _ = search_placement(checker, p0, rng)          # the reachability check's search
    if best is None or mu <= 0:
        margin = max(checker.base_margin, checker.cable_margin)
        raise PlanningFailed(
            f"no wrench-feasible, collision-free initial base placement found for way-point 0 "
            f"(best µ {mu:.2f} N" + (f", with a clearance of {margin:g} m)" if margin else ")"),
            segment=0, reason="initial placement")
    return best, mu


def _names(names, most: int = 6) -> str:
    names = list(names)
    return ", ".join(names[:most]) + (f" and {len(names) - most} more" if len(names) > most else "")


def _failure_message(i: int, failures: list, margins: np.ndarray, wps: np.ndarray, scene: Scene, *,
                     n_rungs: int) -> str:
    """What failed on segment ``i`` after search, and what a user can do about it.

    ``failures``: (rung, failed SegmentPlan) of every rung at ``mu_min``; ``margins``: the best µ the
    placement search found at each way-point (both ends are reachable, or planning would not have
    started).
    """
    rung, last = failures[-1]
    head = last.message if n_rungs == 1 else (
        f"segment {i} (way-point {i} -> {i + 1}): every planner of the ladder failed: "
        + "; ".join(f"{r.name}: {o.reason}" for r, o in failures))
    ends = f"both way-points are reachable (best µ {margins[i]:.2f} N and {margins[i + 1]:.2f} N)"
    wall = line_blockers(scene, wps[i], wps[i + 1])
    blocked = (f"; the straight line passes {_names(wall)}, taller than the cable exits: the platform and its "
               f"cables must go round" if wall else "")
    budget = any(_budget_failure(o.reason) for _, o in failures)
    hint = ("; budget used up: try a larger --time-limit / --iterations" + ("" if n_rungs > 1 else
                                                                             " or --planner auto")
            if budget else ("" if n_rungs > 1 else "; try --planner auto"))
    return f"{head}. Diagnosis: {ends}{blocked}{hint}"


def _budget_failure(reason: str) -> bool:
    """The sampling planner's reason says its budget (time or iterations) ran out."""
    return reason.startswith(("time limit", "no exact solution")) or ": no exact solution within" in reason


def _lower_to_plan_floor(records, raws, parts_b, parts_p, parts_seg, robots, keeper, opts) -> list:
    """The second pass of the post-optimisation (:attr:`~.options.OptimiseOptions.plan_floor`).

    Each segment whose smallest µ lies above the plan's smallest is optimised again from the
    planner's output (``raws``: bases, platform, µ, clearance, robot, forward only per segment) with the floor
    lowered to the plan's smallest µ, on its own seeded generator; the result replaces the segment
    in ``parts_b``, ``parts_p``, ``parts_seg`` (in place) where it costs less
    (:func:`~.optimise.path_cost`). Segments planned with another segment's platform mass keep
    theirs. Returns the records with the new sample ranges, smallest µ and what was done
    (``details["optimise"]["plan_floor"]``).
    """
    floor = min(r.mu_min for r in records)
    out = []
    for i, (rec, (rb, rp, rmu, c, rob, forward)) in enumerate(zip(records, raws)):
        if rob != robots[i] or rec.mu_min <= floor + 1e-9 or "optimise" not in rec.details:
            out.append(rec)
            continue
        t0 = time.perf_counter()
        opt = optimise_segment(rb, rp, rmu, ValidityEvaluator(keeper(c, rob), opts.mu_min),
                               np.random.default_rng([opts.seed, i, 1]), opts.optimise, floor=floor - 1e-9,
                               forward_only=forward)
        # the first pass's result is the segment as it stands: its cost is on the record
        cost, cost_now = path_cost(opt.bases, opt.platform, rob), float(rec.details["optimise"]["cost_after"])
        used = bool(opt.details["used"]) and cost < cost_now and float(opt.mu.min()) >= floor - 1e-9
        details = {**rec.details, "optimise": {**rec.details["optimise"], "plan_floor": {
            "floor": float(opt.details["floor"]), "cost_before": cost_now, "cost_after": cost if used else cost_now,
            "used": used}}}
        times = rec.time_s
        if times is not None:
            times = {**times, "optimise": times.get("optimise", 0.0) + time.perf_counter() - t0}
        if used:
            k = opt.bases.shape[0] - 1
            parts_b[i + 1], parts_p[i + 1], parts_seg[i + 1] = opt.bases[1:], opt.platform[1:], np.full(k, i)
            rec = replace(rec, mu_min=float(opt.mu.min()))
        out.append(replace(rec, details=details, time_s=times))
    n = 1
    for i, rec in enumerate(out):
        k = parts_b[i + 1].shape[0]
        out[i] = replace(rec, sample_start=0 if i == 0 else n, sample_stop=n + k)
        n += k
    return out


def _partial_plan(scene, opts, wps, parts_b, parts_p, parts_seg, records, robots, bound, i, message, failures,
                  trials, cur, margins) -> Plan:
    """The run up to the failure of segment ``i``: the solved segments' samples (not validated as a
    plan), and a ``failure`` record of where the failing segment stopped; ``stats.success`` is False."""
    bases, plat = np.concatenate(parts_b), np.concatenate(parts_p)
    seg = np.concatenate(parts_seg)
    mu = segment_margins(bases, plat, seg, robots)
    stuck = []
    for rung, o in failures:
        entry = {"planner": rung.name, "reason": o.reason, "message": o.message}
        if o.bases is not None and o.platform is not None and len(o.bases) > 1:
            entry["reached"] = {"bases": o.bases, "platform": o.platform}
        if "stopped_at" in o.details:
            entry["stopped_at"] = o.details["stopped_at"]
        stuck.append(entry)
    failure = {"segment": i, "from": i, "to": i + 1, "message": message, "start_bases": cur,
               "best_mu_from": float(margins[i]), "best_mu_to": float(margins[i + 1]),
               "attempts": trials, "planners": stuck}
    lb, lp = path_lengths(bases, plat)
    stats = PlanStats(success=False, mu_min=float(mu.min()), mu_mean=float(mu.mean()), base_path_length=lb,
                      platform_path_length=lp, n_samples=int(bases.shape[0]), seed=int(opts.seed), timed=False,
                      validated=False, mu_bound=None if bound is None else float(bound),
                      extra={"failure": failure})
    samples = Samples(np.arange(bases.shape[0], dtype=np.float64), seg, bases, plat, mu)
    return Plan(scene=scene.name, planner=opts.label, robot=scene.robot, waypoints=wps,
                tasks=tuple(w.task for w in scene.waypoints), bounds=np.asarray(scene.bounds, dtype=np.float64),
                obstacles=tuple(Obstacle(o.name, tuple(o.center), o.radius, o.height) for o in scene.obstacles),
                samples=samples, segments=tuple(records), stats=stats)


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
        for a, b in true_runs(step[:, j] < tol):        # steps a .. b-1 are small: samples a .. b
            if math.hypot(*(bases[b, j, :2] - bases[a, j, :2])) < tol:
                out[a + 1:b + 1, j, :2] = bases[a, j, :2]
    return out
