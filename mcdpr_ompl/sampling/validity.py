"""Validity for OMPL: a state validity checker and a batched motion validator on one evaluator.

:class:`MotionEvaluator` interpolates a motion with OMPL's own ``interpolate``
(``si.getMotionStates``) into ``m = ceil(max(max_j L_j / 0.05 m, |dp| / 0.02 m))`` equal steps and
checks all ``m + 1`` states with ONE ``problem.valid_batch`` call (µ for the objective with one
``problem.mu_batch`` call); results are cached per ordered pair of end states. The path handed
on is interpolated with the same rule, so it consists of the very states that were checked.
"""

from __future__ import annotations

import math

import numpy as np
from ompl import base as ob

from ..robot import N_BASES
from .problem import SegmentProblem
from .space import motion_step_count, states_to_arrays

__all__ = ["MotionEvaluator", "ValidityChecker", "BatchMotionValidator"]

_BOUNDS_TOL = 1e-9


class MotionEvaluator:
    """Interpolates motions with OMPL and evaluates them in one numpy batch; caches results.

    ``base_boxes`` (4, 4): each base centre's own bounds (default: the floor inset by the base radius).
    Without ``si`` and ``space`` (None) only :meth:`evaluate` works: the goal pool is drawn so, before
    the space exists."""

    _CACHE_MAX = 50_000

    def __init__(self, si, space, problem: SegmentProblem, need_mu: bool, base_boxes=None):
        self.si = si
        self.space = space
        self.subspaces = [] if space is None else [space.getSubspace(j) for j in range(N_BASES)]
        self.problem = problem
        self.need_mu = need_mu
        xmin, ymin, xmax, ymax = problem.bounds
        r = problem.robot.base_radius
        if base_boxes is None:
            base_boxes = np.broadcast_to([xmin + r, ymin + r, xmax - r, ymax - r], (N_BASES, 4))
        boxes = np.asarray(base_boxes, dtype=np.float64)
        self.base_lo = boxes[:, :2] - _BOUNDS_TOL          # (4, 2): each base's own box
        self.base_hi = boxes[:, 2:] + _BOUNDS_TOL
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


class ValidityChecker(ob.StateValidityChecker):
    """isValid = inside the bounds and ``problem.valid_batch`` (collision free, µ > µ_min)."""

    def __init__(self, si, evaluator: MotionEvaluator):
        super().__init__(si)
        self.ev = evaluator

    def isValid(self, state):
        return bool(self.ev.state(state)[0])

    def clearance(self, state):
        bases, platform = states_to_arrays((state,))
        return float(np.asarray(self.ev.problem.mu_batch(bases, platform)).reshape(-1)[0])


class BatchMotionValidator(ob.MotionValidator):
    """checkMotion(s1, s2): every interpolated state of the motion, in one ``valid_batch`` call."""

    def __init__(self, si, evaluator: MotionEvaluator):
        super().__init__(si)
        self.ev = evaluator

    def checkMotion(self, s1, s2):
        return bool(self.ev.motion(s1, s2)[0])


