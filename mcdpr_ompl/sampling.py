"""OMPL sampling planner for one segment (way-point i -> i+1): the only module that imports ``ompl``.

The configuration of the robot is the compound state

    q = (b_0, b_1, b_2, b_3, p) in (SE(2))^4 x R^3,

four car-like bases b_j = (x_j, y_j, yaw_j) that move along Reeds-Shepp curves (forward and
backward, ``base_model="reeds-shepp"``, the default) or Dubins curves (forward only,
``base_model="dubins"``) of radius ``turning_radius``, and the platform position p = (x, y, z).
A state is valid iff it lies inside the bounds and ``problem.valid_batch`` accepts it (collision
free and capacity margin µ > µ_min); µ plays the part of OMPL's "clearance".

Design (see ``shared/reference/libraries.md`` for the measured facts of the ompl 2.0.1 wheel):

* **Metric.** Sub-space weights 1/4 for each base and 1 for the platform, so the space's distance
  ``d(q, q') = (1/4) sum_j L_j + |p' - p|`` is in metres: the mean base path length (the
  Reeds-Shepp / Dubins length L_j) plus the platform's straight-line displacement.
* **Motions are checked in batches.** A Python ``ob.MotionValidator`` interpolates the whole
  motion with OMPL's own ``interpolate`` (``si.getMotionStates``) into ``m`` equal steps with
  ``m = ceil(max(max_j L_j / 0.05 m, |dp| / 0.02 m))`` and checks all ``m + 1`` states with ONE
  ``valid_batch`` call (µ for the objective with one ``mu_batch`` call; results are cached per
  ordered pair of end states). The final path is interpolated with the same rule, so it
  consists of the very states that were checked, plus the Reeds-Shepp cusps where a base
  reverses inside a step (inserted so that every step follows the base's heading, then
  re-validated): every consecutive pair is within 0.05 m of path length per base and 0.02 m
  for the platform, and every state is valid.
* **Direct motion first.** A planner that stops at its first solution (RRTConnect, RRT) first
  checks the single motion from the start to each pooled goal state, in the sampler's order, and
  takes the first valid one without a search (``direct=False`` turns this off).
* **Planning** = ``solve()`` with the chosen OMPL planner (default RRTConnect), then, with
  ``simplify``, OMPL's ``PathSimplifier`` (shortcutting) and improvement rounds of
  ``perturbPath`` accepted only when the objective improves; each round is checked here again.
* **Objectives** (``objective=``):
    - ``"mu"``: maximise the minimum of µ along the path (a bottleneck objective: motion cost =
      min µ over the motion's checked states, costs combine with ``min``, larger is better,
      identity +inf, infinite -inf). Unit N. The improvement rounds after solving keep the
      path within ``MU_LENGTH_CAP`` (1.5) times the simplified planner path's length.
    - ``"length"``: minimise the path length in the metric above (OMPL's
      ``PathLengthOptimizationObjective``, wrapped in ``MultiOptimizationObjective`` so that the
      informed planners fall back to rejection sampling). Unit m.
    - ``"mu+length"``: minimise ``integral (1 + exp(-(µ - µ_min) / 2 N)) ds``, i.e. the length
      where every metre costs up to twice as much where the margin is near µ_min (a
      ``MultiOptimizationObjective`` of path length and an additive µ penalty; ``min`` cannot be
      blended additively). Unit m.
* **Goal.** A ``GoalSampleableRegion``: the platform within ``goal_tolerance`` of the goal; goal
  states come from a pool (20) of base placements drawn once from ``problem.goal_bases_sampler``
  with ``np.random.default_rng(seed)``. After solving, the path is closed exactly on the goal
  platform with one more (checked) motion.
* **Reproducibility.** ``ou.RNG.setSeed(seed + 1)`` (OMPL ignores seed 0) before anything random
  is built; with an ``iterations`` budget (an iteration-count termination condition) the same
  seed gives identical arrays. A wall-clock budget is not reproducible.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from .errors import InputError, PlanningFailed
from .robot import N_BASES, Robot
from .motion import ARC_HEADING_LIMIT_DEG
from .options import BASE_MODELS, OBJECTIVES, check_combination

__all__ = [
    "SegmentProblem",
    "SegmentResult",
    "PLANNERS",
    "DEFAULT_PLANNER",
    "BASE_MODELS",
    "OBJECTIVES",
    "BASE_STEP",
    "PLATFORM_STEP",
    "check_combination",
    "plan_segment",
    "states_to_arrays",
    "arrays_to_state",
    "build_space",
    "motion_step_count",
]

# OMPL logs at DEBUG level to stdout by default; this module owns OMPL, so it silences it once.
ou.setLogLevel(ou.LOG_NONE)

#: Largest path length of one base between two consecutive checked / returned states [m].
BASE_STEP = 0.05
#: Largest platform displacement between two consecutive checked / returned states [m].
PLATFORM_STEP = 0.02
#: Sub-space weights: distance = mean base path length + platform displacement [m].
BASE_WEIGHT = 1.0 / N_BASES
PLATFORM_WEIGHT = 1.0
#: Number of goal placements pre-drawn per segment (small: BIT* hangs on huge maxSampleCount).
GOAL_POOL_SIZE = 20
#: Default extension range of the tree planners, in the space's metric [m].
DEFAULT_RANGE = 0.5
#: Improvement rounds (perturbPath + reduceVertices) with an iteration budget (reproducible), and
#: the cap with a wall-clock budget (they then run until the segment's time_limit).
IMPROVE_ROUNDS = 8
MAX_IMPROVE_ROUNDS = 200
#: With a wall-clock budget, optimising planners get this share of time_limit for solve() and
#: the rest goes to the improvement rounds.
SOLVE_SHARE = 0.7
#: "mu": improvement rounds keep the path within this factor of its simplified length.
MU_LENGTH_CAP = 1.5
_PERTURB_STEP = 0.3
_MU_GAIN = 1e-3
_PERTURB_MIN_STATES = 20
#: µ scale of the "mu+length" penalty [N].
MU_PENALTY_SCALE = 2.0
#: Step slack against rounding, so that L / m <= step holds in floating point.
_STEP_SLACK = 1.0 - 1e-9
_BOUNDS_TOL = 1e-9
#: Steps whose motion is more than this off the base's heading line get a cusp inserted [rad]
#: (the plan format allows 10 deg).
_HEADING_FIX = math.radians(ARC_HEADING_LIMIT_DEG)
#: Sparse tree output: at most this many platform edges.
MAX_TREE_EDGES = 2000

#: Planner used when none is named (see plan_segment).
DEFAULT_PLANNER = "RRTConnect"


# --------------------------------------------------------------------------------------------
# problem / result
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SegmentProblem:
    """One segment: move the platform from ``start_platform`` to ``goal_platform``.

    Attributes
    ----------
    robot : Robot
    bounds : tuple (xmin, ymin, xmax, ymax)
        Floor [m]; base centres are kept ``robot.base_radius`` inside it, the platform inside it.
    start_bases : ndarray, shape (4, 3)
        x [m], y [m], yaw [rad] of each base, valid with ``start_platform``.
    start_platform, goal_platform : ndarray, shape (3,)
        Platform positions [m].
    z_range : tuple (zmin, zmax)
        Platform height bounds [m].
    valid_batch : callable ``(bases (N, 4, 3), platform (N, 3)) -> bool (N,)``
        Collision free AND µ > µ_min.
    mu_batch : callable ``(bases (N, 4, 3), platform (N, 3)) -> µ (N,)`` [N]
    goal_bases_sampler : callable ``(rng, n) -> (k, 4, 3)``, k <= n
        Base placements valid with ``goal_platform``.
    """

    robot: Robot
    bounds: tuple[float, float, float, float]
    start_bases: np.ndarray
    start_platform: np.ndarray
    goal_platform: np.ndarray
    z_range: tuple[float, float]
    valid_batch: Callable[[np.ndarray, np.ndarray], np.ndarray]
    mu_batch: Callable[[np.ndarray, np.ndarray], np.ndarray]
    goal_bases_sampler: Callable[[np.random.Generator, int], np.ndarray]


@dataclass
class SegmentResult:
    """A planned segment, densely sampled.

    Attributes
    ----------
    bases : ndarray, shape (K, 4, 3)
        x [m], y [m], yaw [rad]; row 0 equals ``problem.start_bases``; yaw is continuous along
        the path (unwrapped from the start yaw, not wrapped to (-pi, pi]).
    platform : ndarray, shape (K, 3) [m]
        Row 0 is the start platform, row K-1 equals ``problem.goal_platform`` exactly.
    stats : dict
        ``planner, base_model, objective, seed, iterations, tree_states, tree_edges,
        time_to_first_solution_s, best_cost [[t_s, cost]...], solve_time_s, simplify_time_s,
        simplified, exact, goal_closing (how the path was closed exactly on the goal platform:
        "none" already there, "appended" platform moved onto it, "replaced" last state moved,
        "pool" joined to a pre-drawn goal state), cost, mu_min, path_length, base_path_length,
        motion_checks, state_checks, n_states, stopped_by, base_model, turning_radius, seed``.
        ``cost`` is in N for "mu" (the path's minimum µ), in m otherwise.
    """

    bases: np.ndarray
    platform: np.ndarray
    stats: dict = field(default_factory=dict)


# --------------------------------------------------------------------------------------------
# planners
# --------------------------------------------------------------------------------------------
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

# --------------------------------------------------------------------------------------------
# state conversion (the single boundary between OMPL states and numpy)
# --------------------------------------------------------------------------------------------
def states_to_arrays(states: Sequence) -> tuple[np.ndarray, np.ndarray]:
    """Read compound states of :func:`build_space` into numpy.

    Parameters
    ----------
    states : sequence of ompl CompoundState (length N)

    Returns
    -------
    bases : ndarray, shape (N, 4, 3)
        x [m], y [m], yaw [rad] in (-pi, pi] (OMPL's SO(2) convention).
    platform : ndarray, shape (N, 3) [m]
    """
    vals: list[float] = []
    ext = vals.extend
    for s in states:
        b0, b1, b2, b3 = s[0], s[1], s[2], s[3]
        ext((b0.getX(), b0.getY(), b0.getYaw(), b1.getX(), b1.getY(), b1.getYaw(),
             b2.getX(), b2.getY(), b2.getYaw(), b3.getX(), b3.getY(), b3.getYaw()))
        ext(s[4][0:3])
    a = np.array(vals, dtype=np.float64).reshape(-1, 15)
    return a[:, :12].reshape(-1, 4, 3), a[:, 12:].copy()


def arrays_to_state(bases, platform, state) -> None:
    """Write one configuration into a compound state (the inverse of :func:`states_to_arrays`).

    Parameters
    ----------
    bases : array-like, shape (4, 3)
        x [m], y [m], yaw [rad] (any yaw; stored wrapped to [-pi, pi]).
    platform : array-like, shape (3,) [m]
    state : ompl CompoundState of :func:`build_space`, written in place.
    """
    b = np.asarray(bases, dtype=np.float64)
    p = np.asarray(platform, dtype=np.float64)
    if b.shape != (N_BASES, 3) or p.shape != (3,):
        raise InputError(f"arrays_to_state: expected bases (4, 3) and platform (3,), got {b.shape} and {p.shape}")
    if not (np.isfinite(b).all() and np.isfinite(p).all()):
        raise InputError("arrays_to_state: bases and platform must be finite")
    for j in range(N_BASES):
        sub = state[j]
        sub.setXY(float(b[j, 0]), float(b[j, 1]))
        sub.setYaw(math.remainder(float(b[j, 2]), 2.0 * math.pi))
    state[4][0:3] = [float(p[0]), float(p[1]), float(p[2])]


def motion_step_count(base_lengths, platform_displacement: float) -> int:
    """Number m of equal interpolation steps of one motion (the checking resolution).

    ``m = ceil(max(max_j L_j / BASE_STEP, |dp| / PLATFORM_STEP))``, at least 1.

    Parameters
    ----------
    base_lengths : sequence of 4 floats
        Path length L_j of each base over the motion [m] (Reeds-Shepp / Dubins length).
    platform_displacement : float
        |p' - p| [m].
    """
    need = max(max(base_lengths) / (BASE_STEP * _STEP_SLACK), platform_displacement / (PLATFORM_STEP * _STEP_SLACK))
    return max(1, int(math.ceil(need)))


# --------------------------------------------------------------------------------------------
# space
# --------------------------------------------------------------------------------------------
def build_space(bounds, base_radius: float, z_range, *, base_model: str = "reeds-shepp",
                turning_radius: float = 0.3):
    """The compound state space (SE(2))^4 x R^3 with bounds and weights.

    Parameters
    ----------
    bounds : (xmin, ymin, xmax, ymax) [m]
        Floor; base centres are bounded to the floor inset by ``base_radius``, the platform's
        x, y to the floor itself.
    base_radius : float [m]
    z_range : (zmin, zmax) [m]
    base_model : "reeds-shepp" | "dubins"
    turning_radius : float [m]

    Returns
    -------
    ompl.base.CompoundStateSpace (locked)
    """
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    zmin, zmax = (float(v) for v in z_range)
    space = ob.CompoundStateSpace()
    for j in range(N_BASES):
        if base_model == "dubins":
            sub = ob.DubinsStateSpace(turning_radius, False)
        else:
            sub = ob.ReedsSheppStateSpace(turning_radius)
        b = ob.RealVectorBounds(2)
        b.setLow(0, xmin + base_radius)
        b.setHigh(0, xmax - base_radius)
        b.setLow(1, ymin + base_radius)
        b.setHigh(1, ymax - base_radius)
        sub.setBounds(b)
        sub.setName(f"base{j}")
        space.addSubspace(sub, BASE_WEIGHT)
    p3 = ob.RealVectorStateSpace(3)
    b3 = ob.RealVectorBounds(3)
    b3.setLow(0, xmin)
    b3.setHigh(0, xmax)
    b3.setLow(1, ymin)
    b3.setHigh(1, ymax)
    b3.setLow(2, zmin)
    b3.setHigh(2, zmax)
    p3.setBounds(b3)
    p3.setName("platform")
    space.addSubspace(p3, PLATFORM_WEIGHT)
    space.lock()
    return space


# --------------------------------------------------------------------------------------------
# motion evaluation (shared by the validity checker, motion validator and objectives)
# --------------------------------------------------------------------------------------------
class _Evaluator:
    """Interpolates motions with OMPL and evaluates them in one numpy batch; caches results."""

    _CACHE_MAX = 50_000

    def __init__(self, si, space, problem: SegmentProblem, need_mu: bool):
        self.si = si
        self.space = space
        self.subspaces = [space.getSubspace(j) for j in range(N_BASES)]
        self.problem = problem
        self.need_mu = need_mu
        xmin, ymin, xmax, ymax = problem.bounds
        r = problem.robot.base_radius
        self.base_lo = np.array([xmin + r, ymin + r]) - _BOUNDS_TOL
        self.base_hi = np.array([xmax - r, ymax - r]) + _BOUNDS_TOL
        self.plat_lo = np.array([xmin, ymin, problem.z_range[0]]) - _BOUNDS_TOL
        self.plat_hi = np.array([xmax, ymax, problem.z_range[1]]) + _BOUNDS_TOL
        self.buffer: list = []
        self.cache: dict = {}
        self.motion_checks = 0      # motions actually interpolated and evaluated
        self.state_checks = 0       # single states evaluated

    # -- helpers
    def in_bounds(self, bases: np.ndarray, platform: np.ndarray) -> np.ndarray:
        xy = bases[..., :2]
        ok = np.all((xy >= self.base_lo) & (xy <= self.base_hi), axis=(-1, -2))
        return ok & np.all((platform >= self.plat_lo) & (platform <= self.plat_hi), axis=-1)

    def evaluate(self, bases: np.ndarray, platform: np.ndarray):
        """(valid (N,), µ (N,) or None) of a batch of configurations."""
        valid = np.asarray(self.problem.valid_batch(bases, platform), dtype=bool).reshape(-1)
        valid &= self.in_bounds(bases, platform)
        mu = None
        if self.need_mu:
            mu = np.asarray(self.problem.mu_batch(bases, platform), dtype=np.float64).reshape(-1)
        return valid, mu

    def step_count(self, s1, s2) -> int:
        lengths = [sub.distance(s1[j], s2[j]) for j, sub in enumerate(self.subspaces)]
        p1 = s1[4][0:3]
        p2 = s2[4][0:3]
        return motion_step_count(lengths, math.dist(p1, p2))

    def motion_states(self, s1, s2) -> list:
        """The m + 1 interpolated states of the motion s1 -> s2 (views into a reused buffer)."""
        m = self.step_count(s1, s2)
        while len(self.buffer) < m + 1:
            self.buffer.append(self.si.allocState())
        states = self.buffer[: m + 1]
        self.si.getMotionStates(s1, s2, states, m - 1, True, False)
        return states

    def motion_arrays(self, s1, s2) -> tuple[np.ndarray, np.ndarray]:
        return states_to_arrays(self.motion_states(s1, s2))

    def motion(self, s1, s2) -> tuple[bool, float]:
        """(valid, min µ) of the motion s1 -> s2 over its checked states.

        µ is nan when no objective needs it, and -inf for an invalid motion (the worst cost).
        """
        b1, p1 = states_to_arrays((s1, s2))
        key = (b1.tobytes(), p1.tobytes())
        hit = self.cache.get(key)
        if hit is not None:
            return hit
        bases, platform = self.motion_arrays(s1, s2)
        valid = np.asarray(self.problem.valid_batch(bases, platform), dtype=bool).reshape(-1)
        ok = bool(valid.all() and self.in_bounds(bases, platform).all())
        if not self.need_mu:
            out = (ok, math.nan)
        elif ok:
            out = (True, float(np.min(self.problem.mu_batch(bases, platform))))
        else:
            out = (False, -math.inf)    # an invalid motion is the worst possible; µ is not needed
        self.motion_checks += 1
        if len(self.cache) >= self._CACHE_MAX:
            self.cache.clear()
        self.cache[key] = out
        return out

    def release(self) -> None:
        """Drop the references to OMPL objects (they hold this evaluator: a cycle through C++)."""
        self.si = None
        self.space = None
        self.subspaces = []
        self.buffer = []
        self.cache = {}

    def state(self, s) -> tuple[bool, float]:
        bases, platform = states_to_arrays((s,))
        valid, mu = self.evaluate(bases, platform)
        self.state_checks += 1
        return bool(valid[0]), (float(mu[0]) if mu is not None else math.nan)


class _ValidityChecker(ob.StateValidityChecker):
    """isValid = inside the bounds and ``problem.valid_batch`` (collision free, µ > µ_min)."""

    def __init__(self, si, evaluator: _Evaluator):
        super().__init__(si)
        self.ev = evaluator

    def isValid(self, state):
        return bool(self.ev.state(state)[0])

    def clearance(self, state):
        bases, platform = states_to_arrays((state,))
        return float(np.asarray(self.ev.problem.mu_batch(bases, platform)).reshape(-1)[0])


class _BatchMotionValidator(ob.MotionValidator):
    """checkMotion(s1, s2): every interpolated state of the motion, in one ``valid_batch`` call."""

    def __init__(self, si, evaluator: _Evaluator):
        super().__init__(si)
        self.ev = evaluator

    def checkMotion(self, s1, s2):
        return bool(self.ev.motion(s1, s2)[0])


class _MinMuObjective(ob.OptimizationObjective):
    """Maximise the minimum capacity margin µ along the path [N].

    Cost of a state: µ; of a motion: min µ over its checked states; of a path: min over its
    motions. Larger is better; identity +inf, infinite -inf; cost threshold +inf, so an
    optimising planner uses its whole budget.
    """

    def __init__(self, si, evaluator: _Evaluator):
        super().__init__(si)
        self.ev = evaluator
        self.setCostThreshold(ob.Cost(math.inf))

    def stateCost(self, s):
        return ob.Cost(self.ev.state(s)[1])

    def motionCost(self, s1, s2):
        return ob.Cost(self.ev.motion(s1, s2)[1])

    def combineCosts(self, c1, c2):
        return ob.Cost(min(c1.value(), c2.value()))

    def isCostBetterThan(self, c1, c2):
        return bool(c1.value() > c2.value() + 1e-9)

    def identityCost(self):
        return ob.Cost(math.inf)

    def infiniteCost(self):
        return ob.Cost(-math.inf)


class _MuPenaltyObjective(ob.OptimizationObjective):
    """Additive µ penalty: motion cost = d(s1, s2) * exp(-(min µ - µ_min) / MU_PENALTY_SCALE) [m]."""

    def __init__(self, si, evaluator: _Evaluator, mu_min: float):
        super().__init__(si)
        self.ev = evaluator
        self.mu_min = float(mu_min)

    def stateCost(self, s):
        return ob.Cost(math.exp(-(self.ev.state(s)[1] - self.mu_min) / MU_PENALTY_SCALE))

    def motionCost(self, s1, s2):
        mu = self.ev.motion(s1, s2)[1]
        return ob.Cost(self.ev.si.distance(s1, s2) * math.exp(min(-(mu - self.mu_min) / MU_PENALTY_SCALE, 50.0)))

    def motionCostHeuristic(self, s1, s2):
        return ob.Cost(0.0)


def _build_objective(name: str, si, evaluator: _Evaluator, mu_min: float):
    if name == "mu":
        return _MinMuObjective(si, evaluator)
    multi = ob.MultiOptimizationObjective(si)
    multi.addObjective(ob.PathLengthOptimizationObjective(si), 1.0)
    if name == "mu+length":
        multi.addObjective(_MuPenaltyObjective(si, evaluator, mu_min), 1.0)
    multi.lock()
    return multi


# --------------------------------------------------------------------------------------------
# goal
# --------------------------------------------------------------------------------------------
class _PlatformGoal(ob.GoalSampleableRegion):
    """Platform within ``threshold`` of the goal platform; goal states from a fixed pool."""

    def __init__(self, si, goal_platform: np.ndarray, pool_bases: np.ndarray, tolerance: float):
        super().__init__(si)
        self.goal = tuple(float(v) for v in goal_platform)
        self.pool = np.asarray(pool_bases, dtype=np.float64)
        self.next = 0
        self.setThreshold(float(tolerance))

    def distanceGoal(self, s):
        return math.dist(s[4][0:3], self.goal)

    def sampleGoal(self, s):
        arrays_to_state(self.pool[self.next % len(self.pool)], self.goal, s)
        self.next += 1

    def maxSampleCount(self):
        return int(len(self.pool))

    def couldSample(self):
        return True


def _goal_pool(problem: SegmentProblem, rng: np.random.Generator, evaluator: _Evaluator) -> np.ndarray:
    """Up to GOAL_POOL_SIZE valid goal base placements, shape (k, 4, 3)."""
    out = []
    for _ in range(5):
        raw = problem.goal_bases_sampler(rng, GOAL_POOL_SIZE)
        cand = np.asarray(raw, dtype=np.float64)
        if cand.size == 0:
            continue
        if cand.ndim != 3 or cand.shape[1:] != (N_BASES, 3):
            raise InputError(f"goal_bases_sampler: expected shape (n, 4, 3), got {cand.shape}")
        cand = cand[np.isfinite(cand).all(axis=(1, 2))]
        if len(cand) == 0:
            continue
        plat = np.broadcast_to(problem.goal_platform, (len(cand), 3))
        valid, _ = evaluator.evaluate(cand, plat)
        out.extend(cand[valid])
        if len(out) >= GOAL_POOL_SIZE:
            break
    return np.asarray(out[:GOAL_POOL_SIZE], dtype=np.float64).reshape(-1, N_BASES, 3)


# --------------------------------------------------------------------------------------------
# termination / progress
# --------------------------------------------------------------------------------------------
class _Progress:
    """Termination condition (iterations and/or wall clock) that also records the best cost."""

    def __init__(self, planner, info: _PlannerInfo, time_limit, iterations):
        self.planner = planner
        self.info = info
        self.time_limit = time_limit
        self.iterations = iterations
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
                if self.first_solution_s is None:
                    self.first_solution_s = now
        if self.iterations is not None and self.iteration_count() >= self.iterations:
            self.stopped_by = "iterations"
            return True
        if self.time_limit is not None and now >= self.time_limit:
            self.stopped_by = "time"
            return True
        return False


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------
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
    return sb, sp, gp


def _check_options(planner, base_model, turning_radius, objective, time_limit, iterations, seed,
                   mu_min, goal_tolerance):
    check_combination(planner, base_model, objective)
    if isinstance(turning_radius, bool) or not isinstance(turning_radius, (int, float)) \
            or not math.isfinite(turning_radius) or turning_radius < 0.02:
        raise InputError(f"turning_radius: expected a finite number >= 0.02 m, got {turning_radius!r}")
    if time_limit is not None and (isinstance(time_limit, bool) or not isinstance(time_limit, (int, float))
                                   or not math.isfinite(time_limit) or time_limit <= 0):
        raise InputError(f"time_limit: expected a positive number of seconds or None, got {time_limit!r}")
    if iterations is not None and (isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer))
                                   or iterations < 1):
        raise InputError(f"iterations: expected a positive integer or None, got {iterations!r}")
    if time_limit is None and iterations is None:
        raise InputError("plan_segment: give time_limit, iterations or both (no budget means no end)")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**32 - 1:
        raise InputError(f"seed: expected an integer in [0, 2**32 - 2], got {seed!r}")
    if isinstance(mu_min, bool) or not isinstance(mu_min, (int, float)) or not math.isfinite(mu_min):
        raise InputError(f"mu_min: expected a finite number [N], got {mu_min!r}")
    if isinstance(goal_tolerance, bool) or not isinstance(goal_tolerance, (int, float)) \
            or not math.isfinite(goal_tolerance) or goal_tolerance <= 0:
        raise InputError(f"goal_tolerance: expected a positive number [m], got {goal_tolerance!r}")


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


def _path_cost(path, obj) -> float:
    return float(path.cost(obj).value())


def _heading_errors(bases: np.ndarray) -> np.ndarray:
    """Angle [rad] between each base's step and the line of its mean heading, shape (K-1, 4).

    0 where the base does not translate (the plan format's rule, see ``validation.py``).
    """
    d = np.diff(bases[:, :, :2], axis=0)
    yaw = bases[:, :, 2]
    mean = yaw[:-1] + 0.5 * (np.remainder(yaw[1:] - yaw[:-1] + math.pi, 2 * math.pi) - math.pi)
    diff = np.abs(np.remainder(np.arctan2(d[..., 1], d[..., 0]) - mean + math.pi, 2 * math.pi) - math.pi)
    err = np.minimum(diff, math.pi - diff)
    return np.where(np.hypot(d[..., 0], d[..., 1]) > 1e-12, err, 0.0)


def _heading_fixed(s1, s2, bases: np.ndarray, platform: np.ndarray,
                   evaluator: _Evaluator) -> tuple[np.ndarray, np.ndarray]:
    """The checked states (bases (m+1, 4, 3), platform (m+1, 3)) of the motion s1 -> s2, at the
    fractions k/m, plus the Reeds-Shepp cusps.

    A step that contains a cusp (a base stops and reverses) has a chord that can point anywhere,
    which breaks the plan's heading rule; the cusp is located by bisection on the sign of the
    base's motion along its heading (OMPL's interpolation is arc-length uniform) and inserted
    as a state. A step mixing an arc and a straight line is halved until it meets the rule.
    Inserted states lie between checked states (the caller re-validates them).
    """
    space = evaluator.space
    tmp = evaluator.si.allocState()

    def at(t):
        space.interpolate(s1, s2, t, tmp)
        return states_to_arrays((tmp,))

    def direction(t, j, forward=True):
        eps = 1e-7
        t0, t1 = (t, min(t + eps, 1.0)) if forward else (max(t - eps, 0.0), t)
        b0, _ = at(t0)
        b1, _ = at(t1)
        d = b1[0, j, :2] - b0[0, j, :2]
        return math.copysign(1.0, d[0] * math.cos(b0[0, j, 2]) + d[1] * math.sin(b0[0, j, 2]))

    m = len(bases) - 1
    ts = [k / m for k in range(m + 1)]
    for _ in range(64):
        err = _heading_errors(bases)
        bad = np.argwhere(err > _HEADING_FIX)
        if len(bad) == 0:
            break
        k, j = int(bad[0][0]), int(bad[0][1])
        lo, hi = ts[k], ts[k + 1]
        if direction(lo, j, True) != direction(hi, j, False):
            s_lo = direction(lo, j, True)
            for _ in range(48):
                mid = 0.5 * (lo + hi)
                if direction(mid, j, True) == s_lo:
                    lo = mid
                else:
                    hi = mid
            t_new = hi
        else:
            t_new = 0.5 * (lo + hi)
        if not ts[k] < t_new < ts[k + 1]:
            break
        b_new, p_new = at(t_new)
        ts.insert(k + 1, t_new)
        bases = np.concatenate([bases[:k + 1], b_new, bases[k + 1:]])
        platform = np.concatenate([platform[:k + 1], p_new, platform[k + 1:]])
    return bases, platform


def _dense(path, evaluator: _Evaluator, fix_cusps: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The path's states at the checking resolution (each motion: its checked states).

    Where a step breaks the heading rule (a Reeds-Shepp cusp inside it), the cusp is inserted
    (see :func:`_heading_fixed`) unless ``fix_cusps`` is False.
    """
    states = path.getStates()
    bases_parts = []
    plat_parts = []
    for k in range(len(states) - 1):
        b, p = evaluator.motion_arrays(states[k], states[k + 1])
        if fix_cusps and np.any(_heading_errors(b) > _HEADING_FIX):
            b, p = _heading_fixed(states[k], states[k + 1], b, p, evaluator)
        if k > 0:
            b, p = b[1:], p[1:]
        bases_parts.append(b)
        plat_parts.append(p)
    if not bases_parts:
        return states_to_arrays(states)
    return np.concatenate(bases_parts), np.concatenate(plat_parts)


def _path_ok(path, evaluator: _Evaluator) -> bool:
    states = path.getStates()
    return all(evaluator.motion(states[k], states[k + 1])[0] for k in range(len(states) - 1))


def _unwrap_yaw(bases: np.ndarray, start_yaw: np.ndarray) -> np.ndarray:
    """Continuous yaw along the path, row 0 equal to the given start yaw (exactly)."""
    yaw = bases[:, :, 2]
    step = np.remainder(np.diff(yaw, axis=0) + math.pi, 2.0 * math.pi) - math.pi
    out = bases.copy()
    out[0, :, 2] = start_yaw
    out[1:, :, 2] = start_yaw[None, :] + np.cumsum(step, axis=0)
    return out


def _simplify(path, si, goal, obj, evaluator: _Evaluator, rounds: int, deadline: float | None,
              min_rounds: int = 1) -> tuple[object, bool, list]:
    """OMPL path simplification, then improvement rounds; every step is kept only if the path
    stays valid, still joins the start to the goal and its cost does not get worse. For the
    "mu" (bottleneck) objective a step must also raise the minimum µ by more than ``_MU_GAIN``
    or shorten the path (equal-µ changes would otherwise let the path drift), and the path may
    not grow beyond ``MU_LENGTH_CAP`` times its simplified length (the bases would otherwise
    buy small µ gains with long back-and-forth manoeuvres).

    Steps: ``reduceVertices``, ``partialShortcutPath``, ``reduceVertices``,
    ``collapseCloseVertices``; then up to ``rounds`` rounds of ``perturbPath`` (100 random local
    perturbations, accepted by the objective: this raises the minimum µ for "mu") followed by
    ``reduceVertices``. Rounds stop at ``deadline`` (perf_counter seconds) once ``min_rounds``
    are done; with ``deadline=None`` exactly ``rounds`` rounds run (reproducible).
    OMPL's own acceptance inside ``perturbPath`` subtracts costs, which is wrong for a min
    (bottleneck) cost, hence the outer check.

    Returns (path, changed, cost history [[perf_counter time, cost]...] after each round).
    """
    ps = og.PathSimplifier(si, goal, obj)
    best = og.PathGeometric(path)
    best_cost = _path_cost(best, obj)
    best_length = best.length()
    bottleneck = isinstance(obj, _MinMuObjective)
    start_platform = states_to_arrays([best.getState(0)])[1]
    changed = False
    history = []
    length_cap = math.inf     # set after the shortening steps

    def attempt(step) -> None:
        nonlocal best, best_cost, best_length, changed
        trial = og.PathGeometric(best)
        step(trial)
        n = trial.getStateCount()
        if n < 2 or not np.array_equal(states_to_arrays([trial.getState(0)])[1], start_platform):
            return
        if not goal.isSatisfied(trial.getState(n - 1)) or not _path_ok(trial, evaluator):
            return
        c = _path_cost(trial, obj)
        if obj.isCostBetterThan(ob.Cost(best_cost), ob.Cost(c)):
            return   # worse
        length = trial.length()
        if bottleneck:
            if length > length_cap:
                return   # µ alone would buy tiny gains with long manoeuvres: cap the detour
            if not (c > best_cost + _MU_GAIN or length < best_length):
                return   # min µ has plateaus: without a real gain, only a shorter path may replace it
        changed = changed or c != best_cost or n != best.getStateCount()
        best, best_cost, best_length = trial, c, length

    for step in (ps.reduceVertices, ps.partialShortcutPath, ps.reduceVertices, ps.collapseCloseVertices):
        attempt(step)
    history.append([time.perf_counter(), best_cost])
    length_cap = MU_LENGTH_CAP * best_length

    def perturb(p) -> None:
        if p.getStateCount() < _PERTURB_MIN_STATES:
            p.interpolate(_PERTURB_MIN_STATES)
        ps.perturbPath(p, _PERTURB_STEP, 100, 100)

    for r in range(rounds):
        if deadline is not None and r >= min_rounds and time.perf_counter() >= deadline:
            break
        attempt(perturb)
        attempt(ps.reduceVertices)
        history.append([time.perf_counter(), best_cost])
    return best, changed, history


# --------------------------------------------------------------------------------------------
# the planner
# --------------------------------------------------------------------------------------------
def plan_segment(problem: SegmentProblem, *, planner: str = DEFAULT_PLANNER, base_model: str = "reeds-shepp",
                 turning_radius: float = 0.3, objective: str = "mu", time_limit: float | None = 5.0,
                 iterations: int | None = None, simplify: bool = True, seed: int = 0,
                 mu_min: float = 0.0, goal_tolerance: float = 0.02, debug: bool = False,
                 improve_rounds: int | None = None, direct: bool = True) -> SegmentResult:
    """Plan one segment with an OMPL geometric planner.

    Parameters
    ----------
    problem : SegmentProblem
    planner : str
        OMPL planner name, one of :data:`PLANNERS`. The default, RRTConnect, found a first
        solution fastest and most reliably in the measurements (``tools/bench_sampling.py``);
        the improvement rounds then raise µ for the rest of the budget.
    base_model : "reeds-shepp" | "dubins"
        Car-like motion of each base: forward and backward, or forward only.
    turning_radius : float [m]
        Minimum turning radius of the bases (>= 0.02 m).
    objective : "mu" | "length" | "mu+length"
        See the module docstring.
    time_limit : float or None [s]
        Wall-clock budget of the whole segment (not reproducible). Optimising planners get
        ``SOLVE_SHARE`` of it for ``solve()``; RRTConnect/RRT stop at their first solution;
        the improvement rounds (``simplify``) then run until ``time_limit`` is used up.
    iterations : int or None
        Iteration budget of ``solve()`` (``numIterations()`` for RRT*/BIT*, otherwise the number
        of termination checks, about one per iteration), followed by exactly ``IMPROVE_ROUNDS``
        improvement rounds: reproducible. With both budgets, the first one reached ends the
        solve (a binding ``time_limit`` makes the run irreproducible).
    simplify : bool
        Run OMPL's ``PathSimplifier`` on the solution (reduceVertices, partialShortcutPath,
        collapseCloseVertices) and then improvement rounds (perturbPath + reduceVertices);
        each step is kept only if the path stays valid and its cost does not get worse.
    seed : int
        Seeds OMPL's RNG (``seed + 1``) and the goal sampler (``np.random.default_rng(seed)``).
    mu_min : float [N]
        Margin the "mu+length" penalty is relative to (``valid_batch`` already enforces it).
    goal_tolerance : float [m]
        Platform distance at which the planner's goal is reached; the path is then closed
        exactly on ``problem.goal_platform``.
    debug : bool
        Let OMPL print its INFO/DEBUG messages.
    improve_rounds : int or None
        Number of improvement rounds after solving (with ``simplify``), overriding the defaults
        above; they still stop at ``time_limit``.
    direct : bool
        For a planner that stops at its first solution (RRTConnect, RRT), first try the single
        motion from the start to each goal state of the pool (in the sampler's order) and take
        the first valid one without searching (``stats["direct"]``, 0 iterations).

    Returns
    -------
    SegmentResult
        Dense states: every consecutive pair within BASE_STEP of path length per base and
        PLATFORM_STEP of platform displacement, every state valid.

    Raises
    ------
    InputError
        Bad problem or options, an invalid start state, an unsupported combination.
    PlanningFailed
        No valid goal placement, or no exact solution within the budget.
    """
    sb, sp, gp = _check_problem(problem)
    _check_options(planner, base_model, turning_radius, objective, time_limit, iterations, seed, mu_min,
                   goal_tolerance)
    info = _INFO[planner]
    previous_level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_DEBUG if debug else ou.LOG_NONE)
    try:
        return _plan(problem, sb, sp, gp, planner, info, base_model, float(turning_radius), objective,
                     time_limit, iterations, bool(simplify), int(seed), float(mu_min), float(goal_tolerance),
                     improve_rounds, bool(direct))
    finally:
        ou.setLogLevel(previous_level)


class _Setup:
    """The OMPL objects of one segment: space, SimpleSetup, checkers, objective, goal.

    Built in this order: space, SimpleSetup, validity checker and batched motion validator (on a
    shared :class:`_Evaluator`), start state (must be valid), goal pool and goal, objective.
    Call :meth:`release` when done (the Python callbacks and OMPL objects reference each other
    through C++, which the garbage collector cannot see).
    """

    def __init__(self, problem: SegmentProblem, *, base_model: str, turning_radius: float, objective: str,
                 mu_min: float, goal_tolerance: float, rng: np.random.Generator):
        self.space = build_space(problem.bounds, problem.robot.base_radius, problem.z_range,
                                 base_model=base_model, turning_radius=turning_radius)
        self.ss = og.SimpleSetup(self.space)
        self.si = self.ss.getSpaceInformation()
        self.ev = _Evaluator(self.si, self.space, problem, need_mu=objective in ("mu", "mu+length"))
        self.checker = _ValidityChecker(self.si, self.ev)
        self.validator = _BatchMotionValidator(self.si, self.ev)
        self.ss.setStateValidityChecker(self.checker)
        self.si.setMotionValidator(self.validator)
        self.si.setup()
        try:
            self._start_and_goal(problem, rng)
        except BaseException:
            self.release()          # break the callback <-> OMPL cycle before the error propagates
            raise
        self.goal = _PlatformGoal(self.si, np.asarray(problem.goal_platform, dtype=np.float64), self.pool,
                                  goal_tolerance)
        self.ss.setGoal(self.goal)
        self.obj = _build_objective(objective, self.si, self.ev, mu_min)
        self.ss.setOptimizationObjective(self.obj)

    def _start_and_goal(self, problem: SegmentProblem, rng: np.random.Generator) -> None:
        self.start = self.si.allocState()
        arrays_to_state(problem.start_bases, problem.start_platform, self.start)
        if not self.ev.state(self.start)[0]:
            raise InputError("problem.start_bases with start_platform is not a valid state "
                             "(out of bounds, in collision or µ <= µ_min)")
        self.ss.setStartState(self.start)
        self.pool = _goal_pool(problem, rng, self.ev)
        if len(self.pool) == 0:
            raise PlanningFailed("no valid goal base placement found for the goal platform", segment=None,
                                 reason="goal_bases_sampler gave no valid placement for the goal platform")

    def release(self) -> None:
        self.ev.release()


def _direct_path(setup: "_Setup", gp: np.ndarray):
    """The path start -> goal state of the pool, for the first pool placement (in the sampler's
    order) whose single motion from the start is valid; None when there is none."""
    goal_state = setup.si.allocState()
    for pool_bases in setup.pool:
        arrays_to_state(pool_bases, gp, goal_state)
        if setup.ev.motion(setup.start, goal_state)[0]:
            return og.PathGeometric(setup.si, [setup.start, goal_state])
    return None


def _plan(problem, sb, sp, gp, planner_name, info, base_model, turning_radius, objective, time_limit,
          iterations, simplify, seed, mu_min, goal_tolerance, improve_rounds=None, direct=True) -> SegmentResult:
    t_begin = time.perf_counter()
    ou.RNG.setSeed(seed + 1)    # before any sampler or planner exists; OMPL ignores seed 0
    rng = np.random.default_rng(seed)
    setup = _Setup(problem, base_model=base_model, turning_radius=turning_radius, objective=objective,
                   mu_min=mu_min, goal_tolerance=goal_tolerance, rng=rng)
    try:
        result = _solve(problem, sb, sp, gp, planner_name, info, time_limit, iterations, simplify, setup, t_begin,
                        improve_rounds, direct)
        result.stats.update(base_model=base_model, turning_radius=turning_radius, objective=objective, seed=seed)
        return result
    finally:
        setup.release()


def _solve(problem, sb, sp, gp, planner_name, info, time_limit, iterations, simplify, setup: _Setup,
           t_begin: float, improve_rounds: int | None = None, direct: bool = True) -> SegmentResult:
    ss, si, ev, obj, goal = setup.ss, setup.si, setup.ev, setup.obj, setup.goal
    pl = info.allocate(si)
    _configure(pl, planner_name, info)
    ss.setPlanner(pl)
    ss.setup()

    solve_limit = time_limit
    if time_limit is not None and iterations is None and simplify and info.optimizing:
        solve_limit = SOLVE_SHARE * time_limit
    progress = _Progress(pl, info, solve_limit, iterations)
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
        raise PlanningFailed(
            f"{planner_name} found no exact solution within {budget} ({n_iter} iterations, {tree_states} tree states)",
            segment=None,
            reason=f"{planner_name}: no exact solution within {budget} ({tree_states} tree states)")

    path = direct if direct is not None else og.PathGeometric(ss.getSolutionPath())
    raw_cost = _path_cost(path, obj)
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
        path, simplified, history = _simplify(path, si, goal, obj, ev, rounds, deadline)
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
                    raise PlanningFailed("the motion closing the path on the goal platform is invalid",
                                         segment=None,
                                         reason="no valid motion from the path's end onto the exact goal platform")

    bases, platform = _dense(path, ev)
    start_yaw_ompl = np.remainder(sb[:, 2] + math.pi, 2.0 * math.pi) - math.pi
    if not (np.array_equal(bases[0, :, :2], sb[:, :2]) and np.array_equal(platform[0], sp)
            and np.allclose(np.remainder(bases[0, :, 2] - start_yaw_ompl + math.pi, 2 * math.pi) - math.pi, 0.0,
                            atol=1e-9)
            and np.array_equal(platform[-1], gp)):
        raise PlanningFailed(f"{planner_name} returned a path that does not join the start to the goal",
                             segment=None,
                             reason=f"{planner_name}: solution path does not join the start state to the goal platform")
    bases = _unwrap_yaw(bases, sb[:, 2])
    valid, _ = ev.evaluate(bases, platform)
    if not valid.all():
        # only inserted cusp states were not checked by the motion validator: hand on the checked
        # states alone (the pipeline turns the bases in place at cusps and re-checks)
        bases, platform = _dense(path, ev, fix_cusps=False)
        bases = _unwrap_yaw(bases, sb[:, 2])
        valid, _ = ev.evaluate(bases, platform)
    if not valid.all():
        raise PlanningFailed("the densified path failed re-validation", segment=None,
                             reason=f"{int((~valid).sum())} of {len(valid)} path states invalid after densification")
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
        "cost": _path_cost(path, obj),
        "mu_min": float(mu.min()),
        "path_length": float(path.length()),
        "base_path_length": steps_b.sum(axis=0).tolist(),
        "motion_checks": ev.motion_checks,
        "state_checks": ev.state_checks,
        "n_states": int(len(platform)),
    }
    return SegmentResult(bases=bases, platform=platform, stats=stats)
