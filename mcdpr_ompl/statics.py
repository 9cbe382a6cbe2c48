"""Statics of a four-base MCDPR: cable directions, tipping caps, capacity margin, tensions.

Rasheed, Long, Marquez-Gamez, Caro, "Path Planning of a Mobile Cable-Driven Parallel Robot in a
Constrained Environment", CableCon 2019, eqs. (1)-(8); conventions of
``shared/reference/statics.md``. Pure numpy (plus a plain-Python single-pose path), no other
dependency.

Arrays: ``bases`` has shape ``(..., 4, 3)`` holding x [m], y [m], yaw [rad] per base;
``platform`` has shape ``(..., 3)`` holding x, y, z [m]; the leading batch axes broadcast.

Derivation used for speed (exact, not an approximation): with the contact points on the floor and
the centre of gravity on the base axis, the tipping moment about footprint edge o of base j is
``m_oj = -m_b g d_o + beta_oj t_j`` with ``d_o`` the distance from the base centre to the edge
line and ``beta_oj = -u_z d_o + h cross(e_o, u_xy)`` (``h`` the exit height, ``e_o`` the unit edge
vector, both in the base frame). Tipping therefore only caps t_j at ``m_b g d_o / beta_oj`` where
``beta_oj > 0``, and the Available Wrench Set stays the zonotope
``A = { W t : t_min <= t_j <= c_j }``, ``c_j = min(t_max, min_o m_b g d_o / beta_oj)``.
For a facet normal n (unit cross product of a generator pair) and the RWS box of centre f0 and
half-widths delta, the smallest signed distance over the box vertices to the two facets ±n is
``sum_l |n.u_l| (c_l - t_min)/2 - sum_i |n_i| delta_i - |n.(f0 - centre(A))|``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .errors import InputError
from .robot import Robot

__all__ = [
    "check_configurations",
    "cable_vectors",
    "tension_caps_from_tipping",
    "capacity_margin",
    "capacity_margin_one",
    "tension_distribution",
    "TensionDistribution",
]

_DEFAULT_ROBOT = Robot()
# generator pairs (j, k) and the two other cables (l, m) of each pair
_PAIRS = ((0, 1, 2, 3), (0, 2, 1, 3), (0, 3, 1, 2), (1, 2, 0, 3), (1, 3, 0, 2), (2, 3, 0, 1))
_PJ = np.array([p[0] for p in _PAIRS])
_PK = np.array([p[1] for p in _PAIRS])
_PL = np.array([p[2] for p in _PAIRS])
_PM = np.array([p[3] for p in _PAIRS])
#: |u_j x u_k| below this (cables closer than ~1e-9 rad to parallel) defines no facet.
PARALLEL_TOL = 1e-9
#: beta below this does not cap the tension (tipping moment independent of t_j).
_BETA_TOL = 1e-12


def check_configurations(bases, platform) -> tuple[np.ndarray, np.ndarray]:
    """Convert to float64 arrays, check shapes and finiteness, broadcast the batch axes.

    Parameters
    ----------
    bases : array-like, shape (..., 4, 3)
        x [m], y [m], yaw [rad] of each base.
    platform : array-like, shape (..., 3)
        Platform position x, y, z [m].

    Returns
    -------
    bases : ndarray, shape (*batch, 4, 3)
    platform : ndarray, shape (*batch, 3)

    Raises
    ------
    InputError
        (a ``ValueError``) on a wrong shape or a non-finite value.
    """
    try:
        b = np.asarray(bases, dtype=np.float64)
        p = np.asarray(platform, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"bases/platform must be numeric arrays: {exc}") from None
    if b.ndim < 2 or b.shape[-2:] != (4, 3):
        raise InputError(f"bases: expected shape (..., 4, 3), got {b.shape}")
    if p.ndim < 1 or p.shape[-1] != 3:
        raise InputError(f"platform: expected shape (..., 3), got {p.shape}")
    if not np.isfinite(b).all():
        raise InputError("bases: every value must be finite (got NaN or inf)")
    if not np.isfinite(p).all():
        raise InputError("platform: every value must be finite (got NaN or inf)")
    try:
        batch = np.broadcast_shapes(b.shape[:-2], p.shape[:-1])
    except ValueError:
        raise InputError(f"bases {b.shape} and platform {p.shape}: batch axes do not broadcast") from None
    return np.broadcast_to(b, batch + (4, 3)), np.broadcast_to(p, batch + (3,))


def _cables(b: np.ndarray, p: np.ndarray, h: float):
    """Cable components on flattened input: ux, uy, uz, length, each (N, 4)."""
    dx = b[..., 0] - p[:, None, 0]
    dy = b[..., 1] - p[:, None, 1]
    dz = np.broadcast_to(h - p[:, None, 2], dx.shape)
    length = np.sqrt(dx * dx + dy * dy + dz * dz)
    safe = np.where(length > 0.0, length, 1.0)
    return dx / safe, dy / safe, dz / safe, length


def _caps(b: np.ndarray, ux, uy, uz, robot: Robot) -> np.ndarray:
    """Upper tension bounds c_j = min(t_max, tipping caps), shape (N, 4)."""
    c = np.cos(b[..., 2])
    s = np.sin(b[..., 2])
    ubx = c * ux + s * uy           # u_xy in the base frame
    uby = c * uy - s * ux
    h = robot.exit_height
    w = robot.base_weight
    caps = np.full(ux.shape, robot.tension_max)
    for ex, ey, d in robot.edges:
        beta = h * (ex * uby - ey * ubx) - d * uz
        cap = np.where(beta > _BETA_TOL, (w * d) / np.where(beta > _BETA_TOL, beta, 1.0), np.inf)
        np.minimum(caps, cap, out=caps)
    return caps


def _flatten(bases, platform):
    b, p = check_configurations(bases, platform)
    batch = p.shape[:-1]
    return b.reshape(-1, 4, 3), p.reshape(-1, 3), batch


def cable_vectors(bases, platform, robot: Robot = _DEFAULT_ROBOT) -> tuple[np.ndarray, np.ndarray]:
    """Cable unit vectors u_j = (a_j - p)/||a_j - p|| (eq. 1) and lengths ||a_j - p||.

    Returns
    -------
    u : ndarray, shape (..., 4, 3)
        Unit vector from the platform P to exit point A_j = (x_j, y_j, exit_height).
        A zero-length cable (platform on the exit point) gives u_j = 0.
    lengths : ndarray, shape (..., 4) [m]
    """
    b, p, batch = _flatten(bases, platform)
    ux, uy, uz, length = _cables(b, p, robot.exit_height)
    return np.stack([ux, uy, uz], axis=-1).reshape(batch + (4, 3)), length.reshape(batch + (4,))


def tension_caps_from_tipping(bases, platform, robot: Robot = _DEFAULT_ROBOT) -> np.ndarray:
    """Upper tension bound of each cable, c_j = min(t_max, min_o m_b g d_o / beta_oj) (eqs. 5-6).

    The set is { t_j : m_oj(t_j) <= 0 for every footprint edge o, t_j <= t_max }; edges whose
    moment does not grow with t_j (beta_oj <= 0) do not cap it. A cap below ``tension_min``
    means the pose is infeasible.

    Returns
    -------
    caps : ndarray, shape (..., 4) [N]
    """
    b, p, batch = _flatten(bases, platform)
    ux, uy, uz, _ = _cables(b, p, robot.exit_height)
    return _caps(b, ux, uy, uz, robot).reshape(batch + (4,))


def _mu_flat(b: np.ndarray, p: np.ndarray, robot: Robot) -> np.ndarray:
    ux, uy, uz, _ = _cables(b, p, robot.exit_height)
    caps = _caps(b, ux, uy, uz, robot)
    tmin = robot.tension_min
    span = caps - tmin                                   # (N, 4), < 0: infeasible cap
    worst_span = span.min(axis=1)
    half = 0.5 * np.maximum(span, 0.0)
    mid = tmin + half
    # r = f0 - centre of A
    rx = -(ux * mid).sum(axis=1)
    ry = -(uy * mid).sum(axis=1)
    rz = robot.platform_weight - (uz * mid).sum(axis=1)
    dx, dy, dz = robot.rws_half_width

    xj, yj, zj = ux[:, _PJ], uy[:, _PJ], uz[:, _PJ]
    xk, yk, zk = ux[:, _PK], uy[:, _PK], uz[:, _PK]
    nx = yj * zk - zj * yk
    ny = zj * xk - xj * zk
    nz = xj * yk - yj * xk
    norm = np.sqrt(nx * nx + ny * ny + nz * nz)
    valid = norm > PARALLEL_TOL
    inv = np.where(valid, 1.0 / np.where(valid, norm, 1.0), 0.0)
    nx *= inv
    ny *= inv
    nz *= inv
    rad = (np.abs(nx * ux[:, _PL] + ny * uy[:, _PL] + nz * uz[:, _PL]) * half[:, _PL]
           + np.abs(nx * ux[:, _PM] + ny * uy[:, _PM] + nz * uz[:, _PM]) * half[:, _PM])
    s = rad - (np.abs(nx) * dx + np.abs(ny) * dy + np.abs(nz) * dz) - np.abs(nx * rx[:, None] + ny * ry[:, None] + nz * rz[:, None])
    s = np.where(valid, s, np.inf)
    mu = s.min(axis=1)

    none = ~valid.any(axis=1)
    if none.any():
        # every cable parallel: A is a segment (or a point); any normal to it gives a supporting
        # plane with rad = 0, hence a negative value, never a spurious 0 or NaN.
        mu[none] = _mu_all_parallel(ux[none, 0], uy[none, 0], uz[none, 0], rx[none], ry[none], rz[none], robot)
    infeasible = worst_span < 0.0
    if infeasible.any():
        mu[infeasible] = np.minimum(mu[infeasible], worst_span[infeasible])
    return mu


def _mu_all_parallel(ux, uy, uz, rx, ry, rz, robot):
    # n = z x u if u is not vertical, else x axis
    nx, ny, nz = -uy, ux, np.zeros_like(ux)
    norm = np.hypot(nx, ny)
    vert = norm < 1e-9
    nx = np.where(vert, 1.0, nx / np.where(vert, 1.0, norm))
    ny = np.where(vert, 0.0, ny / np.where(vert, 1.0, norm))
    dx, dy, dz = robot.rws_half_width
    return -(np.abs(nx) * dx + np.abs(ny) * dy) - np.abs(nx * rx + ny * ry) - 1e-12


def capacity_margin(bases, platform, robot: Robot = _DEFAULT_ROBOT) -> np.ndarray | float:
    """Capacity margin µ of the platform (eq. 8), vectorised over the batch axes.

    µ = min over the RWS vertices d and the AWS facets l of the signed distance s_{d,l}, with
    A = { W t : t_min <= t_j <= c_j } (eq. 7, c_j the tipping-capped bounds) and the RWS the box
    ``(0, 0, m_p g) ± rws_half_width`` (the wrench the cables must apply). µ > 0 iff every RWS
    vertex lies strictly inside A. A negative value is a sign and a penalty, not an exact
    distance; a pose whose tipping cap falls below ``tension_min`` gets µ <= c_j - t_min < 0.

    Parameters
    ----------
    bases : array-like, shape (..., 4, 3)
        x [m], y [m], yaw [rad] of each base.
    platform : array-like, shape (..., 3)
        Platform position [m].
    robot : Robot

    Returns
    -------
    mu : ndarray, shape (...) [N] (a Python float for a single pose)

    Raises
    ------
    InputError
        (a ``ValueError``) on a wrong shape or a non-finite input; never returns NaN.
    """
    b, p, batch = _flatten(bases, platform)
    if b.shape[0] == 1 and batch == ():
        return capacity_margin_one(b[0].tolist(), p[0].tolist(), robot)
    return _mu_flat(b, p, robot).reshape(batch)


def capacity_margin_one(bases, platform, robot: Robot = _DEFAULT_ROBOT) -> float:
    """µ of one pose, in plain Python floats: the fast path for planner callbacks.

    Same definition as :func:`capacity_margin`; no input checking (``bases`` is 4 triples
    (x, y, yaw), ``platform`` one triple, all finite floats).
    """
    px, py, pz = platform
    h = robot.exit_height
    dz = h - pz
    w = robot.base_weight
    tmax = robot.tension_max
    tmin = robot.tension_min
    edges = robot.edges
    us = []
    halves = []
    worst = math.inf
    cx = cy = cz = 0.0
    for x, y, yaw in bases:
        dx = x - px
        dy = y - py
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        if length > 0.0:
            ux, uy, uz = dx / length, dy / length, dz / length
        else:
            ux = uy = uz = 0.0
        c = math.cos(yaw)
        s = math.sin(yaw)
        ubx = c * ux + s * uy
        uby = c * uy - s * ux
        cap = tmax
        for ex, ey, d in edges:
            beta = h * (ex * uby - ey * ubx) - d * uz
            if beta > _BETA_TOL:
                v = w * d / beta
                if v < cap:
                    cap = v
        span = cap - tmin
        if span < worst:
            worst = span
        half = 0.5 * span if span > 0.0 else 0.0
        mid = tmin + half
        cx += ux * mid
        cy += uy * mid
        cz += uz * mid
        us.append((ux, uy, uz))
        halves.append(half)
    rx, ry, rz = -cx, -cy, robot.platform_weight - cz
    ddx, ddy, ddz = robot.rws_half_width
    mu = math.inf
    for j, k, l, m in _PAIRS:
        xj, yj, zj = us[j]
        xk, yk, zk = us[k]
        nx = yj * zk - zj * yk
        ny = zj * xk - xj * zk
        nz = xj * yk - yj * xk
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        if norm <= PARALLEL_TOL:
            continue
        nx /= norm
        ny /= norm
        nz /= norm
        xl, yl, zl = us[l]
        xm, ym, zm = us[m]
        v = (abs(nx * xl + ny * yl + nz * zl) * halves[l] + abs(nx * xm + ny * ym + nz * zm) * halves[m]
             - abs(nx) * ddx - abs(ny) * ddy - abs(nz) * ddz - abs(nx * rx + ny * ry + nz * rz))
        if v < mu:
            mu = v
    if mu == math.inf:
        ux, uy, uz = us[0]
        a = np.array([ux]), np.array([uy]), np.array([uz])
        mu = float(_mu_all_parallel(*a, np.array([rx]), np.array([ry]), np.array([rz]), robot)[0])
    if worst < 0.0 and worst < mu:
        mu = worst
    return mu


class TensionDistribution(NamedTuple):
    """Result of :func:`tension_distribution`.

    tensions : ndarray, shape (..., 4) [N] — balance the wrench exactly (W t = f) whenever W has
        rank 3; the ones closest to the middle of the bounds box.
    feasible : ndarray of bool, shape (...) — tensions lie within [t_min, c_j].
    margin : ndarray, shape (...) [N] — min_j min(t_j - t_min, c_j - t_j); < 0 when infeasible.
    caps : ndarray, shape (..., 4) [N] — the tipping-capped upper bounds c_j.
    """

    tensions: np.ndarray
    feasible: np.ndarray
    margin: np.ndarray
    caps: np.ndarray


def tension_distribution(bases, platform, robot: Robot = _DEFAULT_ROBOT, wrench=None) -> TensionDistribution:
    """Cable tensions t balancing a wrench within the tipping-capped bounds.

    Solves { t : W t = f, t_min <= t_j <= c_j } and returns, of that set, the point closest (in
    the Euclidean norm) to the middle of the box, ``(t_min + c_j)/2``: the minimum-change
    solution ``t* = t_mid + W^T (W W^T)^-1 (f - W t_mid)`` moved along the null space of W into
    the box when it can be. When the set is empty, ``feasible`` is False and ``tensions`` is the
    solution that balances f with the smallest bound violation along the null direction.

    Parameters
    ----------
    wrench : array-like, shape (..., 3), optional
        Wrench the cables must apply [N]; default the weight compensation (0, 0, m_p g).

    Returns
    -------
    TensionDistribution
    """
    b, p, batch = _flatten(bases, platform)
    ux, uy, uz, _ = _cables(b, p, robot.exit_height)
    caps = _caps(b, ux, uy, uz, robot)
    n = b.shape[0]
    if wrench is None:
        f = np.zeros((n, 3))
        f[:, 2] = robot.platform_weight
    else:
        try:
            f = np.broadcast_to(np.asarray(wrench, dtype=np.float64), batch + (3,)).reshape(-1, 3)
        except ValueError:
            raise InputError(f"wrench: expected shape (..., 3) broadcasting to {batch + (3,)}") from None
        if not np.isfinite(f).all():
            raise InputError("wrench: every value must be finite")
    W = np.stack([ux, uy, uz], axis=1)                       # (N, 3, 4)
    tmin = robot.tension_min
    lo = np.full((n, 4), tmin)
    hi = caps
    mid = 0.5 * (lo + np.maximum(hi, lo))
    WWt = W @ np.swapaxes(W, 1, 2)                           # (N, 3, 3)
    resid = f - np.einsum("nij,nj->ni", W, mid)
    # rank test on the Gram matrix: a (near) singular W cannot balance a general wrench
    det = np.linalg.det(WWt)
    rank3 = det > 1e-12
    safe = np.where(rank3[:, None, None], WWt, np.eye(3))
    corr = np.einsum("nji,nj->ni", W, np.linalg.solve(safe, resid[..., None])[..., 0])
    t = mid + corr
    # null vector of W (generalised cross product of its columns)
    cols = [np.stack([ux[:, j], uy[:, j], uz[:, j]], axis=1) for j in range(4)]

    def det3(a, b_, c):
        return np.einsum("ni,ni->n", a, np.cross(b_, c))

    null = np.stack([det3(cols[1], cols[2], cols[3]), -det3(cols[0], cols[2], cols[3]),
                     det3(cols[0], cols[1], cols[3]), -det3(cols[0], cols[1], cols[2])], axis=1)
    # feasible interval of lambda for t + lambda * null in [lo, hi]
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (lo - t) / null
        c = (hi - t) / null
    pos = null > 1e-12
    neg = null < -1e-12
    zero = ~(pos | neg)
    lam_lo = np.max(np.where(pos, a, np.where(neg, c, -np.inf)), axis=1)
    lam_hi = np.min(np.where(pos, c, np.where(neg, a, np.inf)), axis=1)
    # cables with no null component must already be inside their bounds
    fixed_ok = np.all(~zero | ((t >= lo - 1e-9) & (t <= hi + 1e-9)), axis=1)
    interval = lam_lo <= lam_hi
    lam = np.where(interval, np.clip(0.0, lam_lo, lam_hi), 0.0)
    # infeasible with a usable null direction: minimise the worst violation along it
    need = ~interval & ~zero.all(axis=1)
    if need.any():
        lam[need] = _least_violation(t[need], null[need], lo[need], hi[need])
    t = t + lam[:, None] * null
    margin = np.minimum(t - lo, hi - t).min(axis=1)
    feasible = rank3 & fixed_ok & (margin >= -1e-9)
    return TensionDistribution(t.reshape(batch + (4,)), feasible.reshape(batch), margin.reshape(batch),
                               caps.reshape(batch + (4,)))


def _least_violation(t, null, lo, hi):
    """lambda minimising the worst bound violation max_j max(lo_j - t_j - lambda n_j, t_j + lambda n_j - hi_j).

    The objective is convex and piecewise linear in lambda; its minimum lies where two of its
    eight affine pieces cross, so every pairwise crossing is a candidate. Shapes (M, 4) -> (M,).
    """
    a = np.concatenate([lo - t, t - hi], axis=1)             # pieces a_k + b_k * lambda
    b = np.concatenate([-null, null], axis=1)
    i, j = np.triu_indices(8, 1)
    db = b[:, i] - b[:, j]
    with np.errstate(divide="ignore", invalid="ignore"):
        cand = np.where(np.abs(db) > 1e-12, (a[:, j] - a[:, i]) / db, 0.0)
    cand = np.concatenate([cand, np.zeros((t.shape[0], 1))], axis=1)   # (M, C)
    viol = (a[:, None, :] + b[:, None, :] * cand[:, :, None]).max(axis=2)
    return np.take_along_axis(cand, viol.argmin(axis=1)[:, None], axis=1)[:, 0]
