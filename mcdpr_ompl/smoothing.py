"""Shared smoothing stage: B-spline base paths, densified, re-checked and repaired.

Input is a *raw path* that is already valid for the bases (collision-free, differential-drive
motion) — the greedy planner's turn-then-drive steps or the sampling planner's interpolated
Reeds–Shepp path — together with its *keyframes* (the greedy iterations, the OMPL vertices).

The smoothed path replaces the raw one span by span (a span joins keyframes k and k+1). Each
maximal run of smoothed spans is a clamped cubic B-spline (``scipy.interpolate.BSpline``) whose
control points are the keyframe positions of every base, on one parameter shared by the four
bases (so they stay synchronised, as in the raw motion), and — when the raw path carries a
platform — the platform keyframes too. Clamping makes runs start and end exactly on their end
keyframes, so smoothed and raw pieces join continuously. Headings come from the spline tangent,
forward or reverse, whichever continues the previous heading; where a heading must jump (a cusp,
a junction with the raw path, the final yaw) the bases turn in place first. Sampling is adaptive:
at most :data:`MAX_STEP` of translation and :data:`MAX_TURN_MOVING_DEG` of heading change per
translating sample.

Every smoothed sample and every straight move between samples is re-checked with the scene's
:class:`~mcdpr_ompl.evaluator.ValidityEvaluator`; spans where the spline collides fall back to the
raw path, and the check is repeated until the whole curve is collision-free. The curve handed on
has always been checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline

from .evaluator import ValidityEvaluator
from .motion import (ARC_HEADING_LIMIT_DEG, IN_PLACE_TOL, SMOOTH_BASE_STEP, SMOOTH_HEADING_LIMIT_DEG,
                     SMOOTH_PLATFORM_STEP, heading_errors, wrap_angle)

__all__ = ["RawPath", "SmoothPath", "smooth_path", "turn_then_drive", "turn_samples", "densify", "insert_turns", "MAX_STEP"]

#: Translation of any base between consecutive samples [m] (the format allows 0.05).
MAX_STEP = SMOOTH_BASE_STEP
#: Platform displacement between consecutive samples [m] (the format allows 0.02).
MAX_PLATFORM_STEP = SMOOTH_PLATFORM_STEP
#: Heading change of a translating base between consecutive samples [deg].
MAX_TURN_MOVING_DEG = 6.0
#: Heading change per in-place turning sample [deg].
MAX_TURN_STEP_DEG = 10.0
# SMOOTH_HEADING_LIMIT_DEG (a smoothed step further off its heading line is repaired) and
# ARC_HEADING_LIMIT_DEG (a translating step at most this far off the line of its mean heading is
# kept as it is, whatever its heading change: an arc; the sampling planner's dense paths meet it,
# and so do its cusp fix and repair_headings) are margins inside the format's 10 deg, defined in
# mcdpr_ompl.motion.


@dataclass
class RawPath:
    """A valid dense path and its keyframes.

    samples : ndarray, shape (T, 4, 3) — base poses.
    keyframe_index : ndarray of int, shape (K,) — sample index of each keyframe, increasing,
        first 0 and last T-1.
    platform : ndarray, shape (T, 3), optional — platform along the raw path (sampling planner).
    """

    samples: np.ndarray
    keyframe_index: np.ndarray
    platform: np.ndarray | None = None


@dataclass
class SmoothPath:
    """Output of :func:`smooth_path`.

    bases : ndarray, shape (T, 4, 3); platform : ndarray (T, 3) or None;
    smoothed_spans : ndarray of bool (K-1,) — which spans kept the B-spline;
    repairs : int — repair rounds needed.
    """

    bases: np.ndarray
    platform: np.ndarray | None
    smoothed_spans: np.ndarray
    repairs: int


# ---------------------------------------------------------------------------------------------
def turn_samples(pose: np.ndarray, yaw_to: np.ndarray) -> np.ndarray:
    """In-place turn of the bases ``pose`` (4, 3) to ``yaw_to`` (4,), steps of at most
    :data:`MAX_TURN_STEP_DEG` -> samples (n, 4, 3), the last one at ``yaw_to`` (n >= 1)."""
    dyaw = wrap_angle(yaw_to - pose[:, 2])
    n = max(1, int(math.ceil(np.abs(dyaw).max() / math.radians(MAX_TURN_STEP_DEG))))
    f = (np.arange(1, n + 1) / n)[:, None]
    turn = np.repeat(pose[None], n, axis=0).copy()
    turn[:, :, 2] = wrap_angle(pose[:, 2][None, :] + f * dyaw[None, :])
    return turn


def insert_turns(bases: np.ndarray, platform: np.ndarray | None = None):
    """Insert in-place turning samples wherever a heading changes by more than allowed.

    Between samples a and b, if some base's heading changes by more than
    :data:`MAX_TURN_MOVING_DEG` (and the step is neither a move along a circular arc nor a short
    turn in place), the bases first turn in place at a's positions to b's headings (in steps of
    at most :data:`MAX_TURN_STEP_DEG`), and then translate to b. A base whose straight move to b
    is off the line of b's heading turns onto the move's line instead, drives, and turns to b's
    heading after arriving. The platform, if given, holds still during the turns.

    Returns
    -------
    bases : ndarray, shape (T', 4, 3); platform : ndarray (T', 3) or None; origin : ndarray of int (T',)
        index of the input sample each output sample comes from (turn samples map to a).
    """
    dyaw = wrap_angle(np.diff(bases[:, :, 2], axis=0))                 # (T-1, 4)
    big = np.abs(dyaw).max(axis=1) > math.radians(MAX_TURN_MOVING_DEG)
    # a step along a circular arc (motion along the mean heading: e.g. a Reeds-Shepp arc of the
    # sampling planner, already checked) and a short turn in place are fine as they are
    err, moved = heading_errors(bases)
    arc = moved & (err <= ARC_HEADING_LIMIT_DEG)
    short_turn = ~moved & (np.abs(dyaw) <= math.radians(MAX_TURN_STEP_DEG) + 1e-12)
    big &= ~(arc | short_turn).all(axis=1)
    if not big.any():
        return bases, platform, np.arange(bases.shape[0])
    out_b, out_p, origin = [bases[:1]], [platform[:1]] if platform is not None else None, [np.array([0])]
    prev = 0
    for a in np.flatnonzero(big):
        # samples prev+1 .. a unchanged
        if a > prev:
            out_b.append(bases[prev + 1:a + 1])
            if platform is not None:
                out_p.append(platform[prev + 1:a + 1])
            origin.append(np.arange(prev + 1, a + 1))
        sa, sb = bases[a], bases[a + 1]
        d = sb[:, :2] - sa[:, :2]
        chord = np.arctan2(d[:, 1], d[:, 0])
        # a base whose chord is off the line of b's heading turns onto the chord instead, drives
        # it, and turns to b's heading on arrival
        off = np.abs(wrap_angle(chord - sb[:, 2]))
        off = np.minimum(off, np.pi - off)
        split = (np.hypot(d[:, 0], d[:, 1]) > IN_PLACE_TOL) & (off > math.radians(SMOOTH_HEADING_LIMIT_DEG))
        chord = np.where(np.abs(wrap_angle(chord - sa[:, 2])) > np.pi / 2, wrap_angle(chord + np.pi), chord)
        mid = np.where(split, chord, sb[:, 2])
        turn = turn_samples(sa, mid)
        out_b.append(turn)
        if platform is not None:
            out_p.append(np.repeat(platform[a:a + 1], turn.shape[0], axis=0))
        origin.append(np.full(turn.shape[0], a))
        # then the translation to b (with b's headings, or along the chord)
        drive = sb.copy()
        drive[:, 2] = mid
        out_b.append(drive[None])
        if platform is not None:
            out_p.append(platform[a + 1:a + 2])
        origin.append(np.array([a + 1]))
        if split.any():
            turn = turn_samples(drive, sb[:, 2])
            out_b.append(turn)
            if platform is not None:
                out_p.append(np.repeat(platform[a + 1:a + 2], turn.shape[0], axis=0))
            origin.append(np.full(turn.shape[0], a + 1))
        prev = a + 1
    if prev < bases.shape[0] - 1:
        out_b.append(bases[prev + 1:])
        if platform is not None:
            out_p.append(platform[prev + 1:])
        origin.append(np.arange(prev + 1, bases.shape[0]))
    return (np.concatenate(out_b), np.concatenate(out_p) if platform is not None else None,
            np.concatenate(origin))


def turn_then_drive(keyframes: np.ndarray) -> RawPath:
    """Realise greedy keyframes as differential-drive motion: turn in place, then drive straight.

    Between keyframes k and k+1 every base first turns in place to its yaw at k+1, then all
    bases translate simultaneously and linearly to k+1 (the greedy planner's candidate steps are
    built so that a translating base's yaw at k+1 lies along its motion, forward or reverse).

    Parameters
    ----------
    keyframes : ndarray, shape (K, 4, 3)

    Returns
    -------
    RawPath with samples at most :data:`MAX_STEP` apart and turns of at most
    :data:`MAX_TURN_STEP_DEG` per sample.
    """
    kf = np.asarray(keyframes, dtype=np.float64)
    pieces = [kf[:1]]
    kidx = [0]
    count = 1
    for k in range(kf.shape[0] - 1):
        a, b = kf[k], kf[k + 1]
        dyaw = wrap_angle(b[:, 2] - a[:, 2])
        nt = int(math.ceil(np.abs(dyaw).max() / math.radians(MAX_TURN_STEP_DEG) - 1e-12))
        if nt > 0:
            f = (np.arange(1, nt + 1) / nt)[:, None]
            turn = np.repeat(a[None], nt, axis=0).copy()
            turn[:, :, 2] = wrap_angle(a[:, 2][None] + f * dyaw[None])
            pieces.append(turn)
            count += nt
        dist = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]).max()
        nd = int(math.ceil(dist / MAX_STEP - 1e-12))
        if nd > 0:
            f = (np.arange(1, nd + 1) / nd)[:, None]
            drive = np.repeat(b[None], nd, axis=0).copy()
            drive[:, :, :2] = a[None, :, :2] + f[:, :, None] * (b[:, :2] - a[:, :2])[None]
            pieces.append(drive)
            count += nd
        if nt == 0 and nd == 0:   # identical keyframes: keep one sample per keyframe
            pieces.append(b[None].copy())
            count += 1
        kidx.append(count - 1)
    samples = np.concatenate(pieces)
    samples[:, :, 2] = wrap_angle(samples[:, :, 2])
    return RawPath(samples, np.asarray(kidx, dtype=np.int64))


def densify(bases: np.ndarray, platform: np.ndarray | None, n_total: int):
    """Resample a path to ``n_total`` samples by linear interpolation in the sample index.

    Used when the platform needs more steps than the bases have samples. Positions are
    interpolated linearly and headings along the shortest turn, so a translating step stays a
    translation along the same chord and a turning step stays a turn.

    Returns
    -------
    bases : ndarray, shape (n_total, 4, 3); platform : ndarray (n_total, 3) or None
    """
    T = bases.shape[0]
    if n_total <= T:
        return bases, platform
    s = np.linspace(0.0, T - 1, n_total)
    i0 = np.minimum(np.floor(s).astype(int), T - 2)
    f = (s - i0)[:, None]
    a, b = bases[i0], bases[i0 + 1]
    out = a.copy()
    out[:, :, :2] = a[:, :, :2] + f[:, :, None] * (b[:, :, :2] - a[:, :, :2])
    out[:, :, 2] = wrap_angle(a[:, :, 2] + f * wrap_angle(b[:, :, 2] - a[:, :, 2]))
    out[-1] = bases[-1]
    plat = None
    if platform is not None:
        plat = platform[i0] + f * (platform[i0 + 1] - platform[i0])
        plat[-1] = platform[-1]
    return out, plat


# ---------------------------------------------------------------------------------------------
def _clamped_spline(ctrl: np.ndarray) -> BSpline:
    """Clamped uniform B-spline on [0, 1] with the given control points (n, d), degree <= 3."""
    n = ctrl.shape[0]
    k = min(3, n - 1)
    inner = np.linspace(0.0, 1.0, n - k + 1)[1:-1]
    t = np.concatenate([np.zeros(k + 1), inner, np.ones(k + 1)])
    return BSpline(t, ctrl, k, extrapolate=False)


def _run_samples(kf: np.ndarray, kplat: np.ndarray | None, start_yaw: np.ndarray):
    """Dense samples of one smoothed run: keyframes kf (n, 4, 3) -> bases (m, 4, 3), platform (m, 3)."""
    n = kf.shape[0]
    ctrl = kf[:, :, :2].reshape(n, 8)
    if kplat is not None:
        ctrl = np.concatenate([ctrl, kplat], axis=1)
    spl = _clamped_spline(ctrl)
    der = spl.derivative()
    # initial grid, then bisect the intervals that move or turn too much
    poly = np.linalg.norm(np.diff(ctrl[:, :8].reshape(n, 4, 2), axis=0), axis=2).max(axis=1).sum()
    m = max(2, int(math.ceil(poly / MAX_STEP)) + 1)
    s = np.linspace(0.0, 1.0, m)
    knots = np.unique(spl.t)
    s = np.unique(np.concatenate([s, knots]))
    for _ in range(14):
        pts = spl(s)
        xy = pts[:, :8].reshape(-1, 4, 2)
        step = np.linalg.norm(np.diff(xy, axis=0), axis=2).max(axis=1)
        vel = der(s)[:, :8].reshape(-1, 4, 2)
        ang = np.arctan2(vel[..., 1], vel[..., 0])
        dang = np.abs(wrap_angle(np.diff(ang, axis=0)))
        dang = np.minimum(dang, np.pi - dang)
        speed = np.linalg.norm(vel, axis=2)
        moving = (speed[:-1] > 1e-9) & (speed[1:] > 1e-9)
        too_turny = (np.where(moving, dang, 0.0).max(axis=1) > math.radians(MAX_TURN_MOVING_DEG) * 0.8) & (step > 1e-6)
        bad = (step > MAX_STEP) | too_turny
        if kplat is not None:
            bad |= np.linalg.norm(np.diff(pts[:, 8:], axis=0), axis=1) > MAX_PLATFORM_STEP
        if not bad.any():
            break
        s = np.unique(np.concatenate([s, 0.5 * (s[:-1][bad] + s[1:][bad])]))
    pts = spl(s)
    pts[0], pts[-1] = ctrl[0], ctrl[-1]
    xy = pts[:, :8].reshape(-1, 4, 2)
    vel = der(s)[:, :8].reshape(-1, 4, 2)
    speed = np.linalg.norm(vel, axis=2)
    tang = np.arctan2(vel[..., 1], vel[..., 0])
    yaw = np.empty(xy.shape[:2])
    prev = np.asarray(start_yaw, dtype=np.float64).copy()
    scale = max(1e-12, float(speed.max()))
    for i in range(xy.shape[0]):
        th = tang[i]
        d = wrap_angle(th - prev)
        flip = np.abs(d) > np.pi / 2
        cand = np.where(flip, wrap_angle(th + np.pi), th)
        hold = speed[i] <= 1e-9 * scale
        prev = np.where(hold, prev, cand)
        yaw[i] = prev
    # a base that does not translate over a sample pair keeps its heading: use the chord
    bases = np.concatenate([xy, yaw[:, :, None]], axis=2)
    plat = pts[:, 8:] if kplat is not None else None
    return bases, plat


def _assemble(raw: RawPath, smooth_span: np.ndarray):
    """Concatenate smoothed runs and raw spans; returns bases, platform, span index per sample."""
    kidx = raw.keyframe_index
    K = kidx.size
    kf = raw.samples[kidx]
    kp = raw.platform[kidx] if raw.platform is not None else None
    out_b = [raw.samples[:1]]
    out_p = [raw.platform[:1]] if raw.platform is not None else None
    span_of = [np.array([0])]
    k = 0
    while k < K - 1:
        if smooth_span[k]:
            e = k
            while e < K - 1 and smooth_span[e]:
                e += 1
            yaw0 = out_b[-1][-1, :, 2]
            b, p = _run_samples(kf[k:e + 1], kp[k:e + 1] if kp is not None else None, yaw0)
            # the run ends on keyframe e's position; keep the raw yaw there as the target heading
            out_b.append(b[1:])
            if out_p is not None:
                out_p.append(p[1:])
            # span index of each sample: map the spline parameter back to spans approximately
            span_of.append(np.minimum(k + (np.arange(1, b.shape[0]) * (e - k)) // max(1, b.shape[0] - 1), e - 1))
            if not np.allclose(b[-1, :, 2], kf[e, :, 2]):
                end = b[-1:].copy()
                end[0, :, 2] = kf[e, :, 2]
                out_b.append(end)
                if out_p is not None:
                    out_p.append(p[-1:])
                span_of.append(np.array([e - 1]))
            k = e
        else:
            seg = raw.samples[kidx[k] + 1:kidx[k + 1] + 1]
            out_b.append(seg)
            if out_p is not None:
                out_p.append(raw.platform[kidx[k] + 1:kidx[k + 1] + 1])
            span_of.append(np.full(seg.shape[0], k))
            k += 1
    bases = np.concatenate(out_b)
    plat = np.concatenate(out_p) if out_p is not None else None
    span = np.concatenate(span_of)
    bases, plat, origin = insert_turns(bases, plat)
    return bases, plat, span[origin]


def smooth_path(raw: RawPath, evaluator: ValidityEvaluator, *, enabled: bool = True,
                check_platform: bool = False, check_mu: bool = False) -> SmoothPath:
    """Smooth a raw path with B-splines, re-check it, fall back to the raw path where needed.

    Parameters
    ----------
    raw : RawPath — valid raw motion and its keyframes.
    evaluator : ValidityEvaluator of the run (its collision checker and µ threshold).
    enabled : False returns the raw path (with in-place turns inserted where needed).
    check_platform : also check cables and platform (when the raw path carries the platform).
    check_mu : with ``check_platform``, a smoothed span must also keep µ above the evaluator's
        ``mu_min`` (the raw path is assumed to).

    Returns
    -------
    SmoothPath — every sample and every straight move between samples is collision-free
    (as far as the raw path was).
    """
    checker = evaluator.checker
    K = raw.keyframe_index.size
    smooth = np.full(max(K - 1, 0), bool(enabled) and K >= 3)
    repairs = 0
    while True:
        bases, plat, span = _assemble(raw, smooth)
        if not smooth.any():
            break
        bad = checker.base_violations(bases) != 0
        sw = checker.swept_violations(bases[:-1, :, :2], bases[1:, :, :2]) != 0
        bad[1:] |= sw
        # differential drive: the spline must not make a base slide sideways (tight cusps)
        bad[1:] |= heading_errors(bases)[0].max(axis=1) > SMOOTH_HEADING_LIMIT_DEG
        if check_platform and plat is not None:
            bad |= ~evaluator.valid(bases, plat) if check_mu else checker.violations(bases, plat) != 0
        if not bad.any():
            break
        spans = np.unique(span[bad])
        # widen by one span each side: the local support of a cubic spans neighbours
        widen = np.unique(np.clip(np.concatenate([spans - 1, spans, spans + 1]), 0, K - 2))
        newly = widen[smooth[widen]]
        if newly.size == 0:
            smooth[:] = False
        else:
            smooth[newly] = False
        repairs += 1
    return SmoothPath(bases, plat, smooth, repairs)


def repair_headings(bases: np.ndarray, platform: np.ndarray | None = None, *,
                    limit_deg: float = ARC_HEADING_LIMIT_DEG):
    """Make every translating step a motion along the base's heading.

    Where a base's motion between two samples lies more than ``limit_deg`` off the line of its
    mean heading (e.g. a Reeds–Shepp cusp between two interpolated states), that base turns in
    place onto the chord's line, drives the chord, and turns in place to its next heading; the
    other bases and the platform make their step meanwhile as before.

    Returns
    -------
    bases : ndarray (T', 4, 3); platform : ndarray (T', 3) or None
    """
    err, _ = heading_errors(bases)
    bad = np.flatnonzero(err.max(axis=1) > limit_deg)
    if bad.size == 0:
        return bases, platform
    out_b, out_p = [], []
    prev = 0
    for k in bad:
        out_b.append(bases[prev:k + 1])
        if platform is not None:
            out_p.append(platform[prev:k + 1])
        a, b = bases[k], bases[k + 1]
        offend = err[k] > limit_deg
        d = b[:, :2] - a[:, :2]
        chord = np.arctan2(d[:, 1], d[:, 0])
        # the chord's line orientation closest to the current heading (forward or reverse)
        flip = np.abs(wrap_angle(chord - a[:, 2])) > np.pi / 2
        chord = np.where(flip, wrap_angle(chord + np.pi), chord)
        s1 = a.copy()
        s1[offend, 2] = chord[offend]
        s2 = b.copy()
        s2[offend, 2] = chord[offend]
        out_b.append(np.stack([s1, s2]))
        if platform is not None:
            out_p.append(np.stack([platform[k], platform[k + 1]]))
        prev = k + 1
    out_b.append(bases[prev:])
    if platform is not None:
        out_p.append(platform[prev:])
    nb = np.concatenate(out_b)
    npf = np.concatenate(out_p) if platform is not None else None
    nb, npf, _ = insert_turns(nb, npf)
    return nb, npf
