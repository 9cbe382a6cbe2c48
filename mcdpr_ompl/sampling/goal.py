"""The goal of a sub-problem: the platform near its target; goal states drawn from a fixed pool of placements."""

from __future__ import annotations

import math

import numpy as np
from ompl import base as ob

from ..errors import InputError
from ..robot import N_BASES
from .problem import SegmentProblem
from .space import arrays_to_state
from .validity import MotionEvaluator

__all__ = ["GOAL_POOL_SIZE", "PlatformGoal", "goal_pool"]

#: Number of goal placements pre-drawn per segment (small: BIT* hangs on huge maxSampleCount).
GOAL_POOL_SIZE = 20


class PlatformGoal(ob.GoalSampleableRegion):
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


def goal_pool(problem: SegmentProblem, rng: np.random.Generator, evaluator: MotionEvaluator) -> np.ndarray:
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


