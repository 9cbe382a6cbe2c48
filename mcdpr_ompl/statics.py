"""Statics of a four-base MCDPR: cable directions, tipping caps, capacity margin, tensions.

Rasheed, Long, Marquez-Gamez, Caro, "Path Planning of a Mobile Cable-Driven Parallel Robot in a
Constrained Environment", CableCon 2019, eqs. (1)-(8); conventions of
``docs/statics.md``. numpy, plus a plain-Python single-pose path and, for batches of up to
``SMALL_BATCH`` poses, the same single-pose formula compiled by numba (:mod:`~mcdpr_ompl._kernels`:
numpy's per-call overhead, about 0.2 ms, dominates the planners' many small batches).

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

Implementation notes (batched path, :func:`_mu_flat`): the batch is processed in chunks of
``_CHUNK`` poses held transposed, as ``(4, m)`` / ``(6, m)`` contiguous float64 rows in a workspace
allocated once per call, with ``out=`` arguments and no fancy-index gathers. Three identities keep
the operation count low, all exact: (i) with ``tau = tan(yaw/2)``, ``cos = (1 - tau^2)/(1 + tau^2)``
and ``sin = 2 tau/(1 + tau^2)`` (numpy's float64 ``tan`` is vectorised, ``sin``/``cos`` are not);
(ii) ``c_j = 1 / max(1/t_max, max_o beta_oj / (m_b g d_o))``, which ignores non-positive beta
without a mask; (iii) for the pair (j, k) and another cable l, ``|u_j x u_k| (n.u_l)`` is the
triple product det(u_j, u_k, u_l), of which there are only four, and c.u_j = c.u_k = 0, so with
c = u_j x u_k, the half-widths w_l = max(c_l - t_min, 0)/2 and r = f0 - centre(A),
``s = (sum_l |det_jkl| w_l - sum_i |c_i| delta_i - |c.r|) / |c|`` and
``c.r = m_p g c_z - sum_l det_jkl (t_min + w_l)``, both sums over the two cables l not in the pair.
Rounding: the normal of a nearly parallel pair carries a relative error ~ eps / |u_j x u_k|, so
µ is reproducible to about 1e-15 N / |u_j x u_k| (pairs below ``PARALLEL_TOL`` are skipped).
"""

from __future__ import annotations

import functools
import math
import threading
from typing import NamedTuple

import numpy as np

from . import _kernels
from .errors import InputError
from .robot import Robot

__all__ = [
    "check_configurations",
    "cable_vectors",
    "tension_caps_from_tipping",
    "capacity_margin",
    "capacity_margin_dynamic",
    "capacity_margin_wrench",
    "required_force",
    "capacity_margin_one",
    "tension_distribution",
    "TensionDistribution",
]

_DEFAULT_ROBOT = Robot()
# generator pairs (j, k) and the two other cables (l, m) of each pair
_PAIRS = ((0, 1, 2, 3), (0, 2, 1, 3), (0, 3, 1, 2), (1, 2, 0, 3), (1, 3, 0, 2), (2, 3, 0, 1))
#: poses per chunk of the batched path; its workspace is 94 rows of _CHUNK floats (6 MB per thread).
#: Fewer numpy calls per pose against cache traffic: 6144-8192 measured best (tools/bench_statics.py).
_CHUNK = 8192
# the pairs grouped by their first cable j: (j, slice of the cables k > j, slice of the pair rows)
_GROUPS = ((0, slice(1, 4), slice(0, 3)), (1, slice(2, 4), slice(3, 5)), (2, slice(3, 4), slice(5, 6)))
# the four triple products det(u_a, u_b, u_c) = (u_a x u_b).u_c, as (pair row of (a, b), c)
_TRIPLE_SETS = ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3))
_TRIPLES = tuple(([p[:2] for p in _PAIRS].index((a, b)), c) for a, b, c in _TRIPLE_SETS)


def _parity(seq) -> float:
    """+1.0 for an even permutation of sorted(seq), -1.0 for an odd one."""
    seq = list(seq)
    inversions = sum(a > b for i, a in enumerate(seq) for b in seq[i + 1:])
    return -1.0 if inversions % 2 else 1.0


# pair row (j, k) with other cables (l, m): (u_j x u_k).u_l = sign_a D_a and (u_j x u_k).u_m =
# sign_b D_b, stored as (a, l, sign_a, b, m, sign_b)
_RADII = tuple((_TRIPLE_SETS.index(tuple(sorted((j, k, l)))), l, _parity((j, k, l)),
                _TRIPLE_SETS.index(tuple(sorted((j, k, m)))), m, _parity((j, k, m)))
               for j, k, l, m in _PAIRS)
