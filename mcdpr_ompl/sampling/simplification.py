"""Path simplification and densification: OMPL's simplifier under our acceptance rule, cusps fixed."""

from __future__ import annotations

import math
import time

import numpy as np
from ompl import base as ob
from ompl import geometric as og

from ..motion import ARC_HEADING_LIMIT_DEG, heading_errors, wrap_angle
from .objectives import MinMuObjective
from .space import states_to_arrays
from .validity import MotionEvaluator

__all__ = ["MU_LENGTH_CAP", "path_cost", "dense_states", "path_ok", "unwrap_yaw", "simplify_path"]

#: "mu": improvement rounds keep the path within this factor of its simplified length.
MU_LENGTH_CAP = 1.5
_PERTURB_STEP = 0.3
_MU_GAIN = 1e-3
_PERTURB_MIN_STATES = 20
#: Steps whose motion is more than this off the base's heading line get a cusp inserted [rad]
#: (the plan format allows 10 deg; the margin is ARC_HEADING_LIMIT_DEG).
_HEADING_FIX = math.radians(ARC_HEADING_LIMIT_DEG)


def path_cost(path, obj) -> float:
    return float(path.cost(obj).value())


def _heading_fixed(s1, s2, bases: np.ndarray, platform: np.ndarray,
                   evaluator: MotionEvaluator) -> tuple[np.ndarray, np.ndarray]:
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
        err = heading_errors(bases, moved_tol=1e-12, degrees=False)[0]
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


def dense_states(path, evaluator: MotionEvaluator, fix_cusps: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The path's states at the checking resolution (each motion: its checked states).

    Where a step breaks the heading rule (a Reeds-Shepp cusp inside it), the cusp is inserted
    (see :func:`_heading_fixed`) unless ``fix_cusps`` is False.
    """
    states = path.getStates()
    bases_parts = []
    plat_parts = []
    for k in range(len(states) - 1):
        b, p = evaluator.motion_arrays(states[k], states[k + 1])
        if fix_cusps and np.any(heading_errors(b, moved_tol=1e-12, degrees=False)[0] > _HEADING_FIX):
            b, p = _heading_fixed(states[k], states[k + 1], b, p, evaluator)
        if k > 0:
            b, p = b[1:], p[1:]
        bases_parts.append(b)
        plat_parts.append(p)
    if not bases_parts:
        return states_to_arrays(states)
    return np.concatenate(bases_parts), np.concatenate(plat_parts)


def path_ok(path, evaluator: MotionEvaluator) -> bool:
    states = path.getStates()
    return all(evaluator.motion(states[k], states[k + 1])[0] for k in range(len(states) - 1))


def unwrap_yaw(bases: np.ndarray, start_yaw: np.ndarray) -> np.ndarray:
    """Continuous yaw along the path, row 0 equal to the given start yaw (exactly)."""
    yaw = bases[:, :, 2]
    step = wrap_angle(np.diff(yaw, axis=0))
    out = bases.copy()
    out[0, :, 2] = start_yaw
    out[1:, :, 2] = start_yaw[None, :] + np.cumsum(step, axis=0)
    return out


def simplify_path(path, si, goal, obj, evaluator: MotionEvaluator, rounds: int, deadline: float | None,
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
    best_cost = path_cost(best, obj)
    best_length = best.length()
    bottleneck = isinstance(obj, MinMuObjective)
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
        if not goal.isSatisfied(trial.getState(n - 1)) or not path_ok(trial, evaluator):
            return
        c = path_cost(trial, obj)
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


