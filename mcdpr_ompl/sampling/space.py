"""The compound state space (SE(2))^4 x R^3 and the one boundary between OMPL states and numpy.

Metric: sub-space weights 1/4 for each base and 1 for the platform, so the space's distance
``d(q, q') = (1/4) sum_j L_j + |p' - p|`` is in metres: the mean base path length (Reeds-Shepp or
Dubins length L_j) plus the platform's straight-line displacement. A motion is checked at
``motion_step_count`` equal steps, fine enough for the plan format's sample spacing.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from ompl import base as ob

from ..errors import InputError
from ..motion import BASE_SPACING, PLATFORM_SPACING
from ..robot import N_BASES

__all__ = ["BASE_STEP", "PLATFORM_STEP", "BASE_WEIGHT", "PLATFORM_WEIGHT", "states_to_arrays", "arrays_to_state",
           "motion_step_count", "build_space"]

#: Largest path length of one base between two consecutive checked / returned states [m].
BASE_STEP = BASE_SPACING
#: Largest platform displacement between two consecutive checked / returned states [m].
PLATFORM_STEP = PLATFORM_SPACING
#: Sub-space weights: distance = mean base path length + platform displacement [m].
BASE_WEIGHT = 1.0 / N_BASES
PLATFORM_WEIGHT = 1.0
#: Step slack against rounding, so that L / m <= step holds in floating point.
_STEP_SLACK = 1.0 - 1e-9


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



def build_space(bounds, base_radius: float, z_range, *, base_model: str = "reeds-shepp",
                turning_radius: float = 0.3, base_boxes=None):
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
    base_boxes : array-like, shape (4, 4), optional
        Each base centre's own box (xmin, ymin, xmax, ymax) [m], inside the inset floor; default:
        the inset floor for every base.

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
        bx0, by0, bx1, by1 = ((xmin + base_radius, ymin + base_radius, xmax - base_radius, ymax - base_radius)
                              if base_boxes is None else (float(v) for v in base_boxes[j]))
        b = ob.RealVectorBounds(2)
        b.setLow(0, bx0)
        b.setHigh(0, bx1)
        b.setLow(1, by0)
        b.setHigh(1, by1)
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


