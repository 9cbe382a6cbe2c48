"""Solving one segment: OMPL's SimpleSetup, the planner, the budget, the path handed back."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from ..errors import InputError
from ..motion import wrap_angle
from ..options import OmplOptions
from ..robot import N_BASES, Robot
from .goal import PlatformGoal, goal_pool
from .objectives import build_objective
from .problem import SegmentProblem, SegmentResult
from .simplification import dense_states, path_cost, simplify_path, unwrap_yaw
from .space import arrays_to_state, build_space, states_to_arrays
from .validity import BatchMotionValidator, MotionEvaluator, ValidityChecker

__all__ = ["PLANNERS", "DEFAULT_PLANNER", "plan_segment"]

#: Default extension range of the tree planners, in the space's metric [m].
DEFAULT_RANGE = 0.5
#: Improvement rounds (perturbPath + reduceVertices) with an iteration budget (reproducible), and
#: the cap with a wall-clock budget (they then run until the segment's time_limit).
IMPROVE_ROUNDS = 8
MAX_IMPROVE_ROUNDS = 200
#: With a wall-clock budget, optimising planners get this share of time_limit for solve() and
#: the rest goes to the improvement rounds.
SOLVE_SHARE = 0.7
#: Sparse tree output: at most this many platform edges.
MAX_TREE_EDGES = 2000
#: Planner used when none is named.
DEFAULT_PLANNER = OmplOptions.planner


@dataclass(frozen=True)
class _PlannerInfo:
    allocate: Callable
    optimizing: bool        # improves the solution until the budget ends
    has_iterations: bool    # planner.numIterations() exists
    has_best_cost: bool     # planner.bestCost() exists
    range_: bool            # planner.setRange() exists


_INFO = {
    "RRTConnect": _PlannerInfo(og.RRTConnect, False, False, False, True),
    "RRT": _PlannerInfo(og.RRT, False, False, False, True),
    "RRTstar": _PlannerInfo(og.RRTstar, True, True, True, True),
    "InformedRRTstar": _PlannerInfo(og.InformedRRTstar, True, True, True, True),
    "SORRTstar": _PlannerInfo(og.SORRTstar, True, True, True, True),
    "BITstar": _PlannerInfo(og.BITstar, True, True, True, False),
}

#: OMPL planner name -> allocator ``(SpaceInformation) -> Planner`` (the names this module runs).
PLANNERS: dict[str, Callable] = {name: info.allocate for name, info in _INFO.items()}


class _Progress:
    """Termination condition (iterations and/or wall clock) that also records the best cost.

    ``first_share`` (0 < share <= 1, or None): a planner that reports its best cost and has none
    yet stops once it has used this share of either budget (``stopped_by`` "first-solution
    deadline").
    """

    def __init__(self, planner, info: _PlannerInfo, time_limit, iterations, stall=0, first_share=None):
        self.planner = planner
        self.info = info
        self.time_limit = time_limit
        self.iterations = iterations
        self.stall = stall
        share = first_share if first_share is not None and info.has_best_cost else None
        self.first_time = None if share is None or time_limit is None else share * time_limit
        self.first_iterations = None if share is None or iterations is None else share * iterations
        self._improved_at = 0
        self.calls = 0
        self.t0 = time.perf_counter()
        self.best_cost: list[list[float]] = []
        self.first_solution_s = None
        self._last = None
        self.stopped_by = None

    def iteration_count(self) -> int:
        return int(self.planner.numIterations()) if self.info.has_iterations else self.calls

    def __call__(self) -> bool:
        self.calls += 1
        now = time.perf_counter() - self.t0
        if self.info.has_best_cost:
            c = self.planner.bestCost().value()
            if c != self._last and math.isfinite(c):
                self._last = c
                self.best_cost.append([now, c])
                self._improved_at = self.iteration_count()
                if self.first_solution_s is None:
                    self.first_solution_s = now
            # an anytime planner whose best cost stopped improving: done (counted in iterations)
            if self.stall and self._last is not None and self.iteration_count() - self._improved_at >= self.stall:
                self.stopped_by = "stall"
                return True
            # no first solution within its share of the budget: done (the caller hands over)
            if self._last is None and ((self.first_time is not None and now >= self.first_time) or
                                       (self.first_iterations is not None
                                        and self.iteration_count() >= self.first_iterations)):
                self.stopped_by = "first-solution deadline"
                return True
        if self.iterations is not None and self.iteration_count() >= self.iterations:
            self.stopped_by = "iterations"
            return True
        if self.time_limit is not None and now >= self.time_limit:
            self.stopped_by = "time"
            return True
        return False



def _check_problem(problem: SegmentProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if not isinstance(problem, SegmentProblem):
        raise InputError(f"problem: expected a SegmentProblem, got {type(problem).__name__}")
    if not isinstance(problem.robot, Robot):
        raise InputError("problem.robot: expected a mcdpr_ompl.robot.Robot")
    try:
        bounds = tuple(float(v) for v in problem.bounds)
        z = tuple(float(v) for v in problem.z_range)
    except (TypeError, ValueError):
        raise InputError("problem.bounds / z_range: expected numbers") from None
    if len(bounds) != 4 or not all(map(math.isfinite, bounds)):
        raise InputError(f"problem.bounds: expected 4 finite numbers (xmin, ymin, xmax, ymax), got {problem.bounds!r}")
    r = problem.robot.base_radius
    if not (bounds[2] - bounds[0] > 2 * r and bounds[3] - bounds[1] > 2 * r):
        raise InputError(f"problem.bounds {bounds}: the floor must be wider than a base (2 x base_radius = {2 * r} m)")
    if len(z) != 2 or not all(map(math.isfinite, z)) or not z[0] < z[1]:
        raise InputError(f"problem.z_range: expected finite (zmin, zmax) with zmin < zmax, got {problem.z_range!r}")
    sb = np.asarray(problem.start_bases, dtype=np.float64)
    sp = np.asarray(problem.start_platform, dtype=np.float64)
    gp = np.asarray(problem.goal_platform, dtype=np.float64)
    if sb.shape != (N_BASES, 3):
        raise InputError(f"problem.start_bases: expected shape (4, 3), got {sb.shape}")
    if sp.shape != (3,) or gp.shape != (3,):
        raise InputError(f"problem.start_platform / goal_platform: expected shape (3,), got {sp.shape} and {gp.shape}")
    if not (np.isfinite(sb).all() and np.isfinite(sp).all() and np.isfinite(gp).all()):
        raise InputError("problem: start_bases, start_platform and goal_platform must be finite")
    for name, p in (("start_platform", sp), ("goal_platform", gp)):
        if not (bounds[0] <= p[0] <= bounds[2] and bounds[1] <= p[1] <= bounds[3] and z[0] <= p[2] <= z[1]):
            raise InputError(f"problem.{name} {p.tolist()} is outside the floor bounds {bounds} / z_range {z}")
    for name in ("valid_batch", "mu_batch", "goal_bases_sampler"):
        if not callable(getattr(problem, name)):
            raise InputError(f"problem.{name} must be callable")
    m = problem.base_margin
    if m is not None and (isinstance(m, bool) or not isinstance(m, (int, float)) or not math.isfinite(m) or m < 0):
        raise InputError(f"problem.base_margin: expected None or a number of metres >= 0, got {m!r}")
    return sb, sp, gp


def _check_budget(options: OmplOptions, time_limit, seed, mu_min) -> None:
    if not isinstance(options, OmplOptions):
        raise InputError(f"options: expected an OmplOptions, got {type(options).__name__}")
    if time_limit is not None and (isinstance(time_limit, bool) or not isinstance(time_limit, (int, float))
                                   or not math.isfinite(time_limit) or time_limit <= 0):
        raise InputError(f"time_limit: expected a positive number of seconds or None, got {time_limit!r}")
    if time_limit is None and options.iterations is None:
        raise InputError("plan_segment: give time_limit, iterations or both (no budget means no end)")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**32 - 1:
        raise InputError(f"seed: expected an integer in [0, 2**32 - 2], got {seed!r}")
    if isinstance(mu_min, bool) or not isinstance(mu_min, (int, float)) or not math.isfinite(mu_min):
        raise InputError(f"mu_min: expected a finite number [N], got {mu_min!r}")


def _configure(planner, name: str, info: _PlannerInfo) -> None:
    if info.range_:
        planner.setRange(DEFAULT_RANGE)
    if name == "BITstar":
        planner.setSamplesPerBatch(100)


def _tree(si, planner) -> tuple[int, list]:
    """(number of tree states, sparse platform edges [[p_from, p_to]...] at most MAX_TREE_EDGES)."""
    pd = ob.PlannerData(si)
    planner.getPlannerData(pd)
    nv = pd.numVertices()
    pairs = [(v, w) for v in range(nv) for w in pd.getEdges(v)]
    if not pairs:
        return nv, []
    stride = max(1, math.ceil(len(pairs) / MAX_TREE_EDGES))
    pairs = pairs[::stride][:MAX_TREE_EDGES]
    need = sorted({v for pair in pairs for v in pair})
    _, plat = states_to_arrays([pd.getVertex(v).getState() for v in need])
    index = {v: k for k, v in enumerate(need)}
    edges = [[plat[index[v]].tolist(), plat[index[w]].tolist()] for v, w in pairs]
    return nv, edges



_FROM_OPTIONS = object()


def plan_segment(problem: SegmentProblem, options: OmplOptions = OmplOptions(), *, seed: int = 0,
                 mu_min: float = 0.0, time_limit=_FROM_OPTIONS, first_solution_share=None) -> SegmentResult:
    """Plan one segment with an OMPL geometric planner.

    Parameters
    ----------
    problem : SegmentProblem
    options : OmplOptions
        The planner (default RRTConnect: it found a first solution fastest and most reliably in
        the measurements, ``tools/bench_sampling.py``), base model, turning radius, objective,
        iteration budget, simplification, goal tolerance, improvement rounds, direct motion;
        see :class:`~mcdpr_ompl.options.OmplOptions`.
    time_limit : float or None [s]
        Default: ``options.time_limit``.
        Wall-clock budget of the whole segment (not reproducible). Optimising planners get
        ``SOLVE_SHARE`` of it for ``solve()``; RRTConnect/RRT stop at their first solution;
        the improvement rounds (``simplify``) then run until ``time_limit`` is used up.
    options.iterations : int or None
        Iteration budget of ``solve()`` (``numIterations()`` for RRT*/BIT*, otherwise the number
        of termination checks, about one per iteration), followed by exactly ``IMPROVE_ROUNDS``
        improvement rounds: reproducible. With both budgets, the first one reached ends the
        solve (a binding ``time_limit`` makes the run irreproducible).
    options.simplify : bool
        Run OMPL's ``PathSimplifier`` on the solution (reduceVertices, partialShortcutPath,
        collapseCloseVertices) and then improvement rounds (perturbPath + reduceVertices);
        each step is kept only if the path stays valid and its cost does not get worse.
    seed : int
        Seeds OMPL's RNG (``seed + 1``) and the goal sampler (``np.random.default_rng(seed)``).
    mu_min : float [N]
        Margin the "mu+length" penalty is relative to (``valid_batch`` already enforces it).
    options.goal_tolerance : float [m]
        Platform distance at which the planner's goal is reached; the path is then closed
        exactly on ``problem.goal_platform``.
    options.debug : bool
        Let OMPL print its INFO/DEBUG messages.
    options.improve_rounds : int or None
        Number of improvement rounds after solving (with ``simplify``), overriding the defaults
        above; they still stop at ``time_limit``.
    options.direct : bool
        For a planner that stops at its first solution (RRTConnect, RRT), first try the single
        motion from the start to each goal state of the pool (in the sampler's order) and take
        the first valid one without searching (``stats["direct"]``, 0 iterations).
    first_solution_share : float or None
        For an optimising planner (RRT*, BIT*, ...): give up, failed, when it has no solution
        after this share (0 < share <= 1) of its solve budget, in time or in iterations, whichever
        comes first (``stats["stopped_by"]`` "first-solution deadline"), so that a caller can hand
        the problem to a first-solution planner early. None: it searches its whole budget.

    Returns
    -------
    SegmentResult
        Solved: dense states, every consecutive pair within BASE_STEP of path length per base
        and PLATFORM_STEP of platform displacement, every state valid. Failed (``status``
        FAILED, ``message`` and ``reason`` say why): no valid goal placement, no exact solution
        within the budget, or no valid path onto the exact goal.

    Raises
    ------
    InputError
        Bad problem or options, an invalid start state.
    """
    if time_limit is _FROM_OPTIONS:
        time_limit = options.time_limit
    sb, sp, gp = _check_problem(problem)
    _check_budget(options, time_limit, seed, mu_min)
    if first_solution_share is not None and (isinstance(first_solution_share, bool)
                                             or not isinstance(first_solution_share, (int, float))
                                             or not 0 < first_solution_share <= 1):
        raise InputError(f"first_solution_share: expected a number in (0, 1] or None, got {first_solution_share!r}")
    info = _INFO[options.planner]
    previous_level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_DEBUG if options.debug else ou.LOG_NONE)
    try:
        return _plan(problem, sb, sp, gp, options, info, time_limit, int(seed), float(mu_min),
                     first_solution_share)
    finally:
        ou.setLogLevel(previous_level)


#: The ``reason`` of a result that failed because no goal placement was found for its platform goal.
NO_GOAL = "goal_bases_sampler gave no valid placement for the goal platform"


class _NoGoal(Exception):
    """No valid goal placement: raised while a _Setup is built, turned into a failed result."""


class _Setup:
    """The OMPL objects of one segment: space, SimpleSetup, checkers, objective, goal.

    Built in this order: space, SimpleSetup, validity checker and batched motion validator (on a
    shared :class:`MotionEvaluator`), start state (must be valid), goal pool and goal, objective.
    Call :meth:`release` when done (the Python callbacks and OMPL objects reference each other
    through C++, which the garbage collector cannot see).
    """

    def __init__(self, problem: SegmentProblem, *, base_model: str, turning_radius: float, objective: str,
                 mu_min: float, goal_tolerance: float, rng: np.random.Generator):
        # the goal pool first (on the floor's bounds): each base's own box may be drawn around it
        floor = MotionEvaluator(None, None, problem, need_mu=False)
        if not floor.evaluate(np.asarray(problem.start_bases, float)[None],
                              np.asarray(problem.start_platform, float)[None])[0][0]:
            raise InputError("problem.start_bases with start_platform is not a valid state "
                             "(out of bounds, in collision or µ <= µ_min)")
        self.pool = goal_pool(problem, rng, floor)
        if len(self.pool) == 0:
            raise _NoGoal()
        boxes = None if problem.base_margin is None else base_boxes(problem, self.pool)
        self.space = build_space(problem.bounds, problem.robot.base_radius, problem.z_range,
                                 base_model=base_model, turning_radius=turning_radius, base_boxes=boxes)
        self.ss = og.SimpleSetup(self.space)
        self.si = self.ss.getSpaceInformation()
        self.ev = MotionEvaluator(self.si, self.space, problem, need_mu=objective in ("mu", "mu+length"),
                                  base_boxes=boxes)
        self.checker = ValidityChecker(self.si, self.ev)
        self.validator = BatchMotionValidator(self.si, self.ev)
        self.ss.setStateValidityChecker(self.checker)
        self.si.setMotionValidator(self.validator)
        self.si.setup()
        try:
            self._start(problem)
        except BaseException:
            self.release()          # break the callback <-> OMPL cycle before the error propagates
            raise
        self.goal = PlatformGoal(self.si, np.asarray(problem.goal_platform, dtype=np.float64), self.pool,
                                  goal_tolerance)
        self.ss.setGoal(self.goal)
        self.obj = build_objective(objective, self.si, self.ev, mu_min)
        self.ss.setOptimizationObjective(self.obj)

    def _start(self, problem: SegmentProblem) -> None:
        self.start = self.si.allocState()
        arrays_to_state(problem.start_bases, problem.start_platform, self.start)
        if not self.ev.state(self.start)[0]:
            raise InputError("problem.start_bases with start_platform is not a valid state "
                             "(out of bounds, in collision or µ <= µ_min)")
        self.ss.setStartState(self.start)

    def release(self) -> None:
        planner = self.ss.getPlanner()
        if planner is not None:
            planner.clear()          # BIT* keeps its graph of states (and through it the space) otherwise
        self.ss.clear()
        self.ev.release()


def base_boxes(problem: SegmentProblem, pool: np.ndarray) -> np.ndarray:
    """Each base's own sampling box: around its start and its placements in ``pool`` (k, 4, 3),
    grown by ``problem.base_margin``, inside the inset floor -> (4, 4) (xmin, ymin, xmax, ymax) [m]."""
    xmin, ymin, xmax, ymax = (float(v) for v in problem.bounds)
    r, m = problem.robot.base_radius, float(problem.base_margin)
    pts = np.concatenate([np.asarray(problem.start_bases, float)[None, :, :2], pool[:, :, :2]])   # (k+1, 4, 2)
    lo = np.maximum(pts.min(axis=0) - m, [xmin + r, ymin + r])
    hi = np.minimum(pts.max(axis=0) + m, [xmax - r, ymax - r])
    return np.concatenate([lo, hi], axis=1)


def _direct_path(setup: "_Setup", gp: np.ndarray):
    """The path start -> goal state of the pool, for the first pool placement (in the sampler's
    order) whose single motion from the start is valid; None when there is none."""
    goal_state = setup.si.allocState()
    for pool_bases in setup.pool:
        arrays_to_state(pool_bases, gp, goal_state)
        if setup.ev.motion(setup.start, goal_state)[0]:
            return og.PathGeometric(setup.si, [setup.start, goal_state])
    return None


def _plan(problem, sb, sp, gp, options: OmplOptions, info, time_limit, seed, mu_min,
          first_share=None) -> SegmentResult:
    t_begin = time.perf_counter()
    ou.RNG.setSeed(seed + 1)    # before any sampler or planner exists; OMPL ignores seed 0
    rng = np.random.default_rng(seed)
    try:
        setup = _Setup(problem, base_model=options.base_model, turning_radius=float(options.turning_radius),
                       objective=options.objective, mu_min=mu_min, goal_tolerance=float(options.goal_tolerance),
                       rng=rng)
    except _NoGoal:
        return SegmentResult.failed("no valid goal base placement found for the goal platform", NO_GOAL)
    try:
        result = _solve(problem, options, info, setup, time_limit, t_begin, sb, sp, gp, first_share)
        result.stats.update(base_model=options.base_model, turning_radius=float(options.turning_radius),
                            objective=options.objective, seed=seed)
        return result
    finally:
        setup.release()


def _solve(problem: SegmentProblem, options: OmplOptions, info, setup: _Setup, time_limit, t_begin: float,
           sb, sp, gp, first_share=None) -> SegmentResult:
    """Solve, simplify, close on the goal, densify and re-check one set-up problem."""
    planner_name, iterations, improve_rounds = options.planner, options.iterations, options.improve_rounds
    simplify, direct = bool(options.simplify), bool(options.direct)
    ss, si, ev, obj, goal = setup.ss, setup.si, setup.ev, setup.obj, setup.goal
    pl = info.allocate(si)
    _configure(pl, planner_name, info)
    ss.setPlanner(pl)
    ss.setup()

    solve_limit = time_limit
    if time_limit is not None and iterations is None and simplify and info.optimizing:
        solve_limit = SOLVE_SHARE * time_limit
    progress = _Progress(pl, info, solve_limit, iterations, options.stall_iterations if info.optimizing else 0,
                         first_share if info.optimizing else None)
    t0 = progress.t0
    # a planner that stops at its first solution: try the direct motion to each goal state first
    direct = _direct_path(setup, gp) if direct and not info.optimizing else None
    if direct is None:
        ss.solve(ob.PlannerTerminationCondition(progress))
    solve_time = time.perf_counter() - t0
    exact = direct is not None or bool(ss.haveExactSolutionPath())
    n_iter = progress.iteration_count() if direct is None else 0
    tree_states, tree_edges = _tree(si, pl) if direct is None else (2, [])
    if not exact:
        budget = (f"{iterations} iterations" if progress.stopped_by == "iterations"
                  else f"{solve_time:.2f} s")
        if progress.stopped_by == "first-solution deadline":
            budget = f"its first-solution deadline ({solve_time:.2f} s)"
        return SegmentResult.failed(
            f"{planner_name} found no exact solution within {budget} ({n_iter} iterations, {tree_states} tree states)",
            f"{planner_name}: no exact solution within {budget} ({tree_states} tree states)",
            stats={"iterations": n_iter, "tree_states": tree_states})

    path = direct if direct is not None else og.PathGeometric(ss.getSolutionPath())
    raw_cost = path_cost(path, obj)
    if progress.first_solution_s is None:
        progress.first_solution_s = solve_time
    best_cost = progress.best_cost
    if not best_cost or best_cost[-1][1] != raw_cost:
        best_cost.append([solve_time, raw_cost])

    simplified = False
    t1 = time.perf_counter()
    if simplify:
        if improve_rounds is not None:
            rounds, deadline = int(improve_rounds), (t_begin + time_limit if time_limit is not None else None)
        elif iterations is not None or time_limit is None:
            rounds, deadline = IMPROVE_ROUNDS, None
        else:
            rounds, deadline = MAX_IMPROVE_ROUNDS, t_begin + time_limit
        path, simplified, history = simplify_path(path, si, goal, obj, ev, rounds, deadline)
        for t, c in history:
            if c != best_cost[-1][1]:
                best_cost.append([t - t0, c])
    simplify_time = time.perf_counter() - t1

    # close the segment exactly on the goal platform
    last = path.getState(path.getStateCount() - 1)
    lb, lp = states_to_arrays([last])
    closing = "none"
    if not np.array_equal(lp[0], gp):
        exact_goal = si.allocState()
        arrays_to_state(lb[0], gp, exact_goal)
        if ev.motion(last, exact_goal)[0]:
            path.append(exact_goal)
            closing = "appended"
        else:
            prev = path.getState(path.getStateCount() - 2) if path.getStateCount() > 1 else None
            if prev is not None and ev.motion(prev, exact_goal)[0]:
                trimmed = og.PathGeometric(si, list(path.getStates())[:-1])
                trimmed.append(exact_goal)
                path = trimmed
                closing = "replaced"
            else:
                for pool_bases in setup.pool:          # a motion to one of the exact goal states
                    arrays_to_state(pool_bases, gp, exact_goal)
                    if ev.motion(last, exact_goal)[0]:
                        path.append(exact_goal)
                        closing = "pool"
                        break
                else:
                    return SegmentResult.failed("the motion closing the path on the goal platform is invalid",
                                                "no valid motion from the path's end onto the exact goal platform")

    bases, platform = dense_states(path, ev)
    start_yaw_ompl = wrap_angle(sb[:, 2])
    if not (np.array_equal(bases[0, :, :2], sb[:, :2]) and np.array_equal(platform[0], sp)
            and np.allclose(wrap_angle(bases[0, :, 2] - start_yaw_ompl), 0.0,
                            atol=1e-9)
            and np.array_equal(platform[-1], gp)):
        return SegmentResult.failed(f"{planner_name} returned a path that does not join the start to the goal",
                                    f"{planner_name}: solution path does not join the start state to the goal platform")
    bases = unwrap_yaw(bases, sb[:, 2])
    valid, _ = ev.evaluate(bases, platform)
    if not valid.all():
        # only inserted cusp states were not checked by the motion validator: hand on the checked
        # states alone (the pipeline turns the bases in place at cusps and re-checks)
        bases, platform = dense_states(path, ev, fix_cusps=False)
        bases = unwrap_yaw(bases, sb[:, 2])
        valid, _ = ev.evaluate(bases, platform)
    if not valid.all():
        return SegmentResult.failed("the densified path failed re-validation",
                                    f"{int((~valid).sum())} of {len(valid)} path states invalid after densification")
    mu = np.asarray(problem.mu_batch(bases, platform), dtype=np.float64).reshape(-1)
    steps_b = np.linalg.norm(np.diff(bases[:, :, :2], axis=0), axis=-1)
    stats = {
        "planner": planner_name,
        "iterations": n_iter,
        "stopped_by": progress.stopped_by or "planner",
        "tree_states": tree_states,
        "tree_edges": tree_edges,
        "time_to_first_solution_s": progress.first_solution_s,
        "best_cost": progress.best_cost,
        "solve_time_s": solve_time,
        "simplify_time_s": simplify_time,
        "simplified": simplified,
        "exact": True,
        "direct": direct is not None,
        "goal_closing": closing,
        "cost": path_cost(path, obj),
        "mu_min": float(mu.min()),
        "path_length": float(path.length()),
        "base_path_length": steps_b.sum(axis=0).tolist(),
        "motion_checks": ev.motion_checks,
        "state_checks": ev.state_checks,
        "n_states": int(len(platform)),
    }
    return SegmentResult(bases=bases, platform=platform, stats=stats)

