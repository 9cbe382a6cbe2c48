"""Optimisation objectives: ``mu`` (a bottleneck: maximise the smallest µ), ``length``, ``mu+length``."""

from __future__ import annotations

import math

from ompl import base as ob

from .validity import MotionEvaluator

__all__ = ["MU_PENALTY_SCALE", "MinMuObjective", "MuPenaltyObjective", "build_objective"]

#: µ scale of the "mu+length" penalty [N].
MU_PENALTY_SCALE = 2.0


class MinMuObjective(ob.OptimizationObjective):
    """Maximise the minimum capacity margin µ along the path [N].

    Cost of a state: µ; of a motion: min µ over its checked states; of a path: min over its
    motions. Larger is better; identity +inf, infinite -inf; cost threshold +inf, so an
    optimising planner uses its whole budget.
    """

    def __init__(self, si, evaluator: MotionEvaluator):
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


class MuPenaltyObjective(ob.OptimizationObjective):
    """Additive µ penalty: motion cost = d(s1, s2) * exp(-(min µ - µ_min) / MU_PENALTY_SCALE) [m]."""

    def __init__(self, si, evaluator: MotionEvaluator, mu_min: float):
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


def build_objective(name: str, si, evaluator: MotionEvaluator, mu_min: float):
    if name == "mu":
        return MinMuObjective(si, evaluator)
    multi = ob.MultiOptimizationObjective(si)
    multi.addObjective(ob.PathLengthOptimizationObjective(si), 1.0)
    if name == "mu+length":
        multi.addObjective(MuPenaltyObjective(si, evaluator, mu_min), 1.0)
    multi.lock()
    return multi