_THREAD_LOCAL = threading.local()
#: batches of at most this many poses go to the compiled kernel (:func:`_mu_small`)
SMALL_BATCH = _kernels.SMALL_BATCH
_WORKSPACE_ROWS = (("bt", 12), ("pt", 3), ("ux", 4), ("uy", 4), ("uz", 4), ("a", 4), ("q", 4), ("g", 4),
                   ("tt", 4), ("w1", 4), ("w2", 4), ("cx", 6), ("cy", 6), ("cz", 6), ("nn", 6), ("s", 6),
                   ("v1", 6), ("det", 4), ("z", 1), ("z2", 1), ("z3", 1))
_WORKSPACE_SIZE = sum(rows for _, rows in _WORKSPACE_ROWS)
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
    if b.shape[:-2] == p.shape[:-1]:
        return b, p                             # nothing to broadcast (the common case, and cheap)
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


def _caps_into(yaw, ux, uy, uz, robot: Robot, out, a, q, g, w1, w2):
    """Tipping-capped upper tension bounds, elementwise (any common shape), written to ``out``.

    ``c = min(t_max, min_o m_b g d_o / beta_o)`` over the edges with beta_o > 0, computed as
    ``1 / max(1/t_max, max_o beta_o / (m_b g d_o))`` (non-positive beta cannot win the max), with
    ``beta_o / (m_b g d_o) = h (e_o x u_b) / (m_b g d_o) - u_z / (m_b g)``, u_b the horizontal cable
    direction in the base frame, from ``tau = tan(yaw/2)``. ``a, q, g, w1, w2``: scratch arrays.
    """
    inv_w = 1.0 / robot.base_weight
    h = robot.exit_height
    np.multiply(yaw, 0.5, out=out)
    np.tan(out, out=out)
    np.multiply(out, out, out=q)
    np.add(q, 1.0, out=a)                       # 1 + tau^2
    np.subtract(1.0, q, out=q)                  # 1 - tau^2
    out *= 2.0                                  # 2 tau
    np.multiply(q, ux, out=g)
    np.multiply(out, uy, out=w1)
    g += w1                                     # (1 + tau^2) u_b,x = (1 - tau^2) u_x + 2 tau u_y
    np.multiply(out, ux, out=w1)
    q *= uy
    q -= w1                                     # (1 + tau^2) u_b,y = (1 - tau^2) u_y - 2 tau u_x
    for o, (ex, ey, d) in enumerate(robot.edges):
        k = h * inv_w / d
        dst = out if o == 0 else w1
        np.multiply(q, k * ex, out=dst)
        np.multiply(g, -k * ey, out=w2)
        dst += w2
        if o:
            np.maximum(out, w1, out=out)
    out /= a
    np.multiply(uz, inv_w, out=w1)
    out -= w1
    np.maximum(out, 1.0 / robot.tension_max, out=out)
    np.divide(1.0, out, out=out)
    return out


def _caps(b: np.ndarray, ux, uy, uz, robot: Robot) -> np.ndarray:
    """Upper tension bounds c_j = min(t_max, tipping caps), shape (N, 4)."""
    out = np.empty(ux.shape)
    return _caps_into(b[..., 2], ux, uy, uz, robot, out, *(np.empty(ux.shape) for _ in range(5)))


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


def _mu_flat(b: np.ndarray, p: np.ndarray, robot: Robot, f: np.ndarray | None = None) -> np.ndarray:
    """µ of flattened poses, ``b`` (N, 4, 3) and ``p`` (N, 3) -> (N,), chunk by chunk.

    ``f`` (N, 3) [N]: the force the cables must apply, the RWS centre (None: the weight, at rest).
    """
    n = b.shape[0]
    if n <= SMALL_BATCH:
        out = _mu_small(b, p, robot, f)
        if out is not None:
            return out
    out = np.empty(n)
    with np.errstate(divide="ignore", invalid="ignore"):
        for start in range(0, n, _CHUNK):
            stop = min(n, start + _CHUNK)
            _mu_chunk(b[start:stop], p[start:stop], robot, _workspace(stop - start), out[start:stop],
                      None if f is None else f[start:stop])
    return out


