"""The OMPL sampling planner: the only package that imports ``ompl``.

The configuration of the robot is the compound state

    q = (b_0, b_1, b_2, b_3, p) in (SE(2))^4 x R^3,

four car-like bases b_j = (x_j, y_j, yaw_j) that move along Reeds-Shepp curves (forward and
backward, ``base_model="reeds-shepp"``, the default) or Dubins curves (forward only,
``base_model="dubins"``) of radius ``turning_radius``, and the platform position p = (x, y, z).
A state is valid iff it lies inside the bounds and ``problem.valid_batch`` accepts it (collision
free and capacity margin µ > µ_min); µ plays the part of OMPL's "clearance".

Laid out in OMPL's own vocabulary: :mod:`.space` (the compound state space and the numpy
boundary), :mod:`.validity` (state validity checker and batched motion validator),
:mod:`.objectives`, :mod:`.goal`, :mod:`.simplification`, :mod:`.solve` (one segment:
:func:`plan_segment`) and :mod:`.planner` (the segment planner of the pipeline: sub-problems,
goal pool, halving, attempts). ``docs/ompl_notes.md`` has the measured facts of the ompl 2.0.1
wheel behind the design:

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

from ompl import util as _ou

from ..options import BASE_MODELS, OBJECTIVES, check_combination
from .goal import GOAL_POOL_SIZE
from .planner import GOAL_MU_WORTH, OMPL_BASE_MARGIN, OmplSegmentPlanner
from .problem import SegmentProblem, SegmentResult
from .solve import DEFAULT_PLANNER, MAX_TREE_EDGES, PLANNERS, plan_segment
from .space import BASE_STEP, PLATFORM_STEP, arrays_to_state, build_space, motion_step_count, states_to_arrays

# OMPL logs at DEBUG level to stdout by default; this package owns OMPL, so it silences it once.
_ou.setLogLevel(_ou.LOG_NONE)

__all__ = [
    "SegmentProblem",
    "SegmentResult",
    "OmplSegmentPlanner",
    "PLANNERS",
    "DEFAULT_PLANNER",
    "BASE_MODELS",
    "OBJECTIVES",
    "BASE_STEP",
    "PLATFORM_STEP",
    "GOAL_POOL_SIZE",
    "GOAL_MU_WORTH",
    "OMPL_BASE_MARGIN",
    "MAX_TREE_EDGES",
    "check_combination",
    "plan_segment",
    "states_to_arrays",
    "arrays_to_state",
    "build_space",
    "motion_step_count",
]
