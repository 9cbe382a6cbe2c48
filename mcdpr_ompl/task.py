"""The planner interface: one segment task in, one segment plan (with a status) out.

Both planners implement :class:`SegmentPlanner`: the greedy adapter
(:class:`~mcdpr_ompl.greedy_planner.GreedySegmentPlanner`: Algorithm 1 + 2, its ladder of
variants, the relay) and the OMPL adapter
(:class:`~mcdpr_ompl.sampling.planner.OmplSegmentPlanner`: sub-problems, goal pool, halving,
attempts). :mod:`.pipeline` hands each a :class:`SegmentTask` per way-point pair and assembles the
:class:`SegmentPlan` results; a failure is a status with a reason, not an exception, in the
spirit of OMPL's ``PlannerStatus``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from .options import PlanOptions
from .plan import History

__all__ = ["Status", "Outcome", "SegmentTask", "SegmentPlan", "SegmentPlanner", "ProgressEvent"]


class Status(enum.Enum):
    """Outcome of a segment planner (like OMPL's ``PlannerStatus``, reduced to what callers act on)."""

    SOLVED = "solved"
    FAILED = "failed"


class Outcome:
    """What a planner answers besides its path: ``status`` (a :class:`Status`), and when it failed a
    ``message`` (what failed, naming the segment and the rule) and a short ``reason``."""

    status: Status
    message: str
    reason: str

    @property
    def solved(self) -> bool:
        return self.status is Status.SOLVED


@dataclass(frozen=True)
class SegmentTask:
    """Move the platform from way-point ``index`` (``p_from``) to ``index + 1`` (``p_to``).

    index : int — the way-point pair.
    start_bases : ndarray, shape (4, 3) — x [m], y [m], yaw [rad]; valid with ``p_from``.
    p_from, p_to : ndarray, shape (3,) [m].
    scene : Scene — floor, obstacles, robot (the sampling planner routes its sub-problems on it).
    options : PlanOptions — the run's options.
    clock : () -> seconds — the run's clock (``time.perf_counter``).
    report : optional ``(done, total, what)`` — the planner reports its steps inside the segment
        (``what``: "sub-problem", "attempt", ...); it must not print.
    end_mu : float [N] — a wish, not a rule: µ worth keeping at the end placement where the planner
        chooses it (the next segment starts there, and its raised thresholds lie below its µ);
        0 for none.
    lift_to : tuple of float [N] — thresholds worth raising a solved segment's smallest µ to,
        warm-started from its path (the ones its raised tries failed at); a planner may ignore it.
    last_resort : the try at the run's own floor (``mu_min``), after every raised threshold: a
        planner may spend more there to find a path at all (the greedy planner's routed attempt).
    goal_label : what messages call ``p_to`` ("" : ``"way-point i+1"``; the legs of the greedy
        planner's routed attempt end at via points).
    final : no segment starts where this one ends (the plan's last): where a planner chooses the
        end placement anew, only this segment's µ depends on it.
    """

    index: int
    start_bases: np.ndarray
    p_from: np.ndarray
    p_to: np.ndarray
    scene: object
    options: PlanOptions
    clock: Callable[[], float]
    report: Callable[[int, int, str], None] | None = None
    end_mu: float = 0.0
    lift_to: tuple = ()
    last_resort: bool = True
    goal_label: str = ""
    final: bool = False

    def step(self, done: int, total: int, what: str) -> None:
        """Report progress inside the segment (nothing without a ``report`` callback)."""
        if self.report is not None:
            self.report(done, total, what)

    def where(self) -> str:
        """``"segment i (way-point i -> i+1)"``, for messages."""
        return f"segment {self.index} (way-point {self.index} -> {self.index + 1})"

    def goal_name(self) -> str:
        """What messages call ``p_to``: ``goal_label``, or ``"way-point i+1"``."""
        return self.goal_label or f"way-point {self.index + 1}"


@dataclass
class SegmentPlan(Outcome):
    """What a segment planner returns.

    status : Status
    bases : ndarray (K, 4, 3); platform : ndarray (K, 3); mu : ndarray (K,) [N]
        The dense segment, row 0 the task's start, the last platform row exactly ``p_to``
        (None when failed).
    iterations : int; mu_before, mu_after [N] : see :class:`~mcdpr_ompl.plan.SegmentRecord`.
    history : GreedyHistory or OmplHistory.
    details : dict — the planner's own statistics for the segment record.
    times : dict — seconds per stage (``base_search``, ``smoothing``, ``platform_path``, ...).
    message : str — when failed: what failed, naming the segment and the rule.
    reason : str — when failed: the short reason (the rule or the budget).
    """

    status: Status
    bases: np.ndarray | None = None
    platform: np.ndarray | None = None
    mu: np.ndarray | None = None
    iterations: int = 0
    mu_before: float = float("nan")
    mu_after: float = float("nan")
    history: History | None = None
    details: dict = field(default_factory=dict)
    times: dict = field(default_factory=dict)
    message: str = ""
    reason: str = ""

    @classmethod
    def failed(cls, message: str, reason: str = "", **kw) -> "SegmentPlan":
        return cls(Status.FAILED, message=message, reason=reason or message, **kw)


class SegmentPlanner(Protocol):
    """A planner of one segment at a time.

    ``label`` names it in plans (``"greedy"``, ``"ompl:RRTConnect"``); ``checker`` is the
    collision checker it plans with (the initial placement is searched with it).
    """

    label: str
    checker: object

    def plan(self, task: SegmentTask) -> SegmentPlan:
        ...


@dataclass(frozen=True)
class ProgressEvent:
    """What :func:`~mcdpr_ompl.pipeline.plan_scene` tells its ``progress`` callback.

    kind : "segment" (segment ``segment`` starts), "step" (a step inside it: ``done`` of ``total``
        ``what``), "segment-done" (it is solved: ``record``), "failed" (it failed: ``message``),
        "restart" (``auto``'s whole-plan fallback starts again from segment 0: ``message``).
    segment, n_segments : int
    elapsed : float [s] since the run started
    """

    kind: str
    segment: int
    n_segments: int
    elapsed: float
    done: int = 0
    total: int = 0
    what: str = ""
    record: object = None
    message: str = ""