@functools.lru_cache(maxsize=64)
def _robot_arrays(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The footprint edges (E, 3) and RWS half-widths (3,) of a robot as the kernel's arrays (kept per robot)."""
    return (np.ascontiguousarray(robot.edges, dtype=np.float64),
            np.ascontiguousarray(robot.rws_half_width, dtype=np.float64))


def _mu_small(b: np.ndarray, p: np.ndarray, robot: Robot, f: np.ndarray | None) -> np.ndarray | None:
    """µ of a small batch with the compiled kernel of :mod:`~mcdpr_ompl._kernels` (None: no numba).

    Same formula pose by pose; a pose whose cable pairs are all parallel comes back NaN from the
    kernel and is computed here by the numpy path."""
    kernel = _kernels.mu_small()
    if kernel is None:
        return None
    edges, rws = _robot_arrays(robot)
    if f is None:
        f = np.zeros((b.shape[0], 3))
        f[:, 2] = robot.platform_weight
    b, p, f = (np.require(a, np.float64, ("C", "W")) for a in (b, p, f))
    out = kernel(b, p, f, robot.exit_height, robot.base_weight, robot.tension_max, robot.tension_min,
                 edges, rws, _kernels.PAIRS, PARALLEL_TOL, _BETA_TOL, np.empty(b.shape[0]))
    bad = np.isnan(out)
    if bad.any():
        # every pair parallel: the numpy path's formula (never reached by the kernel)
        idx = np.flatnonzero(bad)
        with np.errstate(divide="ignore", invalid="ignore"):
            sub = np.empty(idx.size)
            _mu_chunk(b[idx], p[idx], robot, _workspace(idx.size), sub, f[idx])
        out[idx] = sub
    return out


def _workspace(m: int) -> dict:
    """This thread's contiguous scratch arrays of the batched path, (rows, m) each, m <= _CHUNK.

    One flat buffer (6 MB) is kept between calls (fresh memory costs a page fault per 4 KiB
    on first touch, as much as computing a chunk); the arrays are carved from its start.
    """
    tls = _THREAD_LOCAL
    flat = getattr(tls, "flat", None)
    if flat is None or flat.size != _WORKSPACE_SIZE * _CHUNK:
        flat = tls.flat = np.empty(_WORKSPACE_SIZE * _CHUNK)
        tls.views = {}
    ws = tls.views.get(m)
    if ws is None:
        ws, offset = {}, 0
        for key, rows in _WORKSPACE_ROWS:
            ws[key] = flat[offset:offset + rows * m].reshape(rows, m)
            offset += rows * m
        if m == _CHUNK or len(tls.views) < 8:
            tls.views[m] = ws
    return ws


def _mu_chunk(b: np.ndarray, p: np.ndarray, robot: Robot, w: dict, out: np.ndarray,
              f: np.ndarray | None = None) -> None:
    """µ of m poses into ``out`` (m,), on the transposed (rows, m) arrays of workspace ``w``.

    ``f`` (m, 3): the RWS centre per pose (None: ``(0, 0, m_p g)``)."""
    m = b.shape[0]
    bt, pt = w["bt"], w["pt"]
    np.copyto(bt, b.reshape(m, 12).T)           # rows 3j, 3j+1, 3j+2: x_j, y_j, yaw_j
    np.copyto(pt, p.T)
    ux, uy, uz, a, q = w["ux"], w["uy"], w["uz"], w["a"], w["q"]
    z, z2 = w["z"][0], w["z2"][0]
    # cables (eq. 1), (4, m)
    np.subtract(bt[0::3], pt[0], out=ux)
    np.subtract(bt[1::3], pt[1], out=uy)
    np.subtract(robot.exit_height, pt[2], out=z)
    np.multiply(ux, ux, out=a)
    np.multiply(uy, uy, out=q)
    a += q
    np.multiply(z, z, out=z2)
    a += z2
    np.sqrt(a, out=a)
    np.divide(1.0, a, out=a)
    inf = np.isinf(a)
    if inf.any():                               # zero-length cable: u = 0
        a[inf] = 0.0
    ux *= a
    uy *= a
    np.multiply(a, z, out=uz)
    # tension box [t_min, c_j] (eqs. 4-6), half-widths and middle, (4, m)
    caps = _caps_into(bt[2::3], ux, uy, uz, robot, w["tt"], a, q, w["g"], w["w1"], w["w2"])
    tmin = robot.tension_min
    if tmin != 0.0:
        caps -= tmin
    worst = caps.min(axis=0)                    # min_j (c_j - t_min), < 0: infeasible cap
    half = np.maximum(caps, 0.0, out=caps)
    half *= 0.5
    # unnormalised facet normals c = u_j x u_k, (6, m)
    cx, cy, cz, nn, s, v = w["cx"], w["cy"], w["cz"], w["nn"], w["s"], w["v1"]
    for j, ks, rows in _GROUPS:
        vr = v[rows]
        np.multiply(uy[j], uz[ks], out=cx[rows])
        np.multiply(uz[j], uy[ks], out=vr)
        cx[rows] -= vr
        np.multiply(uz[j], ux[ks], out=cy[rows])
        np.multiply(ux[j], uz[ks], out=vr)
        cy[rows] -= vr
        np.multiply(ux[j], uy[ks], out=cz[rows])
        np.multiply(uy[j], ux[ks], out=vr)
        cz[rows] -= vr
    np.multiply(cx, cx, out=nn)
    np.multiply(cy, cy, out=v)
    nn += v
    np.multiply(cz, cz, out=v)
    nn += v
    np.sqrt(nn, out=nn)
    # the four triple products D_i = det(u_a, u_b, u_c), (4, m)
    det = w["det"]
    for i, (row, l) in enumerate(_TRIPLES):
        np.multiply(cx[row], ux[l], out=det[i])
        np.multiply(cy[row], uy[l], out=z)
        det[i] += z
        np.multiply(cz[row], uz[l], out=z)
        det[i] += z
    # per pair, with r = f0 - centre(A) = (0, 0, m_p g) - sum_i u_i (t_min + half_i) and c.u_j = c.u_k = 0:
    #   s = |c.u_l| half_l + |c.u_m| half_m     (|c| times the half-extent of A along n)
    #   v = c.r = m_p g c_z - (c.u_l) (t_min + half_l) - (c.u_m) (t_min + half_m)
    if f is None:
        np.multiply(cz, robot.platform_weight, out=v)
    else:                                       # v = c.f0 with the dynamic wrench f0 = m_p (a + g z)
        np.multiply(cx, f[:, 0], out=v)
        v += cy * f[:, 1]
        v += cz * f[:, 2]
    pa, pb = z, z2
    for row, (da, la, sa, db, lb, sb) in enumerate(_RADII):
        np.multiply(det[da], half[la], out=pa)          # +-(c.u_l) half_l
        np.multiply(det[db], half[lb], out=pb)
        vr, sr = v[row], s[row]
        (np.subtract if sa > 0 else np.add)(vr, pa, out=vr)
        (np.subtract if sb > 0 else np.add)(vr, pb, out=vr)
        if tmin != 0.0:
            z3 = w["z3"][0]
            np.multiply(det[da], sa * tmin, out=z3)
            vr -= z3
            np.multiply(det[db], sb * tmin, out=z3)
            vr -= z3
        np.abs(pa, out=pa)
        np.abs(pb, out=pb)
        np.add(pa, pb, out=sr)
    # s - |c.r| - sum_i |c_i| delta_i, over |c|
    np.abs(v, out=v)
    s -= v
    dx, dy, dz = robot.rws_half_width
    np.abs(cx, out=cx)
    np.abs(cy, out=cy)
    np.abs(cz, out=cz)
    if dx == dy == dz:
        cx += cy
        cx += cz
        cx *= dx
    else:
        cx *= dx
        cy *= dy
        cx += cy
        cz *= dz
        cx += cz
    s -= cx
    s /= nn
    invalid = nn <= PARALLEL_TOL                # (near) parallel pair: no facet
    any_invalid = invalid.any()
    if any_invalid:
        s[invalid] = np.inf
    np.min(s, axis=0, out=out)
    if any_invalid:
        none = invalid.all(axis=0)
        if none.any():
            # every cable parallel: A is a segment (or a point); any normal to it gives a supporting
            # plane with zero half-extent, hence a negative value, never a spurious 0 or NaN.
            mid = half[:, none] + tmin
            f0 = (np.array([0.0, 0.0, robot.platform_weight])[:, None] if f is None else f[none].T)
            rx = f0[0] - (ux[:, none] * mid).sum(axis=0)
            ry = f0[1] - (uy[:, none] * mid).sum(axis=0)
            rz = f0[2] - (uz[:, none] * mid).sum(axis=0)
            out[none] = _mu_all_parallel(ux[0, none], uy[0, none], uz[0, none], rx, ry, rz, robot)
    np.minimum(out, worst, out=out, where=worst < 0.0)


def _mu_all_parallel(ux, uy, uz, rx, ry, rz, robot):
    # n = z x u if u is not vertical, else x axis
    nx, ny = -uy, ux
    norm = np.hypot(nx, ny)
    vert = norm < 1e-9
    nx = np.where(vert, 1.0, nx / np.where(vert, 1.0, norm))
    ny = np.where(vert, 0.0, ny / np.where(vert, 1.0, norm))
    dx, dy, dz = robot.rws_half_width
    return -(np.abs(nx) * dx + np.abs(ny) * dy) - np.abs(nx * rx + ny * ry) - 1e-12


def _per_pose(value, batch: tuple, name: str, unit: str) -> np.ndarray:
    """``value`` (..., 3) broadcast to ``batch + (3,)`` and flattened to (prod(batch), 3), finite."""
    try:
        v = np.broadcast_to(np.asarray(value, dtype=np.float64), tuple(batch) + (3,)).reshape(-1, 3)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected shape (..., 3) broadcasting to {tuple(batch) + (3,)} [{unit}]") from None
    if not np.isfinite(v).all():
        raise InputError(f"{name}: every value must be finite")
    return v


def required_force(accel, batch: tuple, robot: Robot = _DEFAULT_ROBOT) -> np.ndarray:
    """The force the cables must apply to a platform accelerating at ``accel``: m_p (a + g z).

    accel : array-like (..., 3) [m/s^2], broadcast to ``batch + (3,)``. Returns (prod(batch), 3) [N].
    """
    a = _per_pose(accel, batch, "accel", "m/s^2")
    f = a * robot.platform_mass
    f[:, 2] += robot.platform_weight
    return f


def capacity_margin_wrench(bases, platform, force, robot: Robot = _DEFAULT_ROBOT) -> np.ndarray | float:
    """µ for a Required Wrench Set centred at ``force``: ``force ± rws_half_width``, per pose.

    The closed form of :func:`capacity_margin` with any force the cables must apply in place of
    the weight (0, 0, m_p g): a platform of another mass, an accelerating one
    (:func:`capacity_margin_dynamic`), or both. The platform mass of ``robot`` is not used (the
    tipping caps do not depend on it).

    Parameters
    ----------
    bases : array-like, shape (..., 4, 3); platform : array-like, shape (..., 3) [m]
    force : array-like, shape (..., 3) [N], broadcast against the batch of ``platform``.
    robot : Robot

    Returns
    -------
    mu : ndarray, shape (...) [N] (a Python float for a single pose)
    """
    b, p, batch = _flatten(bases, platform)
    mu = _mu_flat(b, p, robot, _per_pose(force, batch, "force", "N")).reshape(batch)
    return float(mu) if batch == () else mu


def capacity_margin_dynamic(bases, platform, accel, robot: Robot = _DEFAULT_ROBOT) -> np.ndarray | float:
    """Dynamic capacity margin: µ of a platform accelerating at ``accel``.

    The cables must then apply f0 = m_p (a + g z) (the weight and the inertial force), and µ is
    the distance of the Required Wrench Set ``f0 ± rws_half_width`` to the Available Wrench Set's
    boundary, in the same closed form as :func:`capacity_margin` (which is the case a = 0; the
    tipping caps are those at rest: see ``docs/statics.md`` for the size of the base inertia).

    Parameters
    ----------
    bases : array-like, shape (..., 4, 3); platform : array-like, shape (..., 3) [m]
    accel : array-like, shape (..., 3) [m/s^2], broadcast against the batch of ``platform``.
    robot : Robot

    Returns
    -------
    mu : ndarray, shape (...) [N] (a Python float for a single pose)
    """
    batch = check_configurations(bases, platform)[1].shape[:-1]
    return capacity_margin_wrench(bases, platform, required_force(accel, batch, robot).reshape(batch + (3,)), robot)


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
    one = _one_pose(bases, platform)
    if one is not None:
        return capacity_margin_one(one[0], one[1], robot)
    b, p, batch = _flatten(bases, platform)
    if b.shape[0] == 1 and batch == ():
        return capacity_margin_one(b[0].tolist(), p[0].tolist(), robot)
    return _mu_flat(b, p, robot).reshape(batch)


def _one_pose(bases, platform):
    """Fast check of a single pose: (4 (x, y, yaw) lists, (x, y, z) list) if valid, else None.

    None sends the input to :func:`check_configurations`, which raises with the full message.
    """
    try:
        b = np.asarray(bases, dtype=np.float64)
        p = np.asarray(platform, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if b.shape != (4, 3) or p.shape != (3,):
        return None
    bl, pl = b.tolist(), p.tolist()
    for row in bl:
        for v in row:
            if not math.isfinite(v):
                return None
    for v in pl:
        if not math.isfinite(v):
            return None
    return bl, pl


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
