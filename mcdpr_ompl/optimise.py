"""Shared post-optimisation: shorter, calmer segments that keep their capacity margin.

Runs after either planner, on each solved segment, before the validation gate. The planners'
raw segments are valid but wasteful: the greedy planner's Algorithm 2 alternates platform steps
and base relays (the platform zigzags, the bases shuffle back and forth), the sampling planner's
Reeds–Shepp paths carry small loops and cusps. Three steps, each re-checked with the run's
:class:`~mcdpr_ompl.evaluator.ValidityEvaluator` at the segment's own **floor** (the smallest µ
the planner achieved on the segment, or ``mu_min`` if that is higher), so a segment never loses
capacity margin or clearance, only length (the pipeline's second pass,
:attr:`~mcdpr_ompl.options.OptimiseOptions.plan_floor`, lowers the floor to the plan's smallest µ,
which the plan keeps):

1. **farthest-reach shortcutting** (deterministic): from the start, connect to the farthest
   sample of the path that a direct compound motion reaches validly (tried at the end, then
   halfway, a quarter of the way, ...), jump there and repeat. This removes back-and-forth
   motions and loops wholesale.
2. **random shortcutting** (seeded, a fixed number of tries): two random samples of the current
   path are joined directly when that is valid and lowers the cost.
3. **smoothing**: the junctions of the result are the keyframes of the shared B-spline stage
   (:func:`~mcdpr_ompl.smoothing.smooth_path`, platform and µ checked), which rounds the corners
   into arcs, so the bases turn in place less and the platform path is smooth.

A *direct compound motion* from configuration A to B: every base turns in place onto the line of
its chord (forward or reverse, whichever turns less in all; forward only for the segments the sampling
planner's ``dubins`` model planned), then all bases drive their chords and
the platform moves along its straight line, simultaneously and linearly, then the bases turn in
place to B's headings. The platform holds still during the turns. Steps stay within
:data:`~mcdpr_ompl.smoothing.MAX_STEP`, :data:`~mcdpr_ompl.smoothing.MAX_PLATFORM_STEP` and
:data:`~mcdpr_ompl.smoothing.MAX_TURN_STEP_DEG`.

Over the whole plan, after assembly, :func:`relax_headings` lets each base drive each of its legs
forward or in reverse, whichever turns it less (:func:`flip_legs`), and merges the in-place turns
that meet at junctions and way-points (:func:`merge_turns`), and drives through the small turns left
between two drives (:func:`absorb_turns`: each base turns a little before and after the corner, as
arcs, instead of every base stopping); it changes headings only (and drops the samples of absorbed
turns), re-checked. Then :func:`base_shortcuts` gives one base at a time its own direct motion
between two samples of the plan, the platform and the other bases keeping theirs (partial
shortcuts: a single base's zigzag or back-and-forth that compound shortcuts had to keep),
:func:`platform_shortcuts` gives the platform its own straight move (or its own path, retimed)
between two samples of a segment, timed by the bases, and :func:`coordinated_shortcuts` lets every
component of a stretch move at once along its own path (:func:`coordinated_shortcut`): where the
planners moved the bases while the platform was held and then the platform while the bases were
held (the greedy planner's relays), both happen together where µ allows it.

The **cost** a change must lower is the duration of the time law with the robot's limits
(:func:`~mcdpr_ompl.timing.path_duration`: speeds, yaw rate, winch speed, accelerations; the
stops where a base switches between driving and turning count), from rest to rest over the
changed stretch, plus :data:`REVERSAL_PENALTY_S` per drive reversal. The optimised segment
replaces the planner's only if it breaks no rule of
:meth:`~mcdpr_ompl.evaluator.ValidityEvaluator.path_problem` and costs less.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .evaluator import ValidityEvaluator
from .motion import (ARC_HEADING_LIMIT_DEG, IN_PLACE_TOL, drive_reversals, forward_steps, heading_errors, true_runs,
                     wrap_angle)
from .options import OptimiseOptions
from .smoothing import MAX_PLATFORM_STEP, MAX_STEP, MAX_TURN_MOVING_DEG, MAX_TURN_STEP_DEG, RawPath, smooth_path, turn_samples
from .timing import path_duration

__all__ = ["OptimisedSegment", "optimise_segment", "direct_motion", "drives_in_reverse", "path_cost", "merge_turns",
           "absorb_turns", "ABSORB_RAMP_SAMPLES", "base_shortcut", "base_shortcuts", "BASE_SHORTCUT_SPAN",
           "BASE_SHORTCUT_WINDOW", "flip_legs", "platform_shortcut", "platform_shortcuts",
           "PLATFORM_SHORTCUT_SPAN", "PLATFORM_SHORTCUT_WINDOW", "relax_headings", "REVERSAL_PENALTY_S"]

#: Extra cost of one drive reversal [s], beyond the stop the duration already counts.
REVERSAL_PENALTY_S = 1.0


@dataclass
class OptimisedSegment:
    """Output of :func:`optimise_segment`.

    bases : ndarray (T, 4, 3); platform : ndarray (T, 3); mu : ndarray (T,) [N]
        The segment to use: the optimised one, or the input when nothing improved it.
    details : dict — what was done: ``floor`` [N], ``cost_before`` / ``cost_after`` [s],
        ``shortcuts`` (accepted), ``tries``, ``smoothed`` (spans kept smooth), ``used``.
    """

    bases: np.ndarray
    platform: np.ndarray
    mu: np.ndarray
    details: dict


def _chord_headings(a_bases: np.ndarray, b_bases: np.ndarray, forward_only: bool = False):
    """The heading each base drives its chord from A to B with: along the chord or against it
    (in reverse), whichever turns it less in all (from A's heading and on to B's), along it with
    ``forward_only``; A's own heading where the base does not translate.

    a_bases, b_bases : (N, 3). Returns heading (N,) [rad], chord vector d (N, 2) [m], length (N,) [m].
    """
    d = b_bases[:, :2] - a_bases[:, :2]
    dist = np.hypot(d[:, 0], d[:, 1])
    moving = dist > IN_PLACE_TOL
    chord = np.arctan2(d[:, 1], d[:, 0])
    turn_fwd = np.abs(wrap_angle(chord - a_bases[:, 2])) + np.abs(wrap_angle(b_bases[:, 2] - chord))
    rev = wrap_angle(chord + np.pi)
    turn_rev = np.abs(wrap_angle(rev - a_bases[:, 2])) + np.abs(wrap_angle(b_bases[:, 2] - rev))
    mid = np.where(moving, np.where((turn_rev < turn_fwd) & (not forward_only), rev, chord), a_bases[:, 2])
    return mid, d, dist


def direct_motion(a_bases: np.ndarray, a_plat: np.ndarray, b_bases: np.ndarray, b_plat: np.ndarray, *,
                  forward_only: bool = False):
    """The direct compound motion A -> B (module docstring), endpoints included.

    a_bases, b_bases : (4, 3); a_plat, b_plat : (3,).
    forward_only : every base drives its chord forward (the sampling planner's ``dubins`` model).
    Returns bases (n, 4, 3) and platform (n, 3), n >= 2, row 0 = A and row -1 = B.
    """
    mid, d, dist = _chord_headings(a_bases, b_bases, forward_only)
    parts_b, parts_p = [a_bases[None]], [a_plat[None]]
    # 1. turn onto the chords
    if np.abs(wrap_angle(mid - a_bases[:, 2])).max() > 0.0:
        t = turn_samples(a_bases, mid)
        parts_b.append(t)
        parts_p.append(np.repeat(a_plat[None], t.shape[0], axis=0))
    # 2. drive the chords, the platform along its line
    n2 = int(math.ceil(max(dist.max() / MAX_STEP, np.linalg.norm(b_plat - a_plat) / MAX_PLATFORM_STEP) - 1e-12))
    if n2:
        f = np.arange(1, n2 + 1) / n2
        t = np.repeat(a_bases[None], n2, axis=0)
        t[:, :, :2] = a_bases[None, :, :2] + f[:, None, None] * d[None]
        t[:, :, 2] = mid[None]
        parts_b.append(t)
        parts_p.append(a_plat[None] + f[:, None] * (b_plat - a_plat)[None])
    # 3. turn to B's headings
    last = parts_b[-1][-1]
    if np.abs(wrap_angle(b_bases[:, 2] - last[:, 2])).max() > 0.0:
        t = turn_samples(last, b_bases[:, 2])
        parts_b.append(t)
        parts_p.append(np.repeat(b_plat[None], t.shape[0], axis=0))
    bases = np.concatenate(parts_b)
    plat = np.concatenate(parts_p)
    if bases.shape[0] == 1:                                   # A == B
        bases, plat = np.concatenate([bases, b_bases[None]]), np.concatenate([plat, b_plat[None]])
    bases[-1], plat[-1] = b_bases, b_plat                     # exact end points
    return bases, plat


def path_cost(bases: np.ndarray, platform: np.ndarray, robot) -> float:
    """Cost of a dense path [s]: its rest-to-rest duration (:func:`~mcdpr_ompl.timing.path_duration`)
    plus :data:`REVERSAL_PENALTY_S` per drive reversal. bases (T, 4, 3), platform (T, 3)."""
    if bases.shape[0] < 2:
        return 0.0
    return path_duration(bases, platform, robot) + REVERSAL_PENALTY_S * float(drive_reversals(bases).sum())


def drives_in_reverse(bases: np.ndarray) -> bool:
    """Whether some base translates against its heading between two samples (bases (T, 4, 3))."""
    forward, length = forward_steps(bases)
    return bool(((length > IN_PLACE_TOL) & (forward < 0.0)).any())


def _valid_at(evaluator: ValidityEvaluator, bases: np.ndarray, platform: np.ndarray, floor) -> np.ndarray:
    """``evaluator.valid`` and, where ``floor`` (N,) [N] is given, µ strictly above it, per sample."""
    ok = evaluator.valid(bases, platform)
    if floor is None:
        return ok
    return ok & (evaluator.mu(bases, platform) > floor)


def _turn_steps(bases: np.ndarray, platform: np.ndarray) -> np.ndarray:
    """Steps in which no base translates and the platform holds (the bases at most turn in place):
    bool (T-1,) of bases (T, 4, 3), platform (T, 3)."""
    _, length = forward_steps(bases)
    return (length <= IN_PLACE_TOL).all(axis=1) & (np.abs(np.diff(platform, axis=0)).max(axis=1) == 0.0)


def merge_turns(bases: np.ndarray, platform: np.ndarray, evaluator: ValidityEvaluator,
                floor: np.ndarray | None = None):
    """Replace every run of in-place turns (no base translates, the platform holds) by the shortest
    turn from its first headings to its last, where the new samples are valid.

    A shortcut's final turn to a junction's heading followed by the next shortcut's turn onto its
    chord becomes one turn; so do the last turn of a segment and the first of the next one. Turn
    steps stay within :data:`~mcdpr_ompl.smoothing.MAX_TURN_STEP_DEG`, and a run is only replaced
    by fewer samples.

    Parameters
    ----------
    bases : (T, 4, 3); platform : (T, 3)
    floor : (T,) [N] or None — a per-sample µ floor on top of the evaluator's: a new turn sample
        must have µ above the floor of the input sample it stands for (its ``origin``).

    Returns
    -------
    bases : (T', 4, 3); platform : (T', 3), T' <= T
    origin : int (T',) — the input sample each output sample stands for (a new turn sample: the
        run's last sample, whose segment it joins).
    """
    T = bases.shape[0]
    origin_all = np.arange(T)
    if T < 3:
        return bases, platform, origin_all
    still = _turn_steps(bases, platform)
    out_b, out_p, out_o, prev = [], [], [], 0
    step = math.radians(MAX_TURN_STEP_DEG)
    for a, b in true_runs(still):                    # steps a .. b-1 are still: samples a .. b
        dy = wrap_angle(bases[b, :, 2] - bases[a, :, 2])
        n = int(math.ceil(np.abs(dy).max() / step - 1e-12))
        if n >= b - a:
            continue
        f = (np.arange(1, n) / n)[:, None]
        mid = np.repeat(bases[a:a + 1], max(n - 1, 0), axis=0)
        mid[:, :, 2] = wrap_angle(bases[a, :, 2][None] + f * dy[None])
        mp = np.repeat(platform[a:a + 1], mid.shape[0], axis=0)
        if mid.shape[0] and not _valid_at(evaluator, mid, mp, None if floor is None else floor[b]).all():
            continue
        keep = a + 1 if n > 0 else a                 # no turn left: sample b stands for a
        out_b += [bases[prev:keep], mid]
        out_p += [platform[prev:keep], mp]
        out_o += [origin_all[prev:keep], np.full(mid.shape[0], b)]
        prev = b
    if not out_b:
        return bases, platform, origin_all
    out_b.append(bases[prev:])
    out_p.append(platform[prev:])
    out_o.append(origin_all[prev:])
    return np.concatenate(out_b), np.concatenate(out_p), np.concatenate(out_o)


#: Samples over which :func:`absorb_turns` spreads a small turn, on each side of it.
ABSORB_RAMP_SAMPLES = 10


def absorb_turns(bases: np.ndarray, platform: np.ndarray, evaluator: ValidityEvaluator,
                 floor: np.ndarray | None = None):
    """Drive through small in-place turns: spread each over the samples around it, as arcs.

    A run of in-place turns (no base translates, the platform holds) between two drives stops
    every base; when its turns are small, each base can instead turn part of the angle over the
    :data:`ABSORB_RAMP_SAMPLES` samples before the run and the rest over those after it, driving
    slightly off its chord (an arc) or turning in place while the others drive, and the run's
    samples go. A run is absorbed only if every translating step of the changed stretch stays
    within :data:`~mcdpr_ompl.motion.ARC_HEADING_LIMIT_DEG` of its heading line, every in-place
    turn step within :data:`~mcdpr_ompl.smoothing.MAX_TURN_STEP_DEG`, and every changed sample is
    valid for ``evaluator`` (µ depends on the headings through the tipping limits) with µ above
    its own ``floor`` (T,) [N] where given. The first and the last sample keep their headings.

    Parameters
    ----------
    bases : (T, 4, 3); platform : (T, 3)

    Returns
    -------
    bases : (T', 4, 3); platform : (T', 3), T' <= T (positions unchanged, headings changed)
    origin : int (T',) — the input sample each output sample is.
    """
    T = bases.shape[0]
    origin = np.arange(T)
    if T < 4:
        return bases, platform, origin
    runs = true_runs(_turn_steps(bases, platform))   # steps a .. b-1 still: samples a .. b
    if not runs:
        return bases, platform, origin
    out = bases.copy()
    drop = np.zeros(T, dtype=bool)
    cap = math.radians(MAX_TURN_STEP_DEG)
    limit = ARC_HEADING_LIMIT_DEG
    for r, (a, b) in enumerate(runs):
        theta = wrap_angle(out[b, :, 2] - out[a, :, 2])                   # (4,)
        # room on each side: up to the previous / next run (half of a shared gap), inside the path
        lo = runs[r - 1][1] if r > 0 else 0
        hi = runs[r + 1][0] if r + 1 < len(runs) else T - 1
        m1 = min(ABSORB_RAMP_SAMPLES, (a - lo) // 2 if r > 0 else a - lo)
        m2 = min(ABSORB_RAMP_SAMPLES, (hi - b) // 2 if r + 1 < len(runs) else hi - b)
        if m1 + m2 == 0 or np.abs(theta).max() > 2.0 * math.radians(limit):
            continue
        share = m1 / (m1 + m2)
        t1, t2 = theta * share, theta * (1.0 - share)
        if max(np.abs(t1).max() / max(m1, 1), np.abs(t2).max() / max(m2, 1)) > cap:
            continue
        idx = np.concatenate([np.arange(a - m1, a + 1), np.arange(b + 1, b + m2 + 1)])
        shift = np.zeros((idx.size, bases.shape[1]))
        if m1:
            shift[:m1 + 1] = t1[None] * (np.arange(m1 + 1) / m1)[:, None]
        if m2:
            shift[m1 + 1:] = -t2[None] * (1.0 - np.arange(1, m2 + 1) / m2)[:, None]
        trial = out[idx].copy()
        trial[:, :, 2] = np.where(shift == 0.0, trial[:, :, 2], wrap_angle(trial[:, :, 2] + shift))
        if b == T - 1:                               # the run ends the path: its last headings, exactly
            trial[-1, :, 2] = out[b, :, 2]
        err, moved = heading_errors(trial)
        dyaw = np.abs(wrap_angle(np.diff(trial[:, :, 2], axis=0)))
        if (err[moved] > limit).any() or (dyaw[~moved] > cap + 1e-12).any():
            continue
        if not _valid_at(evaluator, trial, platform[idx], None if floor is None else floor[idx]).all():
            continue
        out[idx] = trial
        drop[a + 1:b + 1] = True
    if not drop.any():
        return bases, platform, origin
    keep = ~drop
    return out[keep], platform[keep], origin[keep]


def flip_legs(bases: np.ndarray, platform: np.ndarray, evaluator: ValidityEvaluator, robot,
              floor: np.ndarray | None = None, fixed: np.ndarray | None = None) -> np.ndarray:
    """Drive each leg forward or in reverse, whichever turns the base least in place overall.

    For every base, a *leg* is a maximal run of samples in which it translates. Driving a leg in
    reverse (every heading of the leg turned by π) keeps it a differential-drive motion; the turns
    in place between legs are then re-spread, as the shortest turn from one leg's last heading to
    the next leg's first, over the same samples (at most
    :data:`~mcdpr_ompl.smoothing.MAX_TURN_STEP_DEG` per sample). A dynamic programme over the
    legs picks the directions that minimise turning time (``robot.base_yaw_rate_max``) plus
    :data:`REVERSAL_PENALTY_S` per drive reversal; after a flipped last leg the base keeps its
    heading.
    Sample 0 is kept. A base's new headings are kept only if every changed sample is valid for
    ``evaluator`` (µ depends on the heading through the tipping limits) and, where ``floor`` (T,)
    [N] is given, has µ above its own floor; where some are not, the legs at those samples (or next to
    a failing turn) are pinned to their own direction, a failing turn between two legs driven as
    before keeps its own samples, and the programme runs again. ``fixed`` (T,) bool: samples whose
    legs keep their direction from the start (e.g. the segments the ``dubins`` model planned, which
    drive forward).

    bases (T, 4, 3), platform (T, 3) -> bases (T, 4, 3) (headings changed only).
    """
    out = bases.copy()
    T = bases.shape[0]
    if T < 3:
        return out
    d = np.diff(bases[:, :, :2], axis=0)
    moving = np.hypot(d[..., 0], d[..., 1]) > IN_PLACE_TOL                 # (T-1, 4)
    cap = math.radians(MAX_TURN_STEP_DEG)
    w = robot.base_yaw_rate_max
    for j in range(bases.shape[1]):
        runs = true_runs(moving[:, j])               # steps a .. b-1: samples a .. b
        if not runs:
            continue
        yaw = out[:, j, 2]
        fwd = d[:, j, 0] * np.cos(yaw[:-1]) + d[:, j, 1] * np.sin(yaw[:-1])
        sign = [1.0 if fwd[a:b].sum() >= 0.0 else -1.0 for a, b in runs]
        R = len(runs)
        pinned = np.zeros(R, dtype=bool)             # legs kept in their own direction
        if fixed is not None:
            pinned[:] = [bool(fixed[a:b + 1].any()) for a, b in runs]
        kept = np.zeros(R, dtype=bool)               # turns before leg r kept as they were
        starts = np.array([r[0] for r in runs])
        ends = np.array([r[1] for r in runs])
        for _ in range(2 * R + 1):
            new, flips = _leg_headings(yaw, runs, sign, pinned, kept, cap, w)
            if new is None:
                break
            changed = np.flatnonzero(np.abs(wrap_angle(new - yaw)) > 1e-12)
            if changed.size == 0:
                break
            trial = out[changed].copy()
            trial[:, j, 2] = new[changed]
            bad = changed[~_valid_at(evaluator, trial, platform[changed], None if floor is None else floor[changed])]
            if bad.size == 0:
                out[:, j, 2] = new
                break
            # where a sample fails: its leg is pinned; a failing turn next to a flipped leg pins the flipped
            # neighbour(s), a failing turn between two legs driven as before keeps its own samples; then again
            before = (pinned.copy(), kept.copy())
            leg = np.searchsorted(starts, bad, side="right") - 1          # the leg starting at or before
            for k, t in zip(leg.tolist(), bad.tolist()):
                if k >= 0 and t <= ends[k] or k == R - 1:                 # in leg k, or after the last leg
                    pinned[max(k, 0)] = True
                    continue
                nxt = k + 1                                               # in the turn before leg nxt
                near = [i for i in (k, nxt) if i >= 0]
                if any(flips[i] for i in near):
                    pinned[[i for i in near if flips[i]]] = True
                else:
                    kept[nxt] = True
            if np.array_equal(before[0], pinned) and np.array_equal(before[1], kept):
                break
    return out


def _leg_headings(yaw: np.ndarray, runs, sign, pinned: np.ndarray, kept: np.ndarray, cap: float, w: float):
    """One base's headings (T,) after the best choice of leg directions (:func:`flip_legs`), with the
    ``pinned`` legs kept in their own direction and the turns before the legs of ``kept`` as they
    were where neither neighbour is flipped, and the flips (list of 0/1 per leg); None, None when
    nothing changes."""
    R = len(runs)
    INF = math.inf

    def turn(r, fp, fr):
        """Cost of the turn before leg r (from leg r-1, or from sample 0)."""
        a = runs[r][0]
        prev_end, gap = (yaw[0], a) if r == 0 else (yaw[runs[r - 1][1]] + math.pi * fp, a - runs[r - 1][1])
        if r == 0 and a == 0:
            return 0.0 if fr == 0 else INF          # the start sample keeps its heading
        dy = abs(float(wrap_angle(yaw[a] + math.pi * fr - prev_end)))
        return dy / w if dy <= gap * cap + 1e-9 else INF

    cost = np.full((R, 2), INF)
    back = np.zeros((R, 2), dtype=np.int64)
    for fr in (0, 1):
        if not (fr and pinned[0]):
            cost[0, fr] = turn(0, 0, fr)
    for r in range(1, R):
        for fr in (0, 1):
            if fr and pinned[r]:
                continue
            for fp in (0, 1):
                rev = REVERSAL_PENALTY_S if sign[r] * (-1) ** fr != sign[r - 1] * (-1) ** fp else 0.0
                c = cost[r - 1, fp] + turn(r, fp, fr) + rev
                if c < cost[r, fr]:
                    cost[r, fr], back[r, fr] = c, fp
    if not math.isfinite(cost[-1].min()):
        return None, None
    flips = [int(np.argmin(cost[-1]))]
    for r in range(R - 1, 0, -1):
        flips.append(int(back[r, flips[-1]]))
    flips.reverse()
    if not any(flips):
        return None, None
    new = yaw.copy()
    for (a, b), f in zip(runs, flips):
        if f:
            new[a:b + 1] = wrap_angle(yaw[a:b + 1] + math.pi)
    # re-spread the turns between legs (and hold the heading after the last one), but where a turn
    # between two legs driven as before failed once (``kept``): that one keeps its samples
    bounds = [(0, runs[0][0], flips[0])] + [(runs[r - 1][1], runs[r][0], flips[r - 1] or flips[r])
                                            for r in range(1, R)]
    for r, (s0, s1, f_any) in enumerate(bounds):
        if (f_any or not kept[r]) and s1 - s0 >= 1:
            f = np.arange(0, s1 - s0 + 1) / (s1 - s0)
            new[s0:s1 + 1] = wrap_angle(new[s0] + f * wrap_angle(new[s1] - new[s0]))
    if flips[-1]:
        new[runs[-1][1]:] = new[runs[-1][1]]
    return new, flips


def relax_headings(bases: np.ndarray, platform: np.ndarray, evaluator: ValidityEvaluator, robot,
                   floor: np.ndarray | None = None, *, forward_only: bool | np.ndarray = False):
    """:func:`flip_legs` then :func:`merge_turns` and :func:`absorb_turns`, each kept only if the
    cost (:func:`path_cost`) falls; returns bases, platform and the origin of each sample (see
    :func:`merge_turns`).

    ``floor`` (T,) [N]: an optional per-sample µ floor (e.g. each sample's segment minimum), so
    that no changed sample falls below the margin its own part of the path was planned with.
    ``forward_only``: True, no leg is flipped (the ``dubins`` model drives forward), the turns are
    merged; a (T,) bool array: the legs through its True samples keep their direction (the segments
    that model planned), the others may flip."""
    b0, p0, o0 = _settle_turns(bases, platform, evaluator, robot, floor)
    fixed = None
    if isinstance(forward_only, np.ndarray):
        if forward_only.all():
            return b0, p0, o0
        fixed = forward_only if forward_only.any() else None
    elif forward_only:
        return b0, p0, o0
    flipped = flip_legs(bases, platform, evaluator, robot, floor, fixed)
    if np.array_equal(flipped, bases):               # no leg flipped: nothing to compare
        return b0, p0, o0
    b1, p1, o1 = _settle_turns(flipped, platform, evaluator, robot, floor)
    if path_cost(b1, p1, robot) < path_cost(b0, p0, robot):
        return b1, p1, o1
    return b0, p0, o0


def _segment_runs(segment: np.ndarray) -> list[tuple[int, int]]:
    """The samples of each segment, ``[(start, stop), ...]`` with ``segment[start:stop]`` one segment's
    (``segment`` (T,) int, the samples' segments, in order)."""
    cut = (1 + np.flatnonzero(np.diff(segment) != 0)).tolist()
    return list(zip([0] + cut, cut + [len(segment)]))


def relax_headings_by_segment(bases: np.ndarray, platform: np.ndarray, segment: np.ndarray, evaluator, robot,
                              floor: np.ndarray | None = None, *, forward_only: bool | np.ndarray = False):
    """:func:`relax_headings` one segment at a time, each with its own evaluator (``evaluator``: one
    per segment, e.g. each segment's platform mass, or one for all): segment s's samples, from the
    previous segment's last one (the way-point it starts at). A segment whose pass would change the
    bases at its first sample or, but for the last segment, at its last one (the way-points where
    two segments meet) keeps its samples. ``segment`` (T,) int, the samples' segments; the
    other arguments and the returned bases, platform and origins as for :func:`relax_headings`."""
    T = bases.shape[0]
    fwd = forward_only if isinstance(forward_only, np.ndarray) else np.full(T, bool(forward_only))
    parts_b, parts_p, parts_o = [], [], []
    for a, z in _segment_runs(segment):
        lo = max(0, a - 1)
        b, p, o = relax_headings(bases[lo:z], platform[lo:z], _of_segment(evaluator, segment[a]), robot,
                                 None if floor is None else floor[lo:z], forward_only=fwd[lo:z])
        o = o + lo
        if (o[0] == lo and np.array_equal(b[0], bases[lo])
                and (z == T or (o[-1] == z - 1 and np.array_equal(b[-1], bases[z - 1])))):
            b, p, o = b[a - lo:], p[a - lo:], o[a - lo:]
        else:                     # a pass that moved a way-point sample: the segment as it was
            b, p, o = bases[a:z], platform[a:z], np.arange(a, z)
        parts_b.append(b)
        parts_p.append(p)
        parts_o.append(o)
    return np.concatenate(parts_b), np.concatenate(parts_p), np.concatenate(parts_o)


def _settle_turns(bases, platform, evaluator, robot, floor):
    """:func:`merge_turns`, then :func:`absorb_turns` where that lowers the cost; bases, platform and
    the origin of each sample."""
    mb, mp, mo = merge_turns(bases, platform, evaluator, floor)
    ab, ap, ao = absorb_turns(mb, mp, evaluator, None if floor is None else floor[mo])
    if ab.shape[0] < mb.shape[0] and path_cost(ab, ap, robot) < path_cost(mb, mp, robot):
        return ab, ap, mo[ao]
    return mb, mp, mo


#: Least cost gain [s] for which :func:`base_shortcuts` keeps a pick: a change that gains nothing
#: is not kept on the rounding of two sums (about a quarter of the picks kept on the case study
#: otherwise).
BASE_SHORTCUT_GAIN_S = 1e-9
#: Longest stretch, in samples, that :func:`base_shortcuts` replaces for one base.
BASE_SHORTCUT_SPAN = 300
#: Samples on each side of a changed stretch over which :func:`base_shortcuts` compares costs.
BASE_SHORTCUT_WINDOW = 60


def base_shortcut(bases: np.ndarray, j: int, i: int, k: int, *, forward_only: bool = False):
    """Base ``j``'s direct motion from sample ``i`` to sample ``k`` over the same samples, or None.

    The base turns in place onto the line of its chord (forward or reverse, whichever turns less in
    all; forward only with ``forward_only``), drives the chord spread evenly over the samples the
    turns leave, and turns to its heading at ``k``; None when the ``k - i`` steps cannot hold that
    within :data:`~mcdpr_ompl.smoothing.MAX_STEP` and :data:`~mcdpr_ompl.smoothing.MAX_TURN_STEP_DEG`
    per step. bases (T, 4, 3) -> base j's poses (k - i + 1, 3), row 0 = sample i, row -1 = sample k.
    """
    a, b = bases[i, j], bases[k, j]
    steps = k - i
    cap = math.radians(MAX_TURN_STEP_DEG)
    heading, chord, length = _chord_headings(a[None], b[None], forward_only)
    mid, d, dist = float(heading[0]), chord[0], float(length[0])
    out = np.repeat(a[None], steps + 1, axis=0)
    out[-1] = b
    if dist <= IN_PLACE_TOL:                         # a turn in place (or nothing)
        turn = float(wrap_angle(b[2] - a[2]))
        if abs(turn) > steps * cap + 1e-12:
            return None
        out[1:-1, 2] = wrap_angle(a[2] + turn * np.arange(1, steps) / steps)
        return out
    t1, t2 = float(wrap_angle(mid - a[2])), float(wrap_angle(b[2] - mid))
    n1 = int(math.ceil(abs(t1) / cap - 1e-12))
    n2 = int(math.ceil(abs(t2) / cap - 1e-12))
    nd = steps - n1 - n2
    if nd < max(1, int(math.ceil(dist / MAX_STEP - 1e-12))):
        return None
    if n1:
        out[1:n1 + 1, 2] = wrap_angle(a[2] + t1 * np.arange(1, n1 + 1) / n1)
    f = np.arange(1, nd + 1) / nd
    out[n1 + 1:n1 + nd + 1, :2] = a[:2] + f[:, None] * d
    out[n1 + 1:n1 + nd + 1, 2] = mid
    if n2:
        out[n1 + nd + 1:, :2] = b[:2]
        out[n1 + nd + 1:, 2] = wrap_angle(mid + t2 * np.arange(1, n2 + 1) / n2)
    out[-1] = b
    return out


def base_shortcuts(bases: np.ndarray, platform: np.ndarray, evaluator: ValidityEvaluator, robot,
                   rng: np.random.Generator, tries: int, *, floor: np.ndarray | None = None,
                   fixed: np.ndarray | None = None, segment: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Partial shortcuts: one base at a time takes its direct motion (:func:`base_shortcut`) between
    two samples, the platform and the other bases keep theirs.

    ``tries`` seeded picks from ``rng`` of a base and a stretch of at most
    :data:`BASE_SHORTCUT_SPAN` samples; a pick is kept when every changed sample is valid for
    ``evaluator`` (collisions and clearances) with µ above its own ``floor`` (T,) [N] where given,
    every swept base move is free, and the cost (:func:`path_cost`) of the stretch with
    :data:`BASE_SHORTCUT_WINDOW` samples on each side falls by more than
    :data:`BASE_SHORTCUT_GAIN_S`. Stretches through ``fixed`` (T,) bool
    samples (the ``dubins`` model's segments) are left alone. This straightens the zigzags, loops and
    back-and-forth of a single base that compound shortcuts keep because the platform or another base
    needs its own way there.

    ``evaluator`` is a :class:`~mcdpr_ompl.evaluator.ValidityEvaluator` or one per segment (each
    segment's platform mass or clearance), the latter with ``segment`` (T,) int, the samples'
    segments: a pick then changes the samples of one segment only, and where it changes that
    segment's last (a way-point, where the next one starts) the next segment's evaluator must pass
    it too, with the move from it.

    bases (T, 4, 3), platform (T, 3) -> bases (T, 4, 3) (positions and headings; the first and the
    last sample kept), the number of picks kept.
    """
    out = bases.copy()
    T = out.shape[0]
    kept = 0
    if T < 4 or tries <= 0:
        return out, kept
    w = BASE_SHORTCUT_WINDOW
    penalty = REVERSAL_PENALTY_S
    for _ in range(tries):
        j = int(rng.integers(out.shape[1]))
        i = int(rng.integers(0, T - 3))
        k = int(min(T - 1, i + rng.integers(3, BASE_SHORTCUT_SPAN + 1)))
        if fixed is not None and fixed[i:k + 1].any():
            continue
        if segment is not None and segment[i + 1] != segment[k - 1]:
            continue
        ev = _of_segment(evaluator, segment[i + 1]) if segment is not None else evaluator
        new = base_shortcut(out, j, i, k)
        if new is None or np.array_equal(new, out[i:k + 1, j]):
            continue
        trial = out[i:k + 1].copy()
        trial[:, j] = new
        inner, p_inner = trial[1:-1], platform[i + 1:k]
        if not ev.valid(inner, p_inner).all():
            continue
        if floor is not None and not (ev.mu(inner, p_inner) > floor[i + 1:k]).all():   # µ remembered
            continue
        if segment is not None and segment[k] != segment[k - 1]:
            # the stretch ends on a way-point sample (its segment's last), where the next segment
            # starts: that one's own rules (its clearance, its platform mass) hold there too
            nxt = _of_segment(evaluator, segment[k])
            if not nxt.valid(trial[-2:-1], platform[k - 1:k]).all() or \
                    nxt.checker.swept_violations(trial[-2:-1, :, :2], trial[-1:, :, :2]).any():
                continue
        # the cost (path_cost of the window; only base j's reversals change) rejects most picks that
        # get here, so it comes before the swept check (which hardly ever does)
        lo, hi = max(0, i - w), min(T, k + w + 1)
        win = out[lo:hi].copy()
        win[i - lo:k - lo + 1] = trial
        before = path_duration(out[lo:hi], platform[lo:hi], robot) + penalty * drive_reversals(out[lo:hi, j:j + 1])[0]
        after = path_duration(win, platform[lo:hi], robot) + penalty * drive_reversals(win[:, j:j + 1])[0]
        if not after < before - BASE_SHORTCUT_GAIN_S:
            continue
        if ev.checker.swept_violations(trial[:-1, :, :2], trial[1:, :, :2]).any():
            continue
        out[i:k + 1] = trial
        kept += 1
    return out, kept


#: Longest stretch [samples] of a random platform shortcut (:func:`platform_shortcuts`).
PLATFORM_SHORTCUT_SPAN = 400
#: Samples on each side of a platform shortcut whose cost it must lower, with its own.
PLATFORM_SHORTCUT_WINDOW = 60


def _step_times(bases: np.ndarray, platform: np.ndarray, robot) -> np.ndarray:
    """Each component's own time at full speed over each step [s]: (T-1, 5), columns the four bases
    (driving or turning, whichever is slower) and the platform."""
    lin = np.hypot(*np.moveaxis(np.diff(bases[:, :, :2], axis=0), -1, 0))             # (T-1, 4)
    yaw = np.abs(wrap_angle(np.diff(bases[:, :, 2], axis=0)))
    tb = np.maximum(lin / robot.base_speed_max, yaw / robot.base_yaw_rate_max)
    tp = np.linalg.norm(np.diff(platform, axis=0), axis=1) / robot.platform_speed_max
    return np.column_stack([tb, tp])


def _platform_steps(w: np.ndarray, dist: float, vp: float, cap: float) -> np.ndarray | None:
    """Step lengths s (n,) [m] summing to ``dist`` with s_k <= ``cap`` that minimise
    sum_k max(w_k, s_k / vp): the platform keeps to the bases' step times ``w`` (n,) [s] where it
    can, and spreads the rest evenly (water-filling); None when n * cap < dist."""
    n = w.size
    if dist > n * cap + 1e-12:
        return None
    s = np.minimum(cap, vp * w)
    tot = float(s.sum())
    if tot >= dist:
        return s * (dist / tot) if tot > 0.0 else s
    lo, hi = 0.0, cap / vp
    for _ in range(60):
        lam = 0.5 * (lo + hi)
        if float(np.minimum(cap, vp * np.maximum(w, lam)).sum()) < dist:
            lo = lam
        else:
            hi = lam
    s = np.minimum(cap, vp * np.maximum(w, hi))
    return s * (dist / float(s.sum()))


def platform_shortcut(bases: np.ndarray, platform: np.ndarray, i: int, k: int, robot, *,
                      straight: bool = True) -> np.ndarray | None:
    """The platform's move from sample ``i`` to sample ``k``, timed by the bases, or None.

    The bases keep their samples; the platform moves along the straight line between its positions
    at ``i`` and ``k`` (``straight``) or along its own path there (retimed), its progress over each
    step following the time the bases need for that step at full speed (driving or turning), so
    that it moves while they do rather than before or after them (:func:`_platform_steps`). None
    when the steps cannot stay within :data:`~mcdpr_ompl.smoothing.MAX_PLATFORM_STEP`.
    bases (T, 4, 3), platform (T, 3) -> platform positions (k - i + 1, 3), rows 0 and -1 kept.
    """
    n = k - i
    w = _step_times(bases[i:k + 1], platform[i:k + 1], robot)[:, :4].max(axis=1)         # (n,) the bases'
    if straight:
        a, b = platform[i], platform[k]
        dist = float(np.linalg.norm(b - a))
    else:
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(platform[i:k + 1], axis=0), axis=1))])
        dist = float(arc[-1])
    steps = _platform_steps(w, dist, robot.platform_speed_max, MAX_PLATFORM_STEP)
    if steps is None or dist <= 0.0:
        return None
    f = np.concatenate([[0.0], np.cumsum(steps)])
    out = np.empty((n + 1, 3))
    if straight:
        out[:] = a + (f / dist)[:, None] * (b - a)
    else:
        for c in range(3):
            out[:, c] = np.interp(f, arc, platform[i:k + 1, c])
    out[0], out[-1] = platform[i], platform[k]
    return out


def _of_segment(evaluator, s) -> ValidityEvaluator:
    """The evaluator of segment ``s``: ``evaluator`` itself, or its entry ``s`` when it is a sequence
    (one per segment: each segment's platform mass)."""
    return evaluator if isinstance(evaluator, ValidityEvaluator) else evaluator[int(s)]


def platform_shortcuts(bases: np.ndarray, platform: np.ndarray, segment: np.ndarray, evaluator,
                       robot, rng: np.random.Generator, tries: int, *, floor: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Partial shortcuts of the platform: it takes its straight move (:func:`platform_shortcut`)
    between two samples of one segment, the bases keep theirs.

    First each segment whole (way-point to way-point), then its halves, quarters, ... down to
    :data:`PLATFORM_SHORTCUT_WINDOW` samples (deterministic), then ``tries`` seeded picks from ``rng``
    of a stretch of at most :data:`PLATFORM_SHORTCUT_SPAN` samples. A change is kept when every
    changed sample is valid for ``evaluator`` with µ above its own ``floor`` (T,) [N] where given, and
    the cost (:func:`path_cost`) of the stretch with :data:`PLATFORM_SHORTCUT_WINDOW` samples on
    each side falls. The way-point samples (each segment's last) are never changed. This lets the
    platform move while the bases drive where the planners held it still and moved it afterwards
    (the greedy planner's relays), and straightens its zigzags.

    ``evaluator`` is a :class:`~mcdpr_ompl.evaluator.ValidityEvaluator` or one per segment (each
    segment's platform mass); ``robot`` gives the limits of the cost.

    bases (T, 4, 3), platform (T, 3), segment (T,) int -> platform (T, 3), the number of changes kept.
    """
    out = platform.copy()
    T = out.shape[0]
    kept = 0
    w = PLATFORM_SHORTCUT_WINDOW

    def attempt(i, k):
        if k - i < 2 or segment[i + 1] != segment[k]:
            return False
        lo, hi = max(0, i - w), min(T, k + w + 1)
        base_cost = path_cost(bases[lo:hi], out[lo:hi], robot)
        ev = _of_segment(evaluator, segment[k])
        for straight in (True, False):
            new = platform_shortcut(bases, out, i, k, ev.robot, straight=straight)
            if new is None or np.array_equal(new, out[i:k + 1]):
                continue
            win = out[lo:hi].copy()
            win[i - lo:k - lo + 1] = new
            if path_cost(bases[lo:hi], win, robot) >= base_cost:
                continue
            inner_b, inner_p = bases[i + 1:k], new[1:-1]
            if not ev.valid(inner_b, inner_p).all():
                continue
            if floor is not None and not (ev.mu(inner_b, inner_p) > floor[i + 1:k]).all():
                continue
            out[i:k + 1] = new
            return True
        return False

    if T < 4:
        return out, kept
    for s0, stop in _segment_runs(segment):
        s1 = stop - 1                                       # the segment's last sample (its way-point)
        i0 = max(0, s0 - 1)                                 # the previous way-point (or the start)
        span = s1 - i0
        while span >= w:
            for i in range(i0, s1 - span + 1, span):
                kept += attempt(i, i + span)
            span //= 2
    for _ in range(tries):
        i = int(rng.integers(0, T - 3))
        k = int(min(T - 1, i + rng.integers(3, PLATFORM_SHORTCUT_SPAN + 1)))
        kept += attempt(i, k)
    return out, kept


def _progress(bases: np.ndarray, platform: np.ndarray, robot) -> np.ndarray:
    """Each component's own time at full speed, accumulated over the samples [s]: (T, 5), columns
    the four bases and the platform (:func:`_step_times`); row 0 is 0."""
    return np.concatenate([np.zeros((1, 5)), np.cumsum(_step_times(bases, platform, robot), axis=0)])


def _at_progress(cum: np.ndarray, poses: np.ndarray, q: np.ndarray, yaw: bool) -> np.ndarray:
    """Poses (M, D) of one component at its progress values ``q`` (M,): linear within the step of
    its samples ``poses`` (T, D) that holds each (``cum`` (T,) nondecreasing; the yaw, last column
    where ``yaw``, interpolated the short way round)."""
    T = cum.size
    n = np.clip(np.searchsorted(cum, q, side="left") - 1, 0, T - 2)
    lo, hi = cum[n], cum[n + 1]
    f = np.where(hi > lo, (q - lo) / np.where(hi > lo, hi - lo, 1.0), 1.0)
    f = np.clip(f, 0.0, 1.0)[:, None]
    a, b = poses[n], poses[n + 1]
    d = b - a
    if yaw:
        d[:, -1] = wrap_angle(d[:, -1])
    out = a + f * d
    if yaw:
        out[:, -1] = wrap_angle(out[:, -1])
    return out


def coordinated_shortcut(bases: np.ndarray, platform: np.ndarray, i: int, k: int, robot):
    """The stretch from sample ``i`` to ``k`` with every component's motion spread over it at once.

    Each base and the platform keeps its own path over the stretch (the same poses in the same
    order), but all of them move together: each component's progress (its own time at full
    speed, :func:`_progress`) grows in proportion to one common parameter, so that the stretch
    takes about as long as its slowest component alone instead of the sum of what they did one
    after the other (the greedy planner's relays: the bases drive while the platform is held, then
    the platform moves). The samples are a uniform grid of the parameter fine enough for
    :data:`~mcdpr_ompl.smoothing.MAX_STEP`, :data:`~mcdpr_ompl.smoothing.MAX_PLATFORM_STEP` and
    :data:`~mcdpr_ompl.smoothing.MAX_TURN_MOVING_DEG` per step, plus the points where a base
    switches between driving and turning in place (so no step mixes the two).
    bases (T, 4, 3), platform (T, 3) -> (bases (M + 1, 4, 3), platform (M + 1, 3)) with the end
    samples kept, or None when nothing moves.
    """
    B, P = bases[i:k + 1], platform[i:k + 1]
    cum = _progress(B, P, robot)                                                        # (n+1, 5)
    tot = cum[-1]
    moving = tot > 0.0
    if not moving.any():
        return None
    cap = np.array([min(MAX_STEP / robot.base_speed_max, math.radians(MAX_TURN_MOVING_DEG) / robot.base_yaw_rate_max)] * 4
                   + [MAX_PLATFORM_STEP / robot.platform_speed_max])
    m = int(math.ceil(float((tot / cap).max()) - 1e-9))
    u = [np.linspace(0.0, 1.0, max(m, 1) + 1)]
    lin = np.hypot(*np.moveaxis(np.diff(B[:, :, :2], axis=0), -1, 0)) > IN_PLACE_TOL    # (n, 4) drives
    turn = (~lin) & (np.abs(wrap_angle(np.diff(B[:, :, 2], axis=0))) > 0.0)
    mode = np.where(lin, 1, np.where(turn, 2, 0))
    for j in range(4):
        if not moving[j]:
            continue
        active = np.flatnonzero(mode[:, j] > 0)
        if active.size > 1:
            change = active[1:][mode[active[1:], j] != mode[active[:-1], j]]         # first step of a new mode
            u.append(cum[change, j] / tot[j])
    u = np.unique(np.clip(np.concatenate(u), 0.0, 1.0))
    u = u[np.concatenate([[True], np.diff(u) > 1e-12])]
    u[-1] = 1.0
    nb = np.empty((u.size, 4, 3))
    for j in range(4):
        nb[:, j] = _at_progress(cum[:, j], B[:, j], u * tot[j], True) if moving[j] else B[0, j]
    npl = _at_progress(cum[:, 4], P, u * tot[4], False) if moving[4] else np.repeat(P[:1], u.size, axis=0)
    nb[0], npl[0], nb[-1], npl[-1] = B[0], P[0], B[-1], P[-1]
    return nb, npl


def coordinated_shortcuts(bases: np.ndarray, platform: np.ndarray, segment: np.ndarray, evaluator,
                          robot, rng: np.random.Generator, tries: int, *, floor: np.ndarray | None = None):
    """Stretches of one segment whose components move together (:func:`coordinated_shortcut`).

    First each segment whole, then its halves, quarters, ... down to
    :data:`PLATFORM_SHORTCUT_WINDOW` samples, then ``tries`` seeded picks from ``rng`` of at most
    :data:`PLATFORM_SHORTCUT_SPAN` samples. A stretch is kept when every new sample is valid for
    ``evaluator`` with µ above its segment's ``floor`` (S,) [N] where given, every swept base move
    is free, no base moves off its heading line by more than
    :data:`~mcdpr_ompl.motion.ARC_HEADING_LIMIT_DEG`, and the cost (:func:`path_cost`) of the
    stretch falls. Way-point samples are never moved.

    ``evaluator``: one, or one per segment (as :func:`platform_shortcuts`).

    bases (T, 4, 3), platform (T, 3), segment (T,) int -> (bases (T', 4, 3), platform (T', 3),
    segment (T',), the number of stretches kept).
    """
    ob, op, oseg = bases, platform, np.asarray(segment)
    kept = 0

    def attempt(i, k):
        nonlocal ob, op, oseg
        if k - i < 2 or oseg[i + 1] != oseg[k]:
            return False
        res = coordinated_shortcut(ob, op, i, k, robot)
        if res is None:
            return False
        nb, npl = res
        ev = _of_segment(evaluator, oseg[k])
        w = PLATFORM_SHORTCUT_WINDOW
        lo, hi = max(0, i - w), min(ob.shape[0], k + w + 1)
        if (path_cost(np.concatenate([ob[lo:i], nb, ob[k + 1:hi]]), np.concatenate([op[lo:i], npl, op[k + 1:hi]]), robot)
                >= path_cost(ob[lo:hi], op[lo:hi], robot)):
            return False
        err, _ = heading_errors(nb)
        if err.size and float(err.max()) > ARC_HEADING_LIMIT_DEG:
            return False
        if not ev.valid(nb[1:-1], npl[1:-1]).all():
            return False
        if floor is not None and not (ev.mu(nb[1:-1], npl[1:-1]) > floor[oseg[k]]).all():
            return False
        if ev.checker.swept_violations(nb[:-1, :, :2], nb[1:, :, :2]).any():
            return False
        ob = np.concatenate([ob[:i], nb, ob[k + 1:]])
        op = np.concatenate([op[:i], npl, op[k + 1:]])
        oseg = np.concatenate([oseg[:i + 1], np.full(nb.shape[0] - 2, oseg[k]), oseg[k:]])
        return True

    if ob.shape[0] < 4:
        return ob, op, oseg, kept
    for s in np.unique(oseg):
        idx = np.flatnonzero(oseg == s)
        span = int(idx[-1]) - max(0, int(idx[0]) - 1)
        while span >= PLATFORM_SHORTCUT_WINDOW:
            i = max(0, int(np.flatnonzero(oseg == s)[0]) - 1)
            while i + span <= int(np.flatnonzero(oseg == s)[-1]):
                before = ob.shape[0]
                if attempt(i, i + span):
                    kept += 1
                i += span + ob.shape[0] - before
            span //= 2
    for _ in range(tries):
        T = ob.shape[0]
        i = int(rng.integers(0, T - 3))
        k = int(min(T - 1, i + rng.integers(3, PLATFORM_SHORTCUT_SPAN + 1)))
        kept += attempt(i, k)
    return ob, op, oseg, kept


def _motion_ok(evaluator: ValidityEvaluator, bases: np.ndarray, plat: np.ndarray) -> bool:
    """Every inner sample valid at the evaluator's floor and every base move between samples free."""
    if not evaluator.valid(bases[1:-1], plat[1:-1]).all():
        return False
    return not evaluator.checker.swept_violations(bases[:-1, :, :2], bases[1:, :, :2]).any()


def _junctions(bases: np.ndarray, platform: np.ndarray) -> list[int]:
    """Samples where a base or the platform changes its direction of travel, or where a run of
    in-place turns starts or ends: the keyframes of the smoothing pass."""
    d = np.diff(bases[:, :, :2], axis=0)
    moving = np.hypot(d[..., 0], d[..., 1]) > IN_PLACE_TOL                       # (T-1, 4)
    ang = np.where(moving, np.arctan2(d[..., 1], d[..., 0]), np.nan)
    dp = np.diff(platform, axis=0)
    pdir = dp / np.maximum(np.linalg.norm(dp, axis=1, keepdims=True), 1e-300)
    mode_change = (moving[1:] != moving[:-1]).any(axis=1)
    turn = np.nan_to_num(np.abs(wrap_angle(ang[1:] - ang[:-1])), nan=0.0).max(axis=1) > 1e-6
    pturn = np.abs(pdir[1:] - pdir[:-1]).max(axis=1) > 1e-6
    key = {0, bases.shape[0] - 1} | set((1 + np.flatnonzero(mode_change | turn | pturn)).tolist())
    return sorted(key)


def _splice(bases, plat, i, j, nb, npl):
    return (np.concatenate([bases[:i], nb, bases[j + 1:]]), np.concatenate([plat[:i], npl, plat[j + 1:]]))


def optimise_segment(bases: np.ndarray, platform: np.ndarray, mu: np.ndarray, evaluator: ValidityEvaluator,
                     rng: np.random.Generator, opts: OptimiseOptions, *, floor: float | None = None,
                     forward_only: bool = False) -> OptimisedSegment:
    """Post-optimise one valid segment (module docstring).

    Parameters
    ----------
    bases : (T, 4, 3); platform : (T, 3); mu : (T,) [N] — the planner's segment (valid).
    evaluator : ValidityEvaluator — the run's collision rules; its ``mu_min`` is the user's floor.
    rng : numpy Generator — the random shortcuts' (seeded by the run).
    opts : OptimiseOptions
    floor : float [N], optional — the µ every inner sample of the result must keep: by default the
        segment's own smallest µ (less 1e-9), so that every change only has to keep it; the plan's
        smallest µ (:attr:`OptimiseOptions.plan_floor`) lets a segment above it trade margin it has
        to spare for a shorter path. A floor above some of the input's inner samples is kept only
        where the shortcuts remove all of them; otherwise the input comes back (``used`` False).
        Never below ``evaluator.mu_min``.
    forward_only : the bases only drive forward (the sampling planner's ``dubins`` model): the
        shortcuts drive their chords forward and a smoothed result that drives a base in reverse is
        not kept; an input that already reverses is returned as it is.

    Returns
    -------
    OptimisedSegment — the end points are kept exactly; every sample keeps µ above the floor.
    """
    floor = max(evaluator.mu_min, float(mu.min()) - 1e-9 if floor is None else float(floor))
    ev = ValidityEvaluator(evaluator.checker, floor)
    robot = evaluator.robot
    cost0 = path_cost(bases, platform, robot)
    details = {"floor": floor, "cost_before": cost0, "cost_after": cost0, "shortcuts": 0, "tries": 0,
               "smoothed": 0, "used": False}
    T = bases.shape[0]
    if not opts.enabled or T < 3 or (forward_only and drives_in_reverse(bases)):
        return OptimisedSegment(bases, platform, mu, details)
    tries = 0
    # 1. farthest reach
    nodes_b, nodes_p = [bases[:1]], [platform[:1]]
    junctions = [0]
    i = shortcuts = 0
    while i < T - 1:
        gap = T - 1 - i
        took = False
        while gap >= opts.min_gap:
            j = i + gap
            nb, npl = direct_motion(bases[i], platform[i], bases[j], platform[j], forward_only=forward_only)
            tries += 1
            if _motion_ok(ev, nb, npl) and path_cost(nb, npl, robot) < path_cost(bases[i:j + 1], platform[i:j + 1], robot):
                nodes_b.append(nb[1:])
                nodes_p.append(npl[1:])
                i = j
                took = shortcuts = shortcuts + 1
                break
            gap //= 2
        if not took:
            j = min(T - 1, i + opts.min_gap)
            nodes_b.append(bases[i + 1:j + 1])
            nodes_p.append(platform[i + 1:j + 1])
            i = j
        junctions.append(sum(x.shape[0] for x in nodes_b) - 1)
    cb, cp = np.concatenate(nodes_b), np.concatenate(nodes_p)
    cost = path_cost(cb, cp, robot)
    # 2. random shortcuts
    jset = set(junctions)
    for _ in range(opts.random_tries):
        n = cb.shape[0]
        if n < opts.min_gap + 1:
            break
        i, j = np.sort(rng.choice(n, size=2, replace=False))
        if j - i < 2:
            continue
        tries += 1
        nb, npl = direct_motion(cb[i], cp[i], cb[j], cp[j], forward_only=forward_only)
        if nb.shape[0] >= j - i + 1 and path_cost(nb, npl, robot) >= path_cost(cb[i:j + 1], cp[i:j + 1], robot):
            continue
        if not _motion_ok(ev, nb, npl):
            continue
        b2, p2 = _splice(cb, cp, i, j, nb, npl)
        c2 = path_cost(b2, p2, robot)
        if c2 < cost:
            shift = nb.shape[0] - (j - i + 1)
            jset = {k for k in jset if k <= i} | {i, i + nb.shape[0] - 1} | {k + shift for k in jset if k >= j}
            cb, cp, cost = b2, p2, c2
            shortcuts += 1
    details.update(shortcuts=shortcuts, tries=tries)
    mb, mp, _ = merge_turns(cb, cp, ev)
    if mb.shape[0] != cb.shape[0]:
        # samples were removed, so the junction indices moved: find the junctions again on the path
        cb, cp = mb, mp
        jset = set(_junctions(cb, cp))
        cost = path_cost(cb, cp, robot)
    best_b, best_p = cb, cp
    # 3. smoothing through the junctions
    if opts.smooth:
        kidx = np.array(sorted(k for k in jset | {0, cb.shape[0] - 1} if 0 <= k < cb.shape[0]), dtype=np.int64)
        if kidx.size >= 3:
            sm = smooth_path(RawPath(cb, kidx, cp), ev, check_platform=True, check_mu=True)
            if sm.platform is not None and sm.smoothed_spans.any():
                sb, sp = sm.bases, sm.platform
                sb[0], sp[0], sb[-1], sp[-1] = cb[0], cp[0], cb[-1], cp[-1]
                smu = ev.mu(sb, sp)
                c3 = path_cost(sb, sp, robot)
                if (c3 < cost and not (forward_only and drives_in_reverse(sb))
                        and ev.path_problem(sb, sp, np.concatenate([[np.inf], smu[1:-1], [np.inf]])) is None):
                    best_b, best_p, cost = sb, sp, c3
                    details["smoothed"] = int(sm.smoothed_spans.sum())
    best_mu = evaluator.mu(best_b, best_p)
    inner = np.concatenate([[np.inf], best_mu[1:-1], [np.inf]])
    if cost < cost0 and ev.path_problem(best_b, best_p, inner) is None:
        details.update(cost_after=cost, used=True)
        return OptimisedSegment(best_b, best_p, best_mu, details)
    return OptimisedSegment(bases, platform, mu, details)
