"""Every option of a planning run, in one place: frozen dataclasses, checked when built.

:class:`PlanOptions` is the one owner. The command line, ``mcdpr compare`` and the Python API
all build it with :meth:`PlanOptions.from_scene`, which reads a scene's ``[planner.greedy]`` and
``[planner.ompl]`` tables and applies the caller's overrides on top, so the same scene and the
same flags give the same plan everywhere. ``mcdpr check`` validates those tables with the same
code.

Nothing here imports ``ompl``: the names of the OMPL planners that run (and of those that are
refused, with the reason) are plain data, so options can be checked before OMPL is loaded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

from .errors import InputError, check_rules, is_integer, is_number
from .motion import PLATFORM_SPACING, SMOOTH_PLATFORM_STEP

__all__ = [
    "MAX_SEED",
    "DEFAULT_CLEARANCE",
    "GreedyParams",
    "PlatformParams",
    "OmplOptions",
    "SmoothingOptions",
    "MarginOptions",
    "OptimiseOptions",
    "AutoOptions",
    "PlanOptions",
    "OMPL_PLANNERS",
    "REFUSED_OMPL_PLANNERS",
    "BASE_MODELS",
    "OBJECTIVES",
    "check_combination",
    "iteration_bound",
]

#: Clearance [m] a plan keeps by default from obstacles (bases and cables) and between bases: a
#: preference, dropped on a segment that cannot keep it (a clearance the user sets is required).
DEFAULT_CLEARANCE = 0.03

#: Largest seed of a run (the sampling planner derives its per-sub-problem OMPL seeds from it).
MAX_SEED = 2**31 - 1


# ------------------------------------------------------------------------------------- greedy
@dataclass(frozen=True)
class GreedyParams:
    """Parameters of the greedy base search (command line ``--base-step`` etc., or ``[planner.greedy]``).

    base_step [m] : initial grid radius d_j of every base.
    min_step [m] : floor of the step-size reduction.
    max_iterations : k_max per segment.
    turn_in_place : offer in-place turns as candidates (not in the paper).
    turn_angle [rad] : angle of those turns.
    refine : when µ stalls, halve every step (down to min_step) before stopping.
    mu_tol [N] : smallest increase of µ that counts as an improvement.
    chunk : combinations collision-checked at a time, best µ first.
    expansions : when µ is still <= 0 at a local maximum, retry with a grid 2x, 4x, ... wider
        (this many times) before stopping (not in the paper).
    approach : when the climb towards p_{i+1} stalls at µ <= 0, drive the bases towards the best
        placement found for p_{i+1} along shortest paths around the obstacles
        (:func:`~mcdpr_ompl.greedy.approach_search`), then climb again (not in the paper).
    max_reach [m] : a base does not step farther than this (horizontally) from the platform
        target unless the step brings it closer, and a base beyond it is pulled back first
        (after the cable count, before µ): long cables sweep through the clutter.
    base_clearance [m] : extra distance the bases keep from obstacles and from each other while
        planning (the validation gate itself asks for none); e.g. 0.01 for a centimetre of safety
        at the price of longer paths.
    sub_length [m] : a segment whose platform travel exceeds this is searched towards
        intermediate targets on the straight line p_i -> p_{i+1}, at most this far apart, one
        after the other (0: the paper's single target). Each intermediate placement must have
        µ above the try's threshold at its target, which keeps the bases' path feasible for the
        platform in between.
    hold_moves : while µ at the target is still too small, a step must hold the platform somewhere
        on its line (at the anchor, a third and two thirds of the way, or at the target) on the
        way as well as at the new placement: turned half-way, turned, and every 5 cm of the drive
        (not in the paper; False: only at the new placement). The greedy planner's last rung turns it
        on when it is off (:mod:`~mcdpr_ompl.greedy_planner`).
    route : where every attempt along the straight line fails on the run's last try (its own floor;
        on the greedy rung of ``auto`` too) and the clearance route between the way-points leaves that
        line, plan the segment again through via points along the route, each leg with the same
        attempts, at the raised thresholds that failed first (not in the paper; the via points of its
        section 4, only where the straight line fails). Where the straight line crosses an obstacle
        taller than the cable exits, the routed attempt is the only one.
    """

    base_step: float = 0.25
    min_step: float = 0.05
    max_iterations: int = 60
    turn_in_place: bool = True
    turn_angle: float = math.pi / 4
    refine: bool = True
    mu_tol: float = 1e-3
    chunk: int = 64
    sub_length: float = 0.5
    expansions: int = 2
    approach: bool = True
    max_reach: float = 2.5
    base_clearance: float = 0.0
    hold_moves: bool = False
    route: bool = True

    def __post_init__(self):
        rules = [(n, lambda v: is_number(v) and v > 0, "a finite number > 0")
                 for n in ("base_step", "min_step", "turn_angle", "mu_tol", "max_reach")]
        rules += [(n, lambda v: is_number(v) and v >= 0, "a finite number >= 0")
                  for n in ("sub_length", "base_clearance")]
        rules += [("expansions", lambda v: is_integer(v) and v >= 0, "an integer >= 0")]
        rules += [(n, lambda v: is_integer(v) and v >= 1, "an integer >= 1") for n in ("max_iterations", "chunk")]
        rules += [(n, lambda v: isinstance(v, bool), "true or false") for n in ("turn_in_place", "refine", "approach",
                                                                                    "hold_moves", "route")]
        check_rules("greedy", lambda name: getattr(self, name), rules)
        if self.min_step > self.base_step:
            raise InputError(f"greedy.min_step ({self.min_step}) must be <= greedy.base_step ({self.base_step})")


@dataclass(frozen=True)
class PlatformParams:
    """Parameters of Algorithm 2 (the platform path of the greedy planner).

    step [m] : d_MP, the platform's largest displacement per sample (<= 0.02, the plan format's
        limit; default 0.016, the smoothing margin inside it).
    neighbourhood : "planar" (8 horizontal directions, height scheduled) or "3d" (also up/down).
    slack : the segment gets ``slack`` times the minimum number of samples the platform needs,
        so that it has room to detour towards better µ.
    """

    step: float = SMOOTH_PLATFORM_STEP
    neighbourhood: str = "planar"
    slack: float = 1.5

    def __post_init__(self):
        if not (isinstance(self.step, (int, float)) and 0 < self.step <= PLATFORM_SPACING):
            raise InputError(f"platform step must be in (0, {PLATFORM_SPACING}] m, got {self.step!r}")
        if self.neighbourhood not in ("planar", "3d"):
            raise InputError(f"platform neighbourhood must be 'planar' or '3d', got {self.neighbourhood!r}")
        if not (isinstance(self.slack, (int, float)) and self.slack >= 1.0):
            raise InputError(f"platform slack must be >= 1, got {self.slack!r}")


#: Keys of ``[planner.greedy]`` that set :class:`PlatformParams` fields.
PLATFORM_KEYS = {"platform_step": "step", "platform_neighbourhood": "neighbourhood", "platform_slack": "slack"}


# --------------------------------------------------------------------------------------- ompl
#: OMPL planners the sampling planner runs (``--ompl-planner``).
OMPL_PLANNERS = ("RRTConnect", "RRT", "RRTstar", "InformedRRTstar", "SORRTstar", "BITstar")
#: OMPL planners that stop at their first solution (the others optimise until the budget ends).
FIRST_SOLUTION_PLANNERS = ("RRTConnect", "RRT")
BASE_MODELS = ("reeds-shepp", "dubins")
OBJECTIVES = ("mu", "length", "mu+length")

_LAST_VALID = ("it needs motion checks that report the last valid state, which a Python motion validator "
               "cannot provide in these bindings")
_GIL = ("it grows its roadmap in a second C++ thread that needs the GIL while solve() holds it; with the Python "
        "termination condition and objective this planner uses, the solve hangs past its time limit")
_NOT_IN_WHEEL = "it is not in the ompl 2.0.1 Python wheel"
#: Planners OMPL has (or had) that cannot run here, with the reason (see ``docs/ompl_notes.md``).
REFUSED_OMPL_PLANNERS = {
    "KPIECE1": _LAST_VALID,
    "BKPIECE1": _LAST_VALID,
    "LBKPIECE1": _LAST_VALID,
    "AORRTC": "on this compound space it reports an exact solution that is a zero-length path at "
              "the goal (ompl issue #1420), and it segfaults on the Dubins space",
    "PRM": _GIL,
    "PRMstar": _GIL,
    "FMT": "on this 15-D compound space it overran its time limit (4.8 s of 2 s) and found no "
           "solution in the tests of the ompl 2.0.1 wheel",
    "BFMT": "on this 15-D compound space it overran its time limit and found no solution in the "
            "tests of the ompl 2.0.1 wheel",
    **{name: _NOT_IN_WHEEL for name in ("ABITstar", "AITstar", "EITstar", "LazyPRMstar", "TRRT", "SPARS", "SST")},
}


def check_combination(planner: str, base_model: str, objective: str) -> None:
    """Refuse, before anything is built, a combination these bindings cannot run.

    Parameters
    ----------
    planner : str
        OMPL planner name, one of :data:`OMPL_PLANNERS`.
    base_model : str
        ``"reeds-shepp"`` or ``"dubins"``.
    objective : str
        ``"mu"``, ``"length"`` or ``"mu+length"``.

    Raises
    ------
    InputError
        Unknown name, or a planner known to crash, hang or return wrong paths with these
        bindings (:data:`REFUSED_OMPL_PLANNERS`), with the reason. Every planner of
        :data:`OMPL_PLANNERS` runs with both base models and all objectives.
    """
    if not isinstance(planner, str) or planner not in OMPL_PLANNERS:
        if isinstance(planner, str) and planner in REFUSED_OMPL_PLANNERS:
            raise InputError(f"planner {planner!r} is not supported: {REFUSED_OMPL_PLANNERS[planner]}; "
                             f"choose one of {', '.join(OMPL_PLANNERS)}")
        raise InputError(f"unknown planner {planner!r}; choose one of {', '.join(OMPL_PLANNERS)}")
    if base_model not in BASE_MODELS:
        raise InputError(f"unknown base_model {base_model!r}; choose one of {', '.join(BASE_MODELS)}")
    if objective not in OBJECTIVES:
        raise InputError(f"unknown objective {objective!r}; choose one of {', '.join(OBJECTIVES)}")


_OMPL_RULES = (
    ("time_limit", lambda v: v is None or (is_number(v) and v > 0), "a number of seconds > 0 (or none)"),
    ("iterations", lambda v: v is None or (is_integer(v) and v >= 1), "an integer >= 1 (or none)"),
    ("sub_length", lambda v: is_number(v) and v >= 0, "a number of metres >= 0"),
    ("region_margin", lambda v: is_number(v) and v >= 0, "a number of metres >= 0"),
    ("base_box", lambda v: is_number(v) and v >= 0, "a number of metres >= 0"),
    ("goal_tolerance", lambda v: is_number(v) and v > 0, "a number of metres > 0"),
    ("turning_radius", lambda v: is_number(v) and v >= 0.02, "a number of metres >= 0.02"),
    ("improve_rounds", lambda v: v is None or (is_integer(v) and v >= 0), "an integer >= 0"),
    ("attempts", lambda v: is_integer(v) and v >= 1, "an integer >= 1"),
    ("splits", lambda v: is_integer(v) and v >= 0, "an integer >= 0"),
    ("stall_iterations", lambda v: is_integer(v) and v >= 0, "an integer >= 0"),
    ("simplify", lambda v: isinstance(v, bool), "true or false"),
    ("debug", lambda v: isinstance(v, bool), "true or false"),
    ("direct", lambda v: isinstance(v, bool), "true or false"),
    ("planner", lambda v: isinstance(v, str), "an OMPL planner name"),
    ("base_model", lambda v: isinstance(v, str), "'reeds-shepp' or 'dubins'"),
    ("objective", lambda v: isinstance(v, str), "'mu', 'length' or 'mu+length'"),
)


@dataclass(frozen=True)
class OmplOptions:
    """Options of the sampling planner (``--planner ompl``; scene table ``[planner.ompl]``).

    planner : OMPL planner name, one of :data:`OMPL_PLANNERS`.
    time_limit [s] : wall-clock cap of one segment (None: no cap; not reproducible when it binds).
    iterations : iteration budget of each sub-problem's ``solve()`` (reproducible; None: none).
    base_model : ``"reeds-shepp"`` (forward and backward) or ``"dubins"`` (forward only, and so is
        the post-optimisation of the segments it plans; the bases may still turn in place where
        pieces of path meet, as differential drives can).
    turning_radius [m] : minimum turning radius of the bases (>= 0.02).
    objective : ``"mu"`` (maximise the smallest µ), ``"length"`` or ``"mu+length"``.
    simplify : run OMPL's path simplifier (and the improvement rounds) on each solution.
    debug : let OMPL print its own INFO/DEBUG messages.
    goal_tolerance [m] : platform distance at which a sub-problem's goal is reached (the path is
        then closed exactly on the goal).
    region_margin [m] : the sampled region is the box around the sub-problem's platform targets
        and the bases, grown by this much.
    base_box [m] : each base is sampled in its own box inside that region: around its start and
        its positions in the goal pool, grown by this much, in the lift and on every attempt but the
        last of two or more (that one, and 0: every base anywhere in the region).
    sub_length [m] : a segment is split into sub-problems about this far apart along a
        clearance-maximising route (0: one problem per segment).
    improve_rounds : improvement rounds after solving (perturbation + vertex reduction); None
        lets the planner choose from its budget.
    attempts : a segment that fails is planned again with the next seeds, this many times in all.
    splits : a sub-problem that fails is halved (a target half-way first) at most this many times.
    direct : first-solution planners first try the direct motion to each pooled goal state.
    stall_iterations : an optimising planner (RRT*, BIT*, ...) stops a sub-problem once it has a
        solution and its best cost has not improved for this many iterations (reproducible; 0: it
        uses its whole budget).
    """

    planner: str = "RRTConnect"
    time_limit: float | None = 60.0
    iterations: int | None = 20000
    base_model: str = "reeds-shepp"
    turning_radius: float = 0.3
    objective: str = "mu"
    simplify: bool = True
    debug: bool = False
    goal_tolerance: float = 0.02
    region_margin: float = 1.5
    base_box: float = 1.0
    sub_length: float = 0.4
    improve_rounds: int | None = 0
    attempts: int = 3
    splits: int = 2
    direct: bool = True
    stall_iterations: int = 1500

    def __post_init__(self):
        check_rules("planner.ompl", lambda name: getattr(self, name), _OMPL_RULES)
        check_combination(self.planner, self.base_model, self.objective)

    @property
    def first_solution(self) -> bool:
        """The planner stops at its first solution (RRTConnect, RRT)."""
        return self.planner in FIRST_SOLUTION_PLANNERS


# ---------------------------------------------------------------------------------- smoothing
@dataclass(frozen=True)
class SmoothingOptions:
    """Options of the shared smoothing stage.

    enabled : replace the raw planner paths by re-checked B-splines where they stay valid (else
        the raw paths, still checked).
    """

    enabled: bool = True

    def __post_init__(self):
        if not isinstance(self.enabled, bool):
            raise InputError(f"smoothing.enabled: must be true or false, got {self.enabled!r}")


# ------------------------------------------------------------------------------------- margin
@dataclass(frozen=True)
class MarginOptions:
    """µ as the objective: each segment is first planned with a raised validity threshold.

    With ``enabled``, segment i is planned with µ > τ for τ = each fraction of ``schedule`` times the
    scene's µ bound (the smallest best µ the placement search finds at the way-points), largest
    first, keeping only thresholds above ``mu_min`` and below µ of the segment's start placement;
    the first τ whose segment passes the re-check is kept, and ``mu_min`` itself (the hard floor)
    comes last with the planner's full budget. The raised tries of the sampling planner get a
    quick budget (``trial_iterations`` per sub-problem, one attempt, one split, ``trial_time_limit``
    per segment; a segment solved below thresholds that failed is then lifted towards them, each
    threshold with ``trial_iterations`` per stretch and twice ``trial_time_limit``). Off
    (``--first-solution``): the plan only keeps µ > ``mu_min``, as the paper does.
    The greedy planner also tries the fractions of ``greedy_extra`` (merged into ``schedule``): it
    cannot lift a segment solved below a threshold that failed, so it needs the steps in between.
    Where the start placement's µ lies at or below a level of the schedule and ``start_share`` of it
    more than 5 % of the bound above the next threshold down (the highest level kept, else
    ``mu_min``), a threshold at ``start_share`` of the start's µ is tried first (the previous
    segment ended at a placement with little margin: without it the segment would drop to the next
    level; 0 turns it off).
    Once the plan is assembled (the sampling planner and ``auto``), the segment that holds the plan's
    smallest µ is lifted once more (with the segments within 5 % of it, as one group), up to
    ``bottleneck_lifts`` segments in turn, each lift kept where the plan's smallest µ rises more, as
    a share, than its cost (see ``lift_bottleneck`` in
    :func:`mcdpr_ompl.pipeline.plan_scene`'s run); 0 turns it off.
    """

    enabled: bool = True
    schedule: tuple = (0.6, 0.4, 0.2, 0.1, 0.05)
    trial_iterations: int = 3000
    trial_time_limit: float = 3.0
    greedy_extra: tuple = (0.5, 0.3)
    start_share: float = 0.85
    bottleneck_lifts: int = 3

    def __post_init__(self):
        if not isinstance(self.enabled, bool):
            raise InputError(f"margin.enabled: must be true or false, got {self.enabled!r}")
        if not is_number(self.start_share) or not 0 <= self.start_share < 1:
            raise InputError(f"margin.start_share: must be a fraction in [0, 1), got {self.start_share!r}")
        sched = tuple(self.schedule) if isinstance(self.schedule, (list, tuple)) else None
        if sched is None or not all(is_number(f) and 0 < f < 1 for f in sched) or list(sched) != sorted(sched, reverse=True):
            raise InputError(f"margin.schedule: must be fractions in (0, 1), largest first, got {self.schedule!r}")
        object.__setattr__(self, "schedule", sched)
        extra = tuple(self.greedy_extra) if isinstance(self.greedy_extra, (list, tuple)) else None
        if extra is None or not all(is_number(f) and 0 < f < 1 for f in extra):
            raise InputError(f"margin.greedy_extra: must be fractions in (0, 1), got {self.greedy_extra!r}")
        object.__setattr__(self, "greedy_extra", extra)
        if not is_integer(self.bottleneck_lifts) or self.bottleneck_lifts < 0:
            raise InputError(f"margin.bottleneck_lifts: must be an integer >= 0, got {self.bottleneck_lifts!r}")
        if not is_integer(self.trial_iterations) or self.trial_iterations < 1:
            raise InputError(f"margin.trial_iterations: must be an integer >= 1, got {self.trial_iterations!r}")
        if not is_number(self.trial_time_limit) or self.trial_time_limit <= 0:
            raise InputError(f"margin.trial_time_limit: must be a number of seconds > 0, got {self.trial_time_limit!r}")


# --------------------------------------------------------------------------------- optimise
@dataclass(frozen=True)
class OptimiseOptions:
    """The shared post-optimisation of every solved segment (:mod:`mcdpr_ompl.optimise`).

    enabled : shortcut and smooth each segment, keeping its µ floor and every clearance
        (``--no-optimise``: the planners' raw output, e.g. the paper's Algorithm 2 as it is).
    min_gap : smallest span, in samples, of a farthest-reach shortcut.
    random_tries : random shortcuts tried per segment after the farthest-reach pass (seeded).
    smooth : round the corners of the result with the B-spline stage (re-checked).
    base_tries : partial shortcuts per sample of the assembled plan (seeded): one base takes its
        direct motion between two samples, the platform and the other bases keep theirs
        (:func:`~mcdpr_ompl.optimise.base_shortcuts`); 0 turns them off.
    platform_tries : partial shortcuts of the platform per sample of the assembled plan (seeded,
        after a deterministic pass over each segment, its halves, quarters, ...): the platform
        takes a straight move (or its own path, retimed) between two samples of a segment, timed
        by the bases' motion, the bases keep theirs (:func:`~mcdpr_ompl.optimise.platform_shortcuts`):
        it moves while they drive where the planners held it; 0 turns them off (the pass too).
    coordinated_tries : the same for stretches whose components all move together, each along its
        own path (:func:`~mcdpr_ompl.optimise.coordinated_shortcuts`), where they moved one after
        the other; 0 turns them off (the pass too).
    rounds : most rounds of the three partial shortcuts above over the assembled plan (each round
        opens shortcuts for the next; they stop earlier when a round gains less than
        :data:`~mcdpr_ompl.pipeline.ROUND_GAIN` of the plan's cost); 0 runs none of them.
    plan_floor : once every segment is planned, optimise each segment whose smallest µ lies above the
        plan's smallest again, from the planner's output, with the floor lowered to the plan's
        smallest µ, and keep the result where it is faster: the plan's µ min (the objective)
        stays, segments give margin they have to spare for shorter, quicker paths. False
        (``--segment-floors``): every segment keeps its own smallest µ.
    """

    enabled: bool = True
    min_gap: int = 4
    random_tries: int = 200
    smooth: bool = True
    plan_floor: bool = True
    base_tries: float = 2.0
    platform_tries: float = 0.5
    coordinated_tries: float = 0.5
    rounds: int = 3

    def __post_init__(self):
        for name in ("enabled", "smooth", "plan_floor"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"optimise.{name}: must be true or false, got {getattr(self, name)!r}")
        if not is_integer(self.min_gap) or self.min_gap < 2:
            raise InputError(f"optimise.min_gap: must be an integer >= 2, got {self.min_gap!r}")
        if not is_integer(self.random_tries) or self.random_tries < 0:
            raise InputError(f"optimise.random_tries: must be an integer >= 0, got {self.random_tries!r}")
        if (isinstance(self.base_tries, bool) or not isinstance(self.base_tries, (int, float))
                or not math.isfinite(self.base_tries) or self.base_tries < 0):
            raise InputError(f"optimise.base_tries: must be a number >= 0, got {self.base_tries!r}")
        if not is_integer(self.rounds) or self.rounds < 0:
            raise InputError(f"optimise.rounds: must be an integer >= 0, got {self.rounds!r}")
        for name in ("platform_tries", "coordinated_tries"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InputError(f"optimise.{name}: must be a number >= 0, got {v!r}")


# ------------------------------------------------------------------------------------- auto
@dataclass(frozen=True)
class AutoOptions:
    """The ladder of ``--planner auto``: each segment is given to one planner after the other.

    greedy : try the greedy planner first (deterministic, fast where the floor is open).
    growth : the sampling planner's budgets, as factors of ``ompl.iterations`` and
        ``ompl.time_limit``: one rung each, in order (the default: the configured budget, then five
        times it, the budget of a 5x sampling run). The first rung keeps µ as the objective (raised thresholds); the later ones only
        ask for ``mu_min``, with new seeds (``seed_stride`` apart), to find a path at all.
    seed_stride : seed offset between the sampling rungs.
    whole_plan : when a segment fails on every rung after search, give the whole task, from the
        start, to the sampling planner alone with the last rung's budget and the run's own seed (a
        plain run: µ as the objective, its own placements all the way). The ladder inherits each
        segment's start from the rung that solved the segment before; a plain run does not, and it
        is the run ``auto`` is compared with.
    lift_greedy : where greedy solves a segment with a smallest µ below the first sampling rung's
        highest threshold, that rung's lift (:meth:`~mcdpr_ompl.sampling.OmplSegmentPlanner.lift`)
        plans its low stretches again at the thresholds above it, warm-started from greedy's path,
        and the segment keeps whatever µ that gains: µ stays the objective where the local search
        falls short.
    """

    greedy: bool = True
    growth: tuple = (1.0, 5.0)
    seed_stride: int = 500_000
    whole_plan: bool = True
    lift_greedy: bool = True

    def __post_init__(self):
        if not isinstance(self.greedy, bool):
            raise InputError(f"auto.greedy: must be true or false, got {self.greedy!r}")
        g = tuple(self.growth) if isinstance(self.growth, (list, tuple)) else None
        if g is None or not all(is_number(f) and f > 0 for f in g) or (not g and not self.greedy):
            raise InputError(f"auto.growth: must be budget factors > 0 (at least one rung in all), got {self.growth!r}")
        object.__setattr__(self, "growth", tuple(float(f) for f in g))
        if not is_integer(self.seed_stride) or not 1 <= self.seed_stride <= MAX_SEED:
            raise InputError(f"auto.seed_stride: must be an integer in [1, {MAX_SEED}], got {self.seed_stride!r}")
        if not isinstance(self.whole_plan, bool):
            raise InputError(f"auto.whole_plan: must be true or false, got {self.whole_plan!r}")
        if not isinstance(self.lift_greedy, bool):
            raise InputError(f"auto.lift_greedy: must be true or false, got {self.lift_greedy!r}")


# ----------------------------------------------------------------------------------- the run
PLANNER_KINDS = ("greedy", "ompl", "auto")


@dataclass(frozen=True)
class PlanOptions:
    """Options of one planning run; build it with :meth:`from_scene` to honour the scene's tables.

    planner : "greedy", "ompl" or "auto" (the ladder of :class:`AutoOptions`, segment by segment).
    greedy : :class:`GreedyParams`; platform : :class:`PlatformParams`.
    ompl : :class:`OmplOptions` (a mapping of its fields is accepted and checked).
    smoothing : :class:`SmoothingOptions`.
    margin : :class:`MarginOptions` (µ as the objective; ``enabled=False`` for first solutions).
    optimise : :class:`OptimiseOptions` (the shared post-optimisation; ``enabled=False`` for raw output).
    auto : :class:`AutoOptions` (the ladder of ``planner="auto"``).
    seed : seed of every random choice (numpy Generator, OMPL's RNG), in [0, :data:`MAX_SEED`].
    timings : put wall-clock times in the plan (omit them for byte-identical plan files).
    mu_min [N] : the plan must keep µ above this.
    clearance [m] : the gap the bases keep from obstacles and from each other, and the cables from
        obstacles, while planning (the post-optimisation keeps it too), >= 0.
    clearance_required : True: a segment that cannot keep ``clearance`` fails; False (the default
        clearance): such a segment is planned again with none, and its record says so.
    """

    planner: str = "greedy"
    greedy: GreedyParams = field(default_factory=GreedyParams)
    platform: PlatformParams = field(default_factory=PlatformParams)
    ompl: OmplOptions = field(default_factory=OmplOptions)
    smoothing: SmoothingOptions = field(default_factory=SmoothingOptions)
    margin: MarginOptions = field(default_factory=MarginOptions)
    optimise: OptimiseOptions = field(default_factory=OptimiseOptions)
    auto: AutoOptions = field(default_factory=AutoOptions)
    seed: int = 0
    timings: bool = True
    mu_min: float = 0.0
    clearance: float = DEFAULT_CLEARANCE
    clearance_required: bool = False

    def __post_init__(self):
        if self.planner not in PLANNER_KINDS:
            raise InputError(f"planner: expected 'greedy', 'ompl' or 'auto', got {self.planner!r}")
        if not is_number(self.mu_min) or self.mu_min < 0:
            raise InputError(f"mu_min: expected a finite number [N] >= 0 (µ > 0 is the validity rule itself), "
                             f"got {self.mu_min!r}")
        if not is_number(self.clearance) or self.clearance < 0:
            raise InputError(f"clearance: expected a finite number of metres >= 0, got {self.clearance!r}")
        if not isinstance(self.clearance_required, bool):
            raise InputError(f"clearance_required: must be true or false, got {self.clearance_required!r}")
        if not is_integer(self.seed) or not 0 <= self.seed <= MAX_SEED:
            raise InputError(f"seed: expected an integer in [0, {MAX_SEED}], got {self.seed!r}")
        for name, cls in (("greedy", GreedyParams), ("platform", PlatformParams), ("ompl", OmplOptions),
                          ("smoothing", SmoothingOptions), ("margin", MarginOptions),
                          ("optimise", OptimiseOptions), ("auto", AutoOptions)):
            value = getattr(self, name)
            if isinstance(value, dict):
                object.__setattr__(self, name, _build(cls, value, "planner.ompl" if name == "ompl" else name))
            elif not isinstance(value, cls):
                raise InputError(f"{name}: expected a {cls.__name__} or a mapping, got {type(value).__name__}")

    @property
    def label(self) -> str:
        """The planner as a plan file names it: ``"greedy"``, ``"ompl:<Name>"`` or ``"auto"`` (whose
        segments name the planner of the ladder that solved them)."""
        return self.planner if self.planner in ("greedy", "auto") else f"ompl:{self.ompl.planner}"

    @classmethod
    def from_scene(cls, scene, **overrides) -> "PlanOptions":
        """The options for ``scene``: defaults, then its ``[planner.*]`` tables, then ``overrides``.

        Parameters
        ----------
        scene : Scene
            Its ``planner`` tables: ``greedy`` (the fields of :class:`GreedyParams` plus
            ``platform_step``, ``platform_neighbourhood``, ``platform_slack``) and ``ompl`` (the
            fields of :class:`OmplOptions`).
        **overrides
            Fields of :class:`PlanOptions`. A scene's ``[planner] clearance`` sets ``clearance``
            and makes it required, unless ``clearance`` is overridden. ``greedy``, ``platform``, ``ompl``, ``smoothing``,
            ``margin`` and ``optimise`` may be mappings of some of their fields, applied over the scene's values (an
            instance replaces them whole). A ``base_step`` override below the resulting
            ``min_step`` lowers ``min_step`` with it, unless ``min_step`` is overridden too.

        Returns
        -------
        PlanOptions

        Raises
        ------
        InputError
            Unknown keys or bad values, naming the scene file and the table.
        """
        greedy, platform, ompl = table_options(scene)
        tables = getattr(scene, "planner", None) or {}
        if "clearance" in tables and "clearance" not in overrides:
            overrides = {"clearance": tables["clearance"], "clearance_required": True, **overrides}
        unknown = sorted(set(overrides) - {f.name for f in fields(cls)})
        if unknown:
            raise InputError(f"PlanOptions: unknown option(s) {', '.join(unknown)}")
        parts = {"greedy": greedy, "platform": platform, "ompl": ompl, "smoothing": {}, "margin": {},
                 "optimise": {}, "auto": {}}
        for name, base in parts.items():
            over = overrides.pop(name, None)
            if over is None:
                continue
            if isinstance(over, dict):
                if name == "greedy" and "base_step" in over and "min_step" not in over \
                        and is_number(over["base_step"]) and base.get("min_step", GreedyParams.min_step) > over["base_step"]:
                    over = {**over, "min_step": over["base_step"]}
                parts[name] = {**base, **over}
            else:
                parts[name] = over
        return cls(**parts, **overrides)


def _build(cls, values: dict, prefix: str):
    """``cls(**values)`` with unknown keys and type errors reported as InputError."""
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise InputError(f"{prefix}: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    try:
        return cls(**values)
    except TypeError as exc:
        raise InputError(f"{prefix}: {exc}") from None


def table_options(scene) -> tuple[dict, dict, dict]:
    """The scene's ``[planner.greedy]`` and ``[planner.ompl]`` tables as checked field mappings.

    Returns (greedy fields, platform fields, ompl fields); each is checked by building its
    dataclass, so a bad table fails here (InputError naming the scene file and the key).
    """
    source = getattr(scene, "source", "<scene>")
    tables = getattr(scene, "planner", None) or {}
    table = dict(tables.get("greedy", {}))
    greedy_known = {f.name for f in fields(GreedyParams)}
    unknown = sorted(set(table) - greedy_known - set(PLATFORM_KEYS))
    if unknown:
        raise InputError(f"{source}: planner.greedy: unknown key(s) {', '.join(unknown)}; known: "
                         f"{', '.join(sorted(greedy_known | set(PLATFORM_KEYS)))}")
    greedy = {k: v for k, v in table.items() if k in greedy_known}
    platform = {PLATFORM_KEYS[k]: v for k, v in table.items() if k in PLATFORM_KEYS}
    ompl = dict(tables.get("ompl", {}))
    try:
        _build(GreedyParams, greedy, "planner.greedy")
        _build(PlatformParams, platform, "planner.greedy")
        _build(OmplOptions, ompl, "planner.ompl")
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None
    return greedy, platform, ompl


def option_dict(value: Any) -> dict:
    """The fields of an options dataclass as a plain mapping (for records and run identities)."""
    return {f.name: getattr(value, f.name) for f in fields(value)}


def replace_options(opts: PlanOptions, **changes) -> PlanOptions:
    """``dataclasses.replace`` for :class:`PlanOptions`, where ``ompl`` etc. may be partial mappings."""
    out = {}
    for name, value in changes.items():
        current = getattr(opts, name)
        if isinstance(value, dict) and not isinstance(current, dict):
            value = replace(current, **value)
        out[name] = value
    return replace(opts, **out)


def iteration_bound(opts: PlanOptions) -> PlanOptions:
    """``opts`` for a run given an iteration budget: the quick raised-threshold tries of
    :class:`MarginOptions` end on their iterations too, their wall-clock cap
    (``margin.trial_time_limit``) becoming the segment's (``ompl.time_limit``; unchanged without
    one). With the cap of a few seconds, a slower or busier machine cuts some of those tries short
    and plans otherwise; with this, the same seed and iteration budget give the same plan unless
    the segment's own cap binds. ``mcdpr plan --iterations`` and the iteration-bounded comparisons
    and campaigns use it."""
    return replace_options(opts, margin={"trial_time_limit": opts.ompl.time_limit or opts.margin.trial_time_limit})
