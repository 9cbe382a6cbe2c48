"""One segment for the sampling planner: the problem it is given and the result it returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..robot import Robot
from ..task import Outcome, Status

__all__ = ["SegmentProblem", "SegmentResult"]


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
    base_margin : float or None [m]
        Sample each base only in its own box: around its start and its positions in the goal
        pool, grown by this much (inside ``bounds``); None: every base anywhere in ``bounds``.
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
    base_margin: float | None = None


@dataclass
class SegmentResult(Outcome):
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

    bases: np.ndarray | None
    platform: np.ndarray | None
    stats: dict = field(default_factory=dict)
    status: Status = Status.SOLVED
    message: str = ""
    reason: str = ""

    @classmethod
    def failed(cls, message: str, reason: str = "", stats: dict | None = None) -> "SegmentResult":
        """A failed sub-problem: no path; ``message`` says what failed, ``reason`` the short form."""
        return cls(None, None, dict(stats or {}), Status.FAILED, message, reason or message)


