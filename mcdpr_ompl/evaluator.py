"""One validity evaluator for every stage: the collision rules and the capacity margin, batched.

In the spirit of OMPL's ``StateValidityChecker``: a configuration (bases (4, 3), platform (3,))
is *valid* when it breaks no collision rule of its :class:`~mcdpr_ompl.geometry.CollisionChecker`
(built with the clearances the evaluator was made with) and its capacity margin is above
``mu_min``. The greedy adapter, the OMPL adapter (its validity checker and motion validator),
the smoothing stage and the per-segment re-check all ask the same object; the final gate
(:mod:`.validation`) checks the plan format's rules with ``mu_min = 0`` and no clearance.
"""

from __future__ import annotations

import numpy as np

from .geometry import CollisionChecker, describe
from .motion import BASE_SPACING, HEADING_TOLERANCE_DEG, PLATFORM_SPACING, base_steps, heading_errors
from .statics import SMALL_BATCH, capacity_margin

__all__ = ["ValidityEvaluator"]


class ValidityEvaluator:
    """Collision rules + µ > ``mu_min`` on batches of configurations.

    Parameters
    ----------
    checker : CollisionChecker
        The scene's collision rules, with the base clearance the evaluator plans with.
    mu_min : float [N]
        A configuration is valid only with µ strictly above this.

    Every method takes bases ``(N, 4, 3)`` (x [m], y [m], yaw [rad]) and platform ``(N, 3)`` [m].
    :meth:`valid` remembers the µ it computed, so a :meth:`mu` call on the very same arrays (as
    OMPL's objective asks right after its validity check) costs nothing.
    """

    def __init__(self, checker: CollisionChecker, mu_min: float = 0.0):
        self.checker = checker
        self.robot = checker.robot
        self.mu_min = float(mu_min)
        self._last = (None, None, None)

    def mu(self, bases: np.ndarray, platform: np.ndarray) -> np.ndarray:
        """Capacity margin (N,) [N] (the one remembered by :meth:`valid` for the same arrays)."""
        b, p, mu = self._last
        if bases is b and platform is p:
            return mu
        return capacity_margin(bases, platform, self.robot)

    def valid(self, bases: np.ndarray, platform: np.ndarray) -> np.ndarray:
        """Collision-free and µ > mu_min: bool (N,).

        µ is only computed where it can matter: not at all when every configuration collides
        (most of OMPL's rejected samples), only for the collision-free ones of a small batch
        (µ is computed pose by pose there, so the same figures).
        """
        free = np.asarray(self.checker.violations(bases, platform) == 0)
        n = free.size
        if not free.all():
            self._last = (None, None, None)
            if not free.any():
                return free
            if (n <= SMALL_BATCH and free.ndim == 1 and np.shape(bases) == (n, 4, 3)
                    and np.shape(platform) == (n, 3)):
                idx = np.flatnonzero(free)
                free[idx] = capacity_margin(np.asarray(bases)[idx], np.asarray(platform)[idx],
                                            self.robot) > self.mu_min
                return free
        mu = capacity_margin(bases, platform, self.robot)
        self._last = (bases, platform, mu)
        return free & (mu > self.mu_min)

    def violations(self, bases: np.ndarray, platform: np.ndarray) -> np.ndarray:
        """Bit mask of the broken collision rules (N,) (0: none; see :func:`~.geometry.describe`)."""
        return self.checker.violations(bases, platform)

    def path_problem(self, bases: np.ndarray, platform: np.ndarray, mu: np.ndarray) -> str | None:
        """The first rule a dense path (T samples) breaks, or None.

        Rules: sample spacing (bases and platform), µ > mu_min at every sample, every sample
        collision-free, every base's straight move between samples collision-free, and every
        base moving along its heading (the plan format's tolerance).
        """
        if base_steps(bases).max(initial=0.0) > BASE_SPACING:
            return f"a base moves more than {BASE_SPACING} m between samples"
        if np.linalg.norm(np.diff(platform, axis=0), axis=1).max(initial=0.0) > PLATFORM_SPACING:
            return f"the platform moves more than {PLATFORM_SPACING} m between samples"
        bad = np.flatnonzero(mu <= self.mu_min)
        if bad.size:
            return f"µ <= {self.mu_min} N at {bad.size} samples (min {mu.min():.2f} N)"
        mask = self.checker.violations(bases, platform)
        if mask.any():
            return "collision: " + ", ".join(describe(int(np.bitwise_or.reduce(mask))))
        if self.checker.swept_violations(bases[:-1, :, :2], bases[1:, :, :2]).any():
            return "collision: a base's straight move between samples"
        err = heading_errors(bases)[0].max(initial=0.0)
        if err > HEADING_TOLERANCE_DEG:
            return f"a base moves {err:.1f}° off its heading (differential drive allows {HEADING_TOLERANCE_DEG}°)"
        return None

    def path_ok(self, bases: np.ndarray, platform: np.ndarray, mu: np.ndarray) -> bool:
        """The path breaks no rule of :meth:`path_problem`."""
        return self.path_problem(bases, platform, mu) is None
