"""Collision geometry of a four-base MCDPR among vertical cylinders: one answer to "is it free?".

The scene is a floor rectangle ``bounds = (xmin, ymin, xmax, ymax)`` and M obstacles, each a
solid vertical cylinder standing on the floor, ``O_m = { q : |q_xy - c_m| < R_m, 0 <= q_z <= h_m }``.
The robot (:class:`~mcdpr_ompl.robot.Robot`) contributes the base footprint radius ``r``
(``base_radius``) and the cable exit height ``H`` (``exit_height``). A configuration is
``bases`` ``(..., 4, 3)`` = x [m], y [m], yaw [rad] and ``platform`` ``(..., 3)`` = x, y, z [m];
the yaw never matters here (the footprint is a disk).

Rules (bit flags of :class:`Rule`; a mask of 0 means free):

BASE_FLOOR
    a footprint disk leaves the floor: the centre is outside ``[xmin + r, xmax - r] x [ymin + r, ymax - r]``
    (boundary inside).
BASE_OBSTACLE
    a base centre is closer than ``R_m + r + base_margin`` to an obstacle centre (touching is free).
BASE_BASE
    two base centres are closer than ``2 r + base_margin`` (touching is free).
CABLE_OBSTACLE
    the segment from ``A_j = (x_j, y_j, H)`` to the platform meets an obstacle volume ``O_m``, grown
    by ``cable_margin`` (radius ``R_m + cable_margin``, height ``h_m + cable_margin``: a cylinder that
    contains every point within ``cable_margin`` of ``O_m``, so a free cable keeps at least that gap).
PLATFORM_OBSTACLE
    the platform lies in an obstacle volume ``O_m``.
PLATFORM_BOUNDS
    the platform is outside the floor rectangle (boundary inside) or ``z <= 0`` or ``z >= H``.

``base_margin`` applies to obstacles and to base pairs, not to the floor edge; ``cable_margin`` to
cables only (the platform itself may come closer, e.g. above a table it picks from). The three base
rules accept a contact tolerance of :data:`CONTACT_TOL` = 1e-9 m in favour of "free".

Every test is an exact analytic one, no polygonal approximation of a circle and no sampling:

* a point versus a disk is a squared-distance comparison;
* a straight base motion ``b(s) = b0 + s (b1 - b0)``, ``s in [0, 1]``, versus an inflated disk is the
  segment-to-point distance (minimum of a quadratic in ``s``, clamped); versus the floor it is the
  two end points (the inset rectangle is convex);
* two bases moving simultaneously have relative position ``d(s) = d0 + s (d1 - d0)``; its minimum
  norm over ``s in [0, 1]`` is the same clamped quadratic;
* a cable ``Q(t) = A + t (P - A)`` meets cylinder m iff the ``t`` interval where
  ``0 <= z(t) <= h_m`` (``z`` is linear in ``t``) is non-empty and the planar distance
  ``|Q_xy(t) - c_m|``, a convex quadratic in ``t``, has its minimum over that interval below ``R_m``.

Work is vectorised over (batch, 4 bases or cables, M obstacles) with numpy, in chunks of about
32 768 pair elements so that the work arrays stay in cache. The floor is tested with numpy
comparisons; a :class:`shapely.STRtree` of the obstacles' bounding boxes inflated by
``R_m + r + base_margin`` prunes the candidate (item, obstacle) pairs from
:data:`STRTREE_MIN_OBSTACLES` = 64 obstacles on (``prune="auto"``). The pruning is conservative (a
box contains its disk), so its answers are identical to the dense ones (tested). The measurements
behind these choices are in ``docs/benchmarks.md``.

Empty obstacle lists work (only the floor, base-base and platform-bounds rules can fail); empty
batches give empty results.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import shapely

from . import _kernels
from ._kernels import SMALL_BATCH
from .errors import InputError
from .robot import Robot
from .statics import check_configurations

__all__ = ["Rule", "describe", "CollisionChecker", "STRTREE_MIN_OBSTACLES", "CONTACT_TOL"]

_DEFAULT_ROBOT = Robot()

#: Obstacle count from which ``prune="auto"`` uses the STRtree (measured break-even near 50 with
#: ``tools/bench_geometry.py``; below it the dense numpy kernel is faster).
STRTREE_MIN_OBSTACLES = 64

#: Contact tolerance of the base rules [m]: a footprint within this distance of touching an
#: inflated obstacle, another footprint or the floor edge counts as touching, hence free (the
#: same tolerance as the scene's start-placement check), so boundary placements computed in
#: floating point are not rejected by rounding. Cables and the platform use no tolerance.
CONTACT_TOL = 1e-9

#: Elements of the (chunk, 4, M) work arrays per chunk: keeps them in the L2 cache.
_CHUNK_ELEMENTS = 32768

# pairs of bases (i < j)
_PAIRS = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
_PI = np.array([p[0] for p in _PAIRS])
_PJ = np.array([p[1] for p in _PAIRS])


class Rule(enum.IntFlag):
    """Collision rules, one bit each; a violation mask is their bitwise OR (0 = free)."""

    BASE_FLOOR = 1
    BASE_OBSTACLE = 2
    BASE_BASE = 4
    CABLE_OBSTACLE = 8
    PLATFORM_OBSTACLE = 16
    PLATFORM_BOUNDS = 32


_RULE_NAMES = {
    Rule.BASE_FLOOR: "base outside floor",
    Rule.BASE_OBSTACLE: "base vs obstacle",
    Rule.BASE_BASE: "base vs base",
    Rule.CABLE_OBSTACLE: "cable vs obstacle",
    Rule.PLATFORM_OBSTACLE: "platform vs obstacle",
    Rule.PLATFORM_BOUNDS: "platform out of bounds",
}
_ALL_RULES = int(sum(_RULE_NAMES))


def describe(mask: int) -> list[str]:
    """Human-readable names of the rules set in ``mask``, in bit order.

    Parameters
    ----------
    mask : int
        A violation mask (an element of :meth:`CollisionChecker.violations`), 0 <= mask < 64.

    Returns
    -------
    names : list of str
        E.g. ``describe(Rule.BASE_OBSTACLE | Rule.CABLE_OBSTACLE)`` ->
        ``["base vs obstacle", "cable vs obstacle"]``; ``[]`` for 0.

    Raises
    ------
    InputError
        If ``mask`` is not an integer in [0, 63].
    """
    if isinstance(mask, (bool, np.bool_)) or not isinstance(mask, (int, np.integer)):
        raise InputError(f"mask: expected an integer, got {mask!r}")
    m = int(mask)
    if m < 0 or m & ~_ALL_RULES:
        raise InputError(f"mask: expected an integer in [0, {_ALL_RULES}], got {m}")
    return [name for rule, name in _RULE_NAMES.items() if m & rule]


# ----------------------------------------------------------------------------- input helpers
def _as_float(value: Any, name: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: must be a numeric array: {exc}") from None
    return a


def _finite(a: np.ndarray, name: str) -> None:
    if not np.isfinite(a).all():
        raise InputError(f"{name}: every value must be finite (got NaN or inf)")


def _check_xy(value: Any, name: str) -> np.ndarray:
    a = _as_float(value, name)
    if a.ndim < 1 or a.shape[-1] != 2:
        raise InputError(f"{name}: expected shape (..., 2), got {a.shape}")
    _finite(a, name)
    return a


def _check_bases(value: Any, name: str) -> np.ndarray:
    """(..., 4, 2 or 3) -> (..., 4, 2) float64 view of x, y."""
    a = _as_float(value, name)
    if a.ndim < 2 or a.shape[-2] != 4 or a.shape[-1] not in (2, 3):
        raise InputError(f"{name}: expected shape (..., 4, 3) or (..., 4, 2), got {a.shape}")
    _finite(a, name)
    return a[..., :2]


def _check_platform(value: Any, name: str = "platform") -> np.ndarray:
    a = _as_float(value, name)
    if a.ndim < 1 or a.shape[-1] != 3:
        raise InputError(f"{name}: expected shape (..., 3), got {a.shape}")
    _finite(a, name)
    return a


def _broadcast_pair(a: np.ndarray, b: np.ndarray, tail_a: int, tail_b: int, names: str):
    try:
        batch = np.broadcast_shapes(a.shape[: a.ndim - tail_a], b.shape[: b.ndim - tail_b])
    except ValueError:
        raise InputError(f"{names}: batch axes {a.shape} and {b.shape} do not broadcast") from None
    return (np.broadcast_to(a, batch + a.shape[a.ndim - tail_a:]),
            np.broadcast_to(b, batch + b.shape[b.ndim - tail_b:]), batch)


# ----------------------------------------------------------------------------- exact kernels
def _segment_point_min_d2(ax, ay, dx, dy, dd=None):
    """min over s in [0, 1] of |(ax, ay) + s (dx, dy)|^2, elementwise (broadcasting).

    ``(ax, ay)`` is the segment start relative to the point, ``(dx, dy)`` the segment vector,
    ``dd = dx^2 + dy^2`` (optional, precomputed).
    """
    if dd is None:
        dd = dx * dx + dy * dy
    ad = ax * dx + ay * dy
    pos = dd > 0.0
    s = np.where(pos, -ad / np.where(pos, dd, 1.0), 0.0)
    np.clip(s, 0.0, 1.0, out=s)
    qx = ax + s * dx
    qy = ay + s * dy
    return qx * qx + qy * qy


def _cable_t_interval(pz, hgt, H: float):
    """Cable parameters t in [0, 1] with ``0 <= z(t) <= hgt``, ``z(t) = H + t (pz - H)``.

    ``pz`` (platform height) and ``hgt`` (obstacle height) broadcast; returns ``(lo, hi)``, the
    interval being empty where ``lo > hi``.
    """
    dz = pz - H
    neg = dz < 0.0
    pos = dz > 0.0
    slope = neg | pos
    inv = np.where(slope, 1.0 / np.where(slope, dz, 1.0), 0.0)
    t_h = (hgt - H) * inv                                # where z = hgt
    t_0 = (-H) * inv                                     # where z = 0
    lo = np.where(neg, t_h, t_0)
    hi = np.where(neg, t_0, t_h)
    if not np.all(slope):                                # horizontal cable, z = H throughout
        flat = ~slope
        inside = H <= hgt
        lo = np.where(flat, np.where(inside, 0.0, 1.0), lo)
        hi = np.where(flat, np.where(inside, 1.0, 0.0), hi)
    return np.maximum(lo, 0.0), np.minimum(hi, 1.0)


def _cable_min_d2(ax, ay, a2, ddx, ddy, lo, hi):
    """min over t in [lo, hi] of |(ax, ay) + t (ddx, ddy)|^2 (broadcasting; needs lo <= hi).

    ``a2 = ax^2 + ay^2``. The quadratic is convex in t, so the minimiser is the unconstrained
    one, -a.d / |d|^2 (0 for d = 0), clamped to the interval.
    """
    dd = ddx * ddx + ddy * ddy
    posd = dd > 0.0
    ninv = np.where(posd, -1.0 / np.where(posd, dd, 1.0), 0.0)
    ad = ax * ddx
    ad += ay * ddy
    t = ad * ninv
    np.maximum(t, lo, out=t)
    np.minimum(t, hi, out=t)
    # |a + t d|^2 = |a|^2 + t (2 a.d + t |d|^2)
    q = t * dd
    q += ad
    q += ad
    q *= t
    q += a2
    return q


class CollisionChecker:
    """All collision rules of the module docstring, batched, with a bit mask of failed rules.

    Parameters
    ----------
    bounds : sequence of 4 float
        Floor rectangle ``(xmin, ymin, xmax, ymax)`` [m], ``xmin < xmax``, ``ymin < ymax``.
    centers : array-like, shape (M, 2)
        Obstacle centres [m]; ``[]`` (or shape (0, 2)) for no obstacle.
    radii : array-like, shape (M,)
        Obstacle radii R [m], > 0.
    heights : array-like, shape (M,)
        Obstacle heights h [m], > 0 (cylinders stand on the floor, z in [0, h]).
    robot : Robot
        Supplies ``base_radius`` r and ``exit_height`` H.
    base_margin : float, keyword-only
        Extra clearance [m] >= 0 added to the obstacle inflation (R + r + base_margin) and to the
        base-base distance (2 r + base_margin). Not applied to the floor edge.
    cable_margin : float, keyword-only
        Clearance [m] >= 0 every cable keeps from every obstacle (the cylinders grown by it).
    names : sequence of M str, optional
        Obstacle labels for :meth:`explain` (default ``"obstacle-<index>"``).
    prune : {"auto", "dense", "strtree"}, keyword-only
        How obstacle candidates are selected: ``"dense"`` tests every (item, obstacle) pair in
        numpy, ``"strtree"`` first queries a shapely STRtree of inflated obstacle boxes,
        ``"auto"`` uses the tree from :data:`STRTREE_MIN_OBSTACLES` obstacles on. All three give
        identical answers.

    Raises
    ------
    InputError
        On a bad bound, shape, non-finite or non-positive value, or a wrong ``names`` length.
    """

    def __init__(self, bounds, centers, radii, heights, robot: Robot = _DEFAULT_ROBOT, *,
                 base_margin: float = 0.0, cable_margin: float = 0.0, names: Sequence[str] | None = None,
                 prune: str = "auto"):
        if not isinstance(robot, Robot):
            raise InputError(f"robot: expected a mcdpr_ompl.robot.Robot, got {type(robot).__name__}")
        b = _as_float(bounds, "bounds")
        if b.shape != (4,):
            raise InputError(f"bounds: expected 4 numbers (xmin, ymin, xmax, ymax), got shape {b.shape}")
        _finite(b, "bounds")
        if not (b[0] < b[2] and b[1] < b[3]):
            raise InputError(f"bounds: need xmin < xmax and ymin < ymax, got {b.tolist()}")
        c = _as_float(centers, "centers")
        if c.size == 0:
            c = c.reshape(0, 2)
        if c.ndim != 2 or c.shape[1] != 2:
            raise InputError(f"centers: expected shape (M, 2), got {c.shape}")
        m = c.shape[0]
        rad = _as_float(radii, "radii").reshape(-1) if np.size(radii) else np.zeros(0)
        hgt = _as_float(heights, "heights").reshape(-1) if np.size(heights) else np.zeros(0)
        if np.ndim(radii) > 1 or rad.shape != (m,):
            raise InputError(f"radii: expected shape ({m},) to match centers, got {np.shape(radii)}")
        if np.ndim(heights) > 1 or hgt.shape != (m,):
            raise InputError(f"heights: expected shape ({m},) to match centers, got {np.shape(heights)}")
        for arr, name in ((c, "centers"), (rad, "radii"), (hgt, "heights")):
            _finite(arr, name)
        if (rad <= 0.0).any():
            raise InputError(f"radii: every radius must be > 0, got {rad.tolist()}")
        if (hgt <= 0.0).any():
            raise InputError(f"heights: every height must be > 0, got {hgt.tolist()}")
        for label, value in (("base_margin", base_margin), ("cable_margin", cable_margin)):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise InputError(f"{label}: expected a number, got {value!r}")
            if not math.isfinite(value) or value < 0.0:
                raise InputError(f"{label}: must be finite and >= 0, got {value!r}")
        if names is None:
            names = tuple(f"obstacle-{i}" for i in range(m))
        else:
            names = tuple(str(n) for n in names)
            if len(names) != m:
                raise InputError(f"names: expected {m} names to match centers, got {len(names)}")
        if prune not in ("auto", "dense", "strtree"):
            raise InputError(f"prune: expected 'auto', 'dense' or 'strtree', got {prune!r}")

        self.robot = robot
        self.bounds = tuple(float(v) for v in b)
        self.base_margin = float(base_margin)
        self.cable_margin = float(cable_margin)
        self.names = names
        r = robot.base_radius
        self._r = r
        self._h_exit = robot.exit_height
        self._cx = c[:, 0].copy()
        self._cy = c[:, 1].copy()
        self._rad = rad.copy()
        self._hgt = hgt.copy()
        self._rad2 = rad * rad
        # the cylinders the cables must miss: grown by cable_margin
        self._crad2 = (rad + self.cable_margin) ** 2
        self._chgt = hgt + self.cable_margin
        self._infl = rad + r + self.base_margin          # base-centre exclusion radius per obstacle
        self._infl2 = np.maximum(self._infl - CONTACT_TOL, 0.0) ** 2     # touching within CONTACT_TOL is free
        self._pair_dist = 2.0 * r + self.base_margin
        self._pair2 = max(self._pair_dist - CONTACT_TOL, 0.0) ** 2
        self._inset_exact = (b[0] + r, b[1] + r, b[2] - r, b[3] - r)
        self._inset = (b[0] + r - CONTACT_TOL, b[1] + r - CONTACT_TOL, b[2] - r + CONTACT_TOL, b[3] - r + CONTACT_TOL)
        for arr in (self._cx, self._cy, self._rad, self._hgt, self._rad2, self._crad2, self._chgt, self._infl,
                    self._infl2):
            arr.setflags(write=False)
        # the same arrays, writable and contiguous, for the compiled loop of small batches
        self._kc = tuple(np.array(a, dtype=np.float64) for a in (self._cx, self._cy, self._infl2, self._chgt,
                                                                 self._crad2))
        self._kmask = (np.array([*self._inset, self._pair2, *b, self._h_exit], dtype=np.float64),
                       np.array(self._rad2, dtype=np.float64), np.array(self._hgt, dtype=np.float64),
                       np.array([Rule.BASE_FLOOR, Rule.BASE_BASE, Rule.PLATFORM_BOUNDS, Rule.PLATFORM_OBSTACLE],
                                dtype=np.int64))
        self._use_tree = m > 0 and (prune == "strtree" or (prune == "auto" and m >= STRTREE_MIN_OBSTACLES))
        self.prune = prune
        self._tree = None
        if self._use_tree:
            box = np.maximum(self._infl, rad + self.cable_margin)     # holds the base and the cable tests
            boxes = shapely.box(self._cx - box, self._cy - box, self._cx + box, self._cy + box)
            self._tree = shapely.STRtree(boxes)

    @classmethod
    def from_scene(cls, scene, *, base_margin: float = 0.0, cable_margin: float = 0.0,
                   prune: str = "auto") -> "CollisionChecker":
        """Checker of a :class:`~mcdpr_ompl.scene.Scene` (its bounds, robot and obstacles)."""
        obs = tuple(scene.obstacles)
        return cls(scene.bounds,
                   [tuple(o.center) for o in obs],
                   [o.radius for o in obs],
                   [o.height for o in obs],
                   scene.robot, base_margin=base_margin, cable_margin=cable_margin, names=[o.name for o in obs],
                   prune=prune)

    @property
    def n_obstacles(self) -> int:
        """Number M of obstacles."""
        return self._cx.shape[0]

    def __repr__(self) -> str:
        return (f"CollisionChecker(bounds={self.bounds}, obstacles={self.n_obstacles}, "
                f"base_radius={self._r}, exit_height={self._h_exit}, base_margin={self.base_margin}, "
                f"cable_margin={self.cable_margin})")

    # ------------------------------------------------------------------ flat kernels
    def _floor_ok(self, x, y):
        x0, y0, x1, y1 = self._inset
        return (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)

    def _obstacle_ok(self, x, y):
        """x, y of shape S -> bool S: clear of every inflated obstacle."""
        shape = np.shape(x)
        if self.n_obstacles == 0:
            return np.ones(shape, dtype=bool)
        x = np.ravel(x)
        y = np.ravel(y)
        if self._use_tree:
            out = np.ones(x.shape, dtype=bool)
            if x.shape[0]:
                pt, obs = self._tree.query(shapely.points(x, y))
                dx = x[pt] - self._cx[obs]
                dy = y[pt] - self._cy[obs]
                out[pt[dx * dx + dy * dy < self._infl2[obs]]] = False
            return out.reshape(shape)
        out = np.empty(x.shape, dtype=bool)
        step = max(1, _CHUNK_ELEMENTS // self.n_obstacles)
        for i in range(0, x.shape[0], step):
            dx = x[i:i + step, None] - self._cx
            dy = y[i:i + step, None] - self._cy
            dx *= dx
            dy *= dy
            dx += dy
            out[i:i + step] = (dx >= self._infl2).all(axis=1)
        return out.reshape(shape)

    def _pairs_ok(self, x, y):
        """x, y of shape (N, 4) -> bool (N,)."""
        dx = x[:, _PI] - x[:, _PJ]
        dy = y[:, _PI] - y[:, _PJ]
        return ((dx * dx + dy * dy) >= self._pair2).all(axis=1)

    def _base_mask_flat(self, x, y):
        """x, y (N, 4) -> uint8 (N,)."""
        mask = np.where(self._floor_ok(x, y).all(axis=1), 0, int(Rule.BASE_FLOOR)).astype(np.uint8)
        mask |= np.where(self._obstacle_ok(x, y).all(axis=1), 0, int(Rule.BASE_OBSTACLE)).astype(np.uint8)
        mask |= np.where(self._pairs_ok(x, y), 0, int(Rule.BASE_BASE)).astype(np.uint8)
        return mask

    def _dense_kernel(self, x, y, p, want_base: bool, reduce: bool):
        """Base-vs-obstacle and cable-vs-obstacle tests against every obstacle, one chunk.

        x, y (n, 4); p (n, 3). Returns (base_hit, cable_hit): with ``reduce`` (n,) and (n, 4),
        else (n, 4, M) and (n, 4, M); base_hit is None unless ``want_base``.
        """
        ax = x[..., None] - self._cx                     # A_xy - c, (n, 4, M)
        ay = y[..., None] - self._cy
        d2 = ax * ax
        d2 += ay * ay
        base_hit = None
        if want_base:
            base_hit = d2 < self._infl2
            if reduce:
                base_hit = base_hit.any(axis=(1, 2))
        lo, hi = _cable_t_interval(p[:, 2:3], self._chgt, self._h_exit)        # (n, M)
        # empty z interval -> no hit possible: compare against -1 instead of R^2
        r2 = np.where(lo <= hi, self._crad2, -1.0)[:, None, :]                 # (n, 1, M)
        q = _cable_min_d2(ax, ay, d2, (p[:, 0:1] - x)[..., None], (p[:, 1:2] - y)[..., None],
                          lo[:, None, :], hi[:, None, :])
        cable_hit = q < r2
        if reduce:
            cable_hit = cable_hit.any(axis=2)
        return base_hit, cable_hit

    def _obstacle_hits_flat(self, x, y, p, want_base: bool):
        """x, y (N, 4); p (N, 3) -> (base_hit (N,) or None, cable_hit (N, 4)) over all obstacles."""
        n = x.shape[0]
        base_hit = np.zeros(n, dtype=bool) if want_base else None
        cable_hit = np.zeros((n, 4), dtype=bool)
        if self.n_obstacles == 0 or n == 0:
            return base_hit, cable_hit
        if not self._use_tree:
            if n <= SMALL_BATCH and (kernel := _kernels.obstacle_hits()) is not None:
                # small batches: the compiled loop (numpy's per-call overhead dominates there)
                req = ("C", "W")
                bh, ch = self._compiled_obstacle_hits(kernel, np.require(x, np.float64, req),
                                                      np.require(y, np.float64, req),
                                                      np.require(p, np.float64, req), want_base)
                return (bh if want_base else None), ch
            step = max(1, _CHUNK_ELEMENTS // (4 * self.n_obstacles))
            for i in range(0, n, step):
                sl = slice(i, i + step)
                bh, ch = self._dense_kernel(x[sl], y[sl], p[sl], want_base, True)
                if want_base:
                    base_hit[sl] = bh
                cable_hit[sl] = ch
            return base_hit, cable_hit
        # STRtree: candidates whose inflated box (R + r + margin >= R) meets the envelope of the
        # cable's shadow A_xy -> P_xy (which contains the base centre A_xy)
        xf = x.ravel()
        yf = y.ravel()
        pxf = np.repeat(p[:, 0], 4)
        pyf = np.repeat(p[:, 1], 4)
        env = shapely.box(np.minimum(xf, pxf), np.minimum(yf, pyf), np.maximum(xf, pxf), np.maximum(yf, pyf))
        seg, obs = self._tree.query(env)
        if seg.size == 0:
            return base_hit, cable_hit
        cfg = seg // 4
        ax = xf[seg] - self._cx[obs]
        ay = yf[seg] - self._cy[obs]
        d2 = ax * ax + ay * ay
        if want_base:
            base_hit[cfg[d2 < self._infl2[obs]]] = True
        lo, hi = _cable_t_interval(p[cfg, 2], self._chgt[obs], self._h_exit)
        q = _cable_min_d2(ax, ay, d2, pxf[seg] - xf[seg], pyf[seg] - yf[seg], lo, hi)
        hit = (q < self._crad2[obs]) & (lo <= hi)
        cable_hit.reshape(-1)[seg[hit]] = True
        return base_hit, cable_hit

    def _compiled_obstacle_hits(self, kernel, x, y, p, want_base: bool):
        """The compiled obstacle loop on prepared arrays (C-ordered, writable float64: x, y (N, 4),
        p (N, 3)) -> (base_hit (N,), cable_hit (N, 4)); base_hit stays False unless ``want_base``."""
        n = x.shape[0]
        base_hit = np.zeros(n, dtype=bool)
        cable_hit = np.zeros((n, 4), dtype=bool)
        kernel(x, y, p, self._kc[0], self._kc[1], self._kc[2], self._kc[3], self._kc[4], self._h_exit, want_base,
               base_hit, cable_hit)
        return base_hit, cable_hit

    def _cable_hits_flat(self, x, y, p):
        """x, y (N, 4); p (N, 3) -> bool (N, 4): cable j meets some cylinder."""
        return self._obstacle_hits_flat(x, y, p, False)[1]

    def _platform_inside(self, p):
        """p (N, 3) -> bool (N, M): platform inside cylinder m."""
        dx = p[:, 0:1] - self._cx
        dy = p[:, 1:2] - self._cy
        pz = p[:, 2:3]
        return ((dx * dx + dy * dy) < self._rad2) & (pz >= 0.0) & (pz <= self._hgt)

    def _platform_out(self, p):
        px, py, pz = p[:, 0], p[:, 1], p[:, 2]
        b0, b1, b2, b3 = self.bounds
        return (px < b0) | (px > b2) | (py < b1) | (py > b3) | (pz <= 0.0) | (pz >= self._h_exit)

    def _platform_mask_flat(self, p):
        mask = np.where(self._platform_out(p), int(Rule.PLATFORM_BOUNDS), 0).astype(np.uint8)
        if self.n_obstacles:
            inside = self._platform_inside(p).any(axis=1)
            mask |= np.where(inside, int(Rule.PLATFORM_OBSTACLE), 0).astype(np.uint8)
        return mask

    def _swept_obstacle_ok(self, x0, y0, x1, y1):
        """Segments (x0, y0) -> (x1, y1), shape S (flattened to K) -> bool S: clear of every inflated obstacle."""
        shape = np.shape(x0)
        if self.n_obstacles == 0:
            return np.ones(shape, dtype=bool)
        x0, y0, x1, y1 = (np.ravel(v) for v in (x0, y0, x1, y1))
        dx = x1 - x0
        dy = y1 - y0
        ok = np.ones(x0.shape[0], dtype=bool)
        if not self._use_tree:
            step = max(1, _CHUNK_ELEMENTS // self.n_obstacles)
            for i in range(0, x0.shape[0], step):
                sl = slice(i, i + step)
                d2 = _segment_point_min_d2(x0[sl, None] - self._cx, y0[sl, None] - self._cy,
                                           dx[sl, None], dy[sl, None])
                ok[sl] = (d2 >= self._infl2).all(axis=1)
            return ok.reshape(shape)
        if x0.shape[0] == 0:
            return ok.reshape(shape)
        env = shapely.box(np.minimum(x0, x1), np.minimum(y0, y1), np.maximum(x0, x1), np.maximum(y0, y1))
        seg, obs = self._tree.query(env)                 # envelope overlaps: a superset of the hits
        if seg.size:
            d2 = _segment_point_min_d2(x0[seg] - self._cx[obs], y0[seg] - self._cy[obs], dx[seg], dy[seg])
            ok[seg[d2 < self._infl2[obs]]] = False
        return ok.reshape(shape)

    def _violations_one(self, b: np.ndarray, p: np.ndarray) -> int:
        """Mask of one checked configuration, b (4, 3), p (3,): fewer numpy calls than the batch
        path (about half the time), and the same floating-point operations, hence bitwise the
        same answers."""
        xs = b[:, 0].tolist()
        ys = b[:, 1].tolist()
        px, py, pz = p.tolist()
        mask = 0
        x0, y0, x1, y1 = self._inset
        if not all(x0 <= x <= x1 and y0 <= y <= y1 for x, y in zip(xs, ys)):
            mask |= Rule.BASE_FLOOR
        p2 = self._pair2
        for i, k in _PAIRS:
            dx = xs[i] - xs[k]
            dy = ys[i] - ys[k]
            if dx * dx + dy * dy < p2:
                mask |= Rule.BASE_BASE
                break
        b0, b1, b2, b3 = self.bounds
        H = self._h_exit
        if px < b0 or px > b2 or py < b1 or py > b3 or pz <= 0.0 or pz >= H:
            mask |= Rule.PLATFORM_BOUNDS
        if self.n_obstacles:
            cx, cy, hgt, rad2 = self._cx, self._cy, self._hgt, self._rad2
            ax = b[:, 0:1] - cx                          # (4, M)
            ay = b[:, 1:2] - cy
            d2 = ax * ax
            d2 += ay * ay
            if (d2 < self._infl2).any():
                mask |= Rule.BASE_OBSTACLE
            if pz >= 0.0:
                dxp = px - cx
                dyp = py - cy
                if ((dxp * dxp + dyp * dyp < rad2) & (pz <= hgt)).any():
                    mask |= Rule.PLATFORM_OBSTACLE
            hgt, rad2 = self._chgt, self._crad2          # the cables' grown cylinders
            dz = pz - H                                  # as in _cable_t_interval
            if dz != 0.0:
                inv = 1.0 / dz
                t_h = (hgt - H) * inv
                t_0 = (-H) * inv
                lo, hi = (t_h, t_0) if dz < 0.0 else (t_0, t_h)
            else:
                inside = H <= hgt
                lo = np.where(inside, 0.0, 1.0)
                hi = np.where(inside, 1.0, 0.0)
            lo = np.maximum(lo, 0.0)
            hi = np.minimum(hi, 1.0)
            r2 = np.where(lo <= hi, rad2, -1.0)
            ddx = p[0] - b[:, 0:1]                       # (4, 1)
            ddy = p[1] - b[:, 1:2]
            if (_cable_min_d2(ax, ay, d2, ddx, ddy, lo, hi) < r2).any():
                mask |= Rule.CABLE_OBSTACLE
        return int(mask)

    # ------------------------------------------------------------------ public API
    def violations(self, bases, platform) -> np.ndarray:
        """Bit mask of every failed rule (:class:`Rule`) per configuration; 0 means free.

        Parameters
        ----------
        bases : array-like, shape (..., 4, 3)
            x [m], y [m], yaw [rad] of each base.
        platform : array-like, shape (..., 3)
            Platform position [m]. The batch axes of both broadcast.

        Returns
        -------
        mask : ndarray of uint8, shape (...)
            0-d for a single configuration.

        Raises
        ------
        InputError
            On a wrong shape or a non-finite value.
        """
        b, p = check_configurations(bases, platform)
        batch = p.shape[:-1]
        if batch == ():
            return np.asarray(self._violations_one(b, p), dtype=np.uint8)
        b = b.reshape(-1, 4, 3)
        p = p.reshape(-1, 3)
        x = b[..., 0]
        y = b[..., 1]
        n = b.shape[0]
        if (not self._use_tree and n <= SMALL_BATCH and (kernel := _kernels.config_mask()) is not None
                and (hits := _kernels.obstacle_hits()) is not None):
            # small batches: compiled loops (numpy's per-call overhead dominates there), the same answers;
            # the loops' signatures want C-ordered writable float64 arrays: fresh copies
            x = np.array(x, dtype=np.float64, order="C")
            y = np.array(y, dtype=np.float64, order="C")
            p = np.array(p, dtype=np.float64, order="C")
            lim, rad2, hgt, codes = self._kmask
            mask = kernel(x, y, p, lim, self._kc[0], self._kc[1], rad2, hgt, codes, np.empty(n, np.uint8))
            if self.n_obstacles:
                base_hit, cable_hit = self._compiled_obstacle_hits(hits, x, y, p, True)
                mask[base_hit] |= np.uint8(Rule.BASE_OBSTACLE)
                mask[cable_hit.any(axis=1)] |= np.uint8(Rule.CABLE_OBSTACLE)
            return mask.reshape(batch)
        mask = np.where(self._floor_ok(x, y).all(axis=1), 0, int(Rule.BASE_FLOOR)).astype(np.uint8)
        mask |= np.where(self._pairs_ok(x, y), 0, int(Rule.BASE_BASE)).astype(np.uint8)
        mask |= self._platform_mask_flat(p)
        if self.n_obstacles:
            base_hit, cable_hit = self._obstacle_hits_flat(x, y, p, True)
            mask |= np.where(base_hit, int(Rule.BASE_OBSTACLE), 0).astype(np.uint8)
            mask |= np.where(cable_hit.any(axis=1), int(Rule.CABLE_OBSTACLE), 0).astype(np.uint8)
        return mask.reshape(batch)

    def is_free(self, bases, platform) -> np.ndarray:
        """``violations(bases, platform) == 0``: bool, shape (...)."""
        return self.violations(bases, platform) == 0

    def base_free_xy(self, xy) -> np.ndarray:
        """One base's footprint disk inside the floor and clear of every inflated obstacle.

        Parameters
        ----------
        xy : array-like, shape (..., 2)
            Base centre(s) [m].

        Returns
        -------
        free : ndarray of bool, shape (...)
            Centre within the floor inset by r (boundary included) and at distance >=
            R_m + r + base_margin from every obstacle centre.
        """
        a = _check_xy(xy, "xy")
        return self._floor_ok(a[..., 0], a[..., 1]) & self._obstacle_ok(a[..., 0], a[..., 1])

    def base_violations(self, bases) -> np.ndarray:
        """Mask of BASE_FLOOR | BASE_OBSTACLE | BASE_BASE per set of four bases.

        Parameters
        ----------
        bases : array-like, shape (..., 4, 3) or (..., 4, 2)
            x [m], y [m] (and yaw, ignored) of each base.

        Returns
        -------
        mask : ndarray of uint8, shape (...)
        """
        a = _check_bases(bases, "bases")
        batch = a.shape[:-2]
        a = a.reshape(-1, 4, 2)
        return self._base_mask_flat(a[..., 0], a[..., 1]).reshape(batch)

    def base_pairs_free(self, xy) -> np.ndarray:
        """Every pair of the four base centres at least ``2 r + base_margin`` apart.

        Parameters
        ----------
        xy : array-like, shape (..., 4, 2) (a trailing yaw column, shape (..., 4, 3), is ignored)

        Returns
        -------
        free : ndarray of bool, shape (...)
        """
        a = _check_bases(xy, "xy")
        batch = a.shape[:-2]
        a = a.reshape(-1, 4, 2)
        return self._pairs_ok(a[..., 0], a[..., 1]).reshape(batch)

    def swept_violations(self, start, end) -> np.ndarray:
        """Mask of BASE_FLOOR | BASE_OBSTACLE | BASE_BASE for a simultaneous straight base motion.

        Base j moves as ``b_j(s) = start_j + s (end_j - start_j)``, the same s in [0, 1] for all
        four. BASE_FLOOR: some swept disk leaves the floor (tested at the end points, exact as the
        inset floor is convex); BASE_OBSTACLE: some centre path comes closer than R_m + r +
        base_margin to an obstacle centre (segment-to-point distance); BASE_BASE: for some pair,
        min over s of ``|b_i(s) - b_k(s)|`` < 2 r + base_margin (closed form). Yaw is ignored.

        Parameters
        ----------
        start, end : array-like, shape (..., 4, 2) or (..., 4, 3)
            Base positions [m] at s = 0 and s = 1; the batch axes broadcast.

        Returns
        -------
        mask : ndarray of uint8, shape (...)
        """
        a = _check_bases(start, "start")
        e = _check_bases(end, "end")
        a, e, batch = _broadcast_pair(a, e, 2, 2, "start/end")
        a = a.reshape(-1, 4, 2)
        e = e.reshape(-1, 4, 2)
        x0, y0, x1, y1 = a[..., 0], a[..., 1], e[..., 0], e[..., 1]
        floor = (self._floor_ok(x0, y0) & self._floor_ok(x1, y1)).all(axis=1)
        mask = np.where(floor, 0, int(Rule.BASE_FLOOR)).astype(np.uint8)
        obst = self._swept_obstacle_ok(x0, y0, x1, y1).all(axis=1)
        mask |= np.where(obst, 0, int(Rule.BASE_OBSTACLE)).astype(np.uint8)
        # relative motion of each pair: d(s) = d0 + s (d1 - d0)
        d0x = x0[:, _PI] - x0[:, _PJ]
        d0y = y0[:, _PI] - y0[:, _PJ]
        d1x = x1[:, _PI] - x1[:, _PJ]
        d1y = y1[:, _PI] - y1[:, _PJ]
        pair_d2 = _segment_point_min_d2(d0x, d0y, d1x - d0x, d1y - d0y)
        mask |= np.where((pair_d2 >= self._pair2).all(axis=1), 0, int(Rule.BASE_BASE)).astype(np.uint8)
        return mask.reshape(batch)

    def swept_free_xy(self, start, end) -> np.ndarray:
        """One base's straight move from ``start`` to ``end`` stays on the floor and clear of obstacles.

        Parameters
        ----------
        start, end : array-like, shape (..., 2)
            Base centre [m] at the start and at the end; the batch axes broadcast.

        Returns
        -------
        free : ndarray of bool, shape (...)
        """
        a = _check_xy(start, "start")
        e = _check_xy(end, "end")
        a, e, batch = _broadcast_pair(a, e, 1, 1, "start/end")
        x0, y0, x1, y1 = a[..., 0], a[..., 1], e[..., 0], e[..., 1]
        return self._floor_ok(x0, y0) & self._floor_ok(x1, y1) & self._swept_obstacle_ok(x0, y0, x1, y1)

    def cable_violations(self, bases, platform) -> np.ndarray:
        """Per cable: the segment from ``A_j = (x_j, y_j, H)`` to the platform meets an obstacle volume.

        Parameters
        ----------
        bases : array-like, shape (..., 4, 3)
        platform : array-like, shape (..., 3)

        Returns
        -------
        hit : ndarray of bool, shape (..., 4)
            True where some point of the cable has planar distance < R_m to c_m and
            0 <= z <= h_m for some obstacle m (a cable merely touching the side is free).
        """
        b, p = check_configurations(bases, platform)
        batch = p.shape[:-1]
        b = b.reshape(-1, 4, 3)
        return self._cable_hits_flat(b[..., 0], b[..., 1], p.reshape(-1, 3)).reshape(batch + (4,))

    def platform_violations(self, platform) -> np.ndarray:
        """Mask of PLATFORM_OBSTACLE | PLATFORM_BOUNDS per platform position.

        Parameters
        ----------
        platform : array-like, shape (..., 3)

        Returns
        -------
        mask : ndarray of uint8, shape (...)
            PLATFORM_OBSTACLE: planar distance < R_m and 0 <= z <= h_m for some m;
            PLATFORM_BOUNDS: (x, y) outside the floor rectangle, or z <= 0, or z >= H.
        """
        p = _check_platform(platform)
        return self._platform_mask_flat(p.reshape(-1, 3)).reshape(p.shape[:-1])

    def clearance_xy(self, xy) -> np.ndarray:
        """Signed distance [m] from a base centre to the nearest forbidden region.

        The forbidden regions are the inflated obstacle disks (radius R_m + r + base_margin) and
        the outside of the floor rectangle inset by r. For a free centre the value is the exact
        Euclidean distance to the nearest forbidden region (>= 0; 0 on a boundary, which counts
        as free). For a colliding centre it is minus the deepest penetration into one region
        (distance to the inset floor rectangle when outside it, R_m + r + base_margin - |b - c_m|
        for a disk): a lower bound on the distance to the free set, < 0. It ignores
        :data:`CONTACT_TOL`: :meth:`base_free_xy` is True iff clearance >= -CONTACT_TOL (up to
        rounding).

        Parameters
        ----------
        xy : array-like, shape (..., 2)

        Returns
        -------
        clearance : ndarray of float64, shape (...) [m]
        """
        a = _check_xy(xy, "xy")
        x, y = a[..., 0], a[..., 1]
        x0, y0, x1, y1 = self._inset_exact
        ex = np.maximum(x0 - x, x - x1)                  # > 0: outside the inset floor along x
        ey = np.maximum(y0 - y, y - y1)                  # (always > 0 if the inset is empty)
        outside = (ex > 0.0) | (ey > 0.0)
        c = np.where(outside, -np.hypot(np.maximum(ex, 0.0), np.maximum(ey, 0.0)), -np.maximum(ex, ey))
        if self.n_obstacles:
            dx = x[..., None] - self._cx
            dy = y[..., None] - self._cy
            c = np.minimum(c, (np.sqrt(dx * dx + dy * dy) - self._infl).min(axis=-1))
        return np.asarray(c, dtype=np.float64)

    def explain(self, bases, platform) -> list[str]:
        """Every failed rule of ONE configuration, spelled out with base, cable and obstacle names.

        Parameters
        ----------
        bases : array-like, shape (4, 3)
        platform : array-like, shape (3,)

        Returns
        -------
        messages : list of str
            ``[]`` for a free configuration, else e.g. ``["base 2 vs obstacle 'table-1'",
            "cable 0 vs obstacle 'pillar'"]``.
        """
        b, p = check_configurations(bases, platform)
        if b.shape != (4, 3):
            raise InputError(f"bases/platform: explain takes one configuration, got batch shape {p.shape[:-1]}")
        x, y = b[:, 0], b[:, 1]
        out: list[str] = []
        floor = self._floor_ok(x, y)
        for j in np.flatnonzero(~floor):
            out.append(f"base {j} outside floor (footprint of radius {self._r} m leaves {list(self.bounds)})")
        for j in range(4):
            for m in range(self.n_obstacles):
                d = math.hypot(x[j] - self._cx[m], y[j] - self._cy[m])
                if d * d < self._infl2[m]:
                    out.append(f"base {j} vs obstacle {self.names[m]!r}: centre distance {d:.4g} m "
                               f"< {self._infl[m]:.4g} m")
        for i, k in zip(_PI, _PJ):
            d = math.hypot(x[i] - x[k], y[i] - y[k])
            if d * d < self._pair2:
                out.append(f"base {i} vs base {k}: centre distance {d:.4g} m < {self._pair_dist:.4g} m")
        if self.n_obstacles:
            cable = self._dense_kernel(x[None], y[None], p[None], False, False)[1][0]   # (4, M)
            for j, m in zip(*np.nonzero(cable)):
                out.append(f"cable {j} vs obstacle {self.names[m]!r}"
                           + (f" (with {self.cable_margin:g} m of clearance)" if self.cable_margin else ""))
            for m in np.flatnonzero(self._platform_inside(p[None])[0]):
                out.append(f"platform vs obstacle {self.names[m]!r}")
        if self._platform_out(p[None])[0]:
            out.append(f"platform {p.tolist()} out of bounds (floor {list(self.bounds)}, 0 < z < {self._h_exit})")
        return out
