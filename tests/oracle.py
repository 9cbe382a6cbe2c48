"""Independent oracles for the tests: they share no code with ``mcdpr_ompl`` beyond reading its data.

* statics (moved from ``test_statics.py``): the paper's eqs. 1-8 written out literally — cable
  directions, tipping caps from eq. 5 in 3-D, a linear programme (``scipy.optimize.linprog``) for the
  largest common tension margin s (s > 0 iff µ > 0), µ from the convex hull of the zonotope's
  vertices (qhull), and a brute-force active-set QP for the tension distribution;
* geometry (moved from ``test_geometry.py``): dense point sampling along cables, on footprint
  circles and along straight base motions;
* :func:`check_plan`: every rule of the plan format (``docs/formats.md``) checked on a
  :class:`mcdpr_ompl.plan.Plan` with plain formulas and the two families above — not with the
  library's validation gate, geometry, motion or statics code.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

__all__ = ["G", "oracle_directions", "oracle_caps", "rws_vertices", "oracle_lp_margin", "oracle_hull_mu",
           "oracle_closest_tensions", "brute_cable_depth", "unit", "circle_points", "brute_base_depths",
           "brute_swept", "max_relative_speed", "cable_hits", "check_plan"]

G = 9.81  # statics.md


# ====================================================================================== statics
def oracle_directions(bases, platform, robot):
    """Unit cable vectors u_j = (a_j - p)/|a_j - p| (eq. 1), shape (N, 4, 3); zero for a zero cable."""
    bases = np.asarray(bases, float)
    platform = np.asarray(platform, float)
    a = np.concatenate([bases[..., :2], np.full(bases.shape[:-1] + (1,), robot.exit_height)], axis=-1)
    d = a - platform[:, None, :]
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    return np.divide(d, length, out=np.zeros_like(d), where=length > 0)


def oracle_caps(bases, platform, robot):
    """Upper tension bounds from eq. 5 written out in 3-D, shape (N, 4).

    m_oj = e_oj . ((g_j - c_oj) x w_gj) + e_oj . ((c_oj - p) x u_j) t_j <= 0 for every edge o,
    with the contact points c_oj turned by the base's yaw, w_gj = (0, 0, -m_b g).
    """
    bases = np.asarray(bases, float)
    platform = np.asarray(platform, float)
    u = oracle_directions(bases, platform, robot)                      # (N, 4, 3)
    contacts = np.asarray(robot.wheel_contacts)                         # (K, 2) base frame
    c, s = np.cos(bases[..., 2])[..., None], np.sin(bases[..., 2])[..., None]
    cx = bases[..., 0, None] + c * contacts[:, 0] - s * contacts[:, 1]  # (N, 4, K)
    cy = bases[..., 1, None] + s * contacts[:, 0] + c * contacts[:, 1]
    pts = np.stack([cx, cy, np.zeros_like(cx)], axis=-1)                # (N, 4, K, 3)
    edge = np.roll(pts, -1, axis=2) - pts
    edge /= np.linalg.norm(edge, axis=-1, keepdims=True)
    cog = np.concatenate([bases[..., :2], np.full(bases.shape[:-1] + (1,), robot.base_com_height)],
                         axis=-1)[:, :, None, :]
    weight = np.array([0.0, 0.0, -robot.base_mass * G])
    alpha = np.einsum("nbki,nbki->nbk", edge, np.cross(cog - pts, weight))
    beta = np.einsum("nbki,nbki->nbk", edge, np.cross(pts - platform[:, None, None, :], u[:, :, None, :]))
    assert (alpha < 0).all(), "centre of gravity must be inside the footprint"
    with np.errstate(divide="ignore"):
        cap = np.where(beta > 0, -alpha / np.where(beta > 0, beta, 1.0), np.inf).min(axis=2)
    return np.minimum(cap, robot.tension_max)


def rws_vertices(robot, accel=None):
    """The 8 vertices of the Required Wrench Set box around the force the cables apply:
    +m_p g z at rest, m_p (a + g z) for a platform accelerating at ``accel`` (3,) [m/s^2]."""
    a = np.zeros(3) if accel is None else np.asarray(accel, float)
    f0 = robot.platform_mass * (a + np.array([0.0, 0.0, G]))
    return np.array([f0 + np.array(sg) * np.array(robot.rws_half_width)
                     for sg in itertools.product((-1.0, 1.0), repeat=3)])


def _margin_lp_block(Ws, caps, wrenches, tmin):
    """max s subject to W t_d = f_d, t_min + s <= t_d <= c - s, for each pose of a block.

    The poses share no variable, so maximising the sum of the s maximises each one.
    Returns the optimal s per pose, or None if the block LP is not optimal.
    """
    k, nv = len(Ws), 4 * len(wrenches) + 1
    eq_blocks, ub_blocks, b_eq, b_ub = [], [], [], []
    for W, cap in zip(Ws, caps):
        eq = np.zeros((3 * len(wrenches), nv))
        ub = np.zeros((8 * len(wrenches), nv))
        for d, f in enumerate(wrenches):
            eq[3 * d:3 * d + 3, 4 * d:4 * d + 4] = W
            b_eq.extend(f)
            for j in range(4):
                ub[8 * d + j, 4 * d + j] = -1.0      # -t_j + s <= -t_min
                ub[8 * d + 4 + j, 4 * d + j] = 1.0   # t_j + s <= c_j
            ub[8 * d:8 * d + 8, -1] = 1.0
            b_ub.extend([-tmin] * 4 + list(cap))
        eq_blocks.append(sp.csr_matrix(eq))
        ub_blocks.append(sp.csr_matrix(ub))
    cost = np.zeros(k * nv)
    cost[nv - 1::nv] = -1.0
    res = linprog(cost, A_ub=sp.block_diag(ub_blocks, format="csr"), b_ub=np.array(b_ub),
                  A_eq=sp.block_diag(eq_blocks, format="csr"), b_eq=np.array(b_eq),
                  bounds=(None, None), method="highs-ds",
                  options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10})
    if res.status != 0:
        return None
    return res.x[nv - 1::nv]


def oracle_lp_margin(bases, platform, robot, wrenches=None, block=60):
    """LP oracle: the largest common tension margin s (per pose) balancing every wrench.

    s > 0 iff every wrench lies in the interior of the AWS; -inf when W t = f has no solution.
    """
    wrenches = rws_vertices(robot) if wrenches is None else np.atleast_2d(wrenches)
    W = np.swapaxes(oracle_directions(bases, platform, robot), 1, 2)
    caps = oracle_caps(bases, platform, robot)
    out = np.empty(len(W))
    for start in range(0, len(W), block):
        sl = slice(start, start + block)
        s = _margin_lp_block(W[sl], caps[sl], wrenches, robot.tension_min)
        if s is None:  # one pose cannot balance the wrench: solve them one by one
            s = [_margin_lp_block(W[i:i + 1], caps[i:i + 1], wrenches, robot.tension_min) for i in
                 range(*sl.indices(len(W)))]
            s = [-np.inf if v is None else v[0] for v in s]
        out[sl] = s
    return out


def oracle_hull_mu(bases, platform, robot, caps=None, accel=None):
    """µ via qhull: min over RWS vertices and hull facets of the signed facet distance (one pose).

    ``caps`` (4,) replaces the tipping caps of eq. 5 as the upper tension bounds when given;
    ``accel`` (3,) [m/s^2] shifts the RWS to the dynamic wrench m_p (a + g z).
    """
    W = oracle_directions(bases[None], platform[None], robot)[0].T
    if caps is None:
        caps = oracle_caps(bases[None], platform[None], robot)[0]
    corners = np.array(list(itertools.product((0, 1), repeat=4)), float)
    t = robot.tension_min + corners * (caps - robot.tension_min)
    hull = ConvexHull(t @ W.T)
    normals, offsets = hull.equations[:, :3], hull.equations[:, 3]   # n.x + b <= 0 inside
    dist = -(rws_vertices(robot, accel) @ normals.T + offsets)
    return dist.min()


def oracle_closest_tensions(W, f, lo, hi):
    """argmin |t - mid|^2 s.t. W t = f, lo <= t <= hi, by enumerating every active set (81)."""
    mid = 0.5 * (lo + hi)
    best, best_t = np.inf, None
    for state in itertools.product((0, 1, 2), repeat=4):   # free, at lo, at hi
        t = mid.copy()
        fixed = np.array([s != 0 for s in state])
        for j, s in enumerate(state):
            if s == 1:
                t[j] = lo[j]
            elif s == 2:
                t[j] = hi[j]
        free = ~fixed
        rhs = f - W[:, fixed] @ t[fixed]
        if free.any():
            Wf = W[:, free]
            delta = np.linalg.lstsq(Wf, rhs - Wf @ mid[free], rcond=None)[0]
            t[free] = mid[free] + delta
        if np.linalg.norm(W @ t - f) > 1e-9:
            continue
        if (t < lo - 1e-12).any() or (t > hi + 1e-12).any():
            continue
        obj = np.sum((t - mid) ** 2)
        if obj < best:
            best, best_t = obj, t
    return best_t


# ====================================================================================== geometry
def brute_cable_depth(bases, platform, obstacles, n_samples=2000, *, exit_height):
    """Max over 2000 points of each cable of the depth min(R - d_xy, z, h - z) into each cylinder.

    Returns depth (N, 4, M) and the sampling resolution (N, 4): the depth is 1-Lipschitz in the
    point, so the true maximum differs from the sampled one by at most half the point spacing.
    """
    n = bases.shape[0]
    a = np.concatenate([bases[..., :2], np.full((n, 4, 1), exit_height)], axis=-1)        # (N, 4, 3)
    p = platform[:, None, :]
    s = np.linspace(0.0, 1.0, n_samples)
    depth = np.empty((n, 4, len(obstacles)))
    for m, (cx, cy, rad, hgt) in enumerate(obstacles):
        for i in range(0, n, 200):
            pts = a[i:i + 200, :, None, :] + s[:, None] * (p[i:i + 200, :, None, :] - a[i:i + 200, :, None, :])
            dxy = np.hypot(pts[..., 0] - cx, pts[..., 1] - cy)
            z = pts[..., 2]
            depth[i:i + 200, :, m] = np.minimum(np.minimum(rad - dxy, z), hgt - z).max(axis=-1)
    length = np.linalg.norm(p - a, axis=-1)
    return depth, 0.5 * length / (n_samples - 1) + 1e-9


def unit(angle):
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def brute_gaps(bases, platform, scene, n_points=400):
    """(base-obstacle, base-base, cable-obstacle) smallest surface gaps [m] over the samples, by
    sampling each cable at n_points points and measuring each point's Euclidean distance to each
    cylinder (a point inside one counts its depth, negative). bases (T, 4, 3), platform (T, 3)."""
    b, p = np.asarray(bases, dtype=np.float64), np.asarray(platform, dtype=np.float64)
    r, H = scene.robot.base_radius, scene.robot.exit_height
    base_obs = cable_obs = math.inf
    s = np.linspace(0.0, 1.0, n_points)[:, None, None]
    for o in scene.obstacles:
        d = np.hypot(b[:, :, 0] - o.center[0], b[:, :, 1] - o.center[1]) - o.radius - r
        base_obs = min(base_obs, float(d.min()))
        for j in range(4):
            a = np.concatenate([b[:, j, :2], np.full((b.shape[0], 1), H)], axis=1)
            pts = a[None] + s * (p - a)[None]                                      # (P, T, 3)
            dr = np.hypot(pts[..., 0] - o.center[0], pts[..., 1] - o.center[1]) - o.radius
            dz = pts[..., 2] - o.height
            gap = np.where((dr > 0) | (dz > 0), np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0)),
                           np.maximum(dr, dz))
            cable_obs = min(cable_obs, float(gap.min()))
    pair = min(float((np.hypot(*(b[:, i, :2] - b[:, k, :2]).T) - 2 * r).min())
               for i in range(4) for k in range(i + 1, 4))
    return base_obs, pair, cable_obs


def circle_points(center, radius, n=1000):
    ang = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.asarray(center)[..., None, :] + radius * unit(ang)


def brute_base_depths(xy, obstacles, margin, *, base_radius, bounds):
    """Depths of sets of four footprints, from 1000 points on each footprint circle (sag 2.5e-6 m).

    xy (N, 4, 2). Returns floor depth (N,) (> 0: some footprint point leaves the floor),
    obstacle depth (N,) and pair depth (N,), each the max over bases/pairs.
    """
    q = circle_points(xy, base_radius)                                  # (N, 4, K, 2)
    x0, y0, x1, y1 = bounds
    inside = np.minimum.reduce([q[..., 0] - x0, x1 - q[..., 0], q[..., 1] - y0, y1 - q[..., 1]])
    floor = -inside.min(axis=(-1, -2))
    obst = np.full(xy.shape[0], -np.inf)
    for cx, cy, rad, _ in obstacles:
        d = np.hypot(q[..., 0] - cx, q[..., 1] - cy).min(axis=-1)        # nearest footprint point
        boundary = rad + margin - d                                      # > 0: a point inside
        contained = base_radius - np.hypot(xy[..., 0] - cx, xy[..., 1] - cy)  # obstacle centre in footprint
        obst = np.maximum(obst, np.maximum(boundary, np.where(contained > 0, 1.0, -np.inf)).max(axis=-1))
    pair = np.full(xy.shape[0], -np.inf)
    for i in range(4):
        for k in range(i + 1, 4):
            d = np.hypot(q[:, i, :, 0] - xy[:, k, None, 0], q[:, i, :, 1] - xy[:, k, None, 1]).min(axis=-1)
            pair = np.maximum(pair, base_radius + margin - d)                 # disk k inflated by the margin
    return floor, obst, pair


def brute_swept(start, end, obstacles, margin, n_samples=1001, *, base_radius, bounds):
    """Depths of simultaneous straight motions from positions at n_samples values of s.

    Returns floor, obstacle, pair depths, each (N,), and their resolutions (N,).
    """
    s = np.linspace(0.0, 1.0, n_samples)[:, None, None]
    floor = np.empty(start.shape[0])
    obst = np.empty(start.shape[0])
    pair = np.empty(start.shape[0])
    x0, y0, x1, y1 = bounds
    for i in range(start.shape[0]):
        pos = start[i] + s * (end[i] - start[i])                      # (S, 4, 2)
        out = np.maximum.reduce([x0 + base_radius - pos[..., 0], pos[..., 0] - (x1 - base_radius),
                                 y0 + base_radius - pos[..., 1], pos[..., 1] - (y1 - base_radius)])
        floor[i] = out.max()
        if len(obstacles):
            d = np.hypot(pos[..., None, 0] - obstacles[:, 0], pos[..., None, 1] - obstacles[:, 1])
            obst[i] = (obstacles[:, 2] + base_radius + margin - d).max()
        else:
            obst[i] = -np.inf
        pd = [np.hypot(*(pos[:, j] - pos[:, k]).T).min() for j in range(4) for k in range(j + 1, 4)]
        pair[i] = 2 * base_radius + margin - min(pd)
    step = np.linalg.norm(end - start, axis=-1).max(axis=-1) / (n_samples - 1)
    rel = max_relative_speed(start, end) / (n_samples - 1)
    return floor, obst, pair, 0.5 * step + 1e-9, 0.5 * rel + 1e-9


def max_relative_speed(start, end):
    v = end - start
    return np.max([np.linalg.norm(v[:, j] - v[:, k], axis=-1) for j in range(4) for k in range(j + 1, 4)], axis=0)


# ====================================================================================== plans
# The rules of docs/formats.md, as numbers (deliberately not imported from mcdpr_ompl.motion).
BASE_SPACING = 0.05            # m between consecutive samples, every base
PLATFORM_SPACING = 0.02        # m between consecutive samples, the platform
SPACING_TOL = 1e-9             # m
HEADING_TOL_DEG = 10.0         # motion within 10° of the line of the mean heading ...
IN_PLACE = 1e-9                # ... unless the base translates by no more than this (a turn in place)
CONTACT_TOL = 1e-9             # m: touching counts as free
CABLE_POINTS = 600             # points along each cable checked against each obstacle


def _wrap(a):
    return (np.asarray(a, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi


def _obstacle_rows(scene) -> np.ndarray:
    """(M, 4) rows cx, cy, R, h of every obstacle of the scene."""
    rows = [(o.center[0], o.center[1], o.radius, o.height) for o in scene.obstacles]
    return np.array(rows, dtype=float).reshape(-1, 4)


def _first(idx, n=3) -> str:
    idx = np.asarray(idx).ravel()
    return ", ".join(str(int(i)) for i in idx[:n]) + (" ..." if idx.size > n else "")


def _mu_samples(mu: np.ndarray, n_mu: int, seed: int) -> np.ndarray:
    """Sample indices for the LP: n_mu drawn with a seeded Generator, the first and last samples and
    the sample of smallest stored µ."""
    T = mu.shape[0]
    rng = np.random.default_rng(seed)
    pick = rng.choice(T, size=min(n_mu, T), replace=False) if T else np.zeros(0, int)
    return np.unique(np.concatenate([pick, [0, T - 1, int(np.argmin(mu))]])).astype(int)


def cable_hits(bases, platform, obstacles, exit_height, n_points=CABLE_POINTS) -> np.ndarray:
    """Cables through obstacles by point sampling -> bool (T, 4, M).

    bases (T, 4, 3), platform (T, 3), obstacles (M, 4) rows cx, cy, R, h. Cable j runs from
    (x_j, y_j, exit_height) to the platform; it hits obstacle m when one of ``n_points`` points
    along it lies inside the cylinder by more than 1e-9 m (radially, below the top, above the floor).
    """
    bases = np.asarray(bases, dtype=float)
    platform = np.asarray(platform, dtype=float)
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 4)
    T = bases.shape[0]
    hits = np.zeros((T, 4, obstacles.shape[0]), dtype=bool)
    ax, ay = bases[:, :, 0], bases[:, :, 1]
    ex, ey = platform[:, None, 0] - ax, platform[:, None, 1] - ay                # floor shadow of each cable
    ee = ex * ex + ey * ey
    for m, row in enumerate(obstacles):
        cx, cy, rad, _h = row
        # prefilter: only a cable whose floor shadow comes within R of the centre can meet the cylinder
        u = np.clip(np.where(ee > 0, ((cx - ax) * ex + (cy - ay) * ey) / np.where(ee > 0, ee, 1.0), 0.0), 0.0, 1.0)
        idx = np.flatnonzero((np.hypot(ax + u * ex - cx, ay + u * ey - cy) < rad + 1e-6).any(axis=1))
        if idx.size:
            depth, _res = brute_cable_depth(bases[idx], platform[idx], row[None], n_points, exit_height=exit_height)
            hits[idx, :, m] = depth[..., 0] > CONTACT_TOL
    return hits


def check_plan(plan, scene, *, n_mu: int = 40, seed: int = 0, robots=None) -> list[str]:
    """Every rule of the plan format checked independently; returns the problems (``[]``: plan OK).

    Parameters
    ----------
    plan : mcdpr_ompl.plan.Plan
    scene : mcdpr_ompl.scene.Scene the plan was made for (floor, obstacles, robot, way-points).
    n_mu : number of samples (drawn with ``numpy.random.default_rng(seed)``) whose µ > 0 is checked by
        the LP oracle, on top of the first, the last and the one of smallest stored µ.
    robots : one robot per segment (a payload changes the platform mass); default
        ``scene.segment_robots()`` where the plan has the scene's segments (no via points added),
        else the scene's robot everywhere. The LP of a sample uses its segment's robot.

    Checks (tolerance 1e-9 m where a length is compared):

    * shapes; ``t`` increasing; segments non-decreasing by steps of 0 or 1 from 0 to L-2;
    * the scene's way-points appear, in order, among the plan's way-points (via points may be added);
      the platform is exactly on way-point 0 at sample 0 and on way-point i+1 at the last sample
      of segment i;
    * spacing: every base <= 0.05 m and the platform <= 0.02 m between consecutive samples;
    * differential drive: each base's translation between two samples within 10° of the line of
      its mean heading yaw_k + wrap(yaw_k+1 - yaw_k) / 2, or a turn in place (<= 1e-9 m);
    * every base inside the floor (x in [xmin + r, xmax - r], same for y), clear of every obstacle
      circle inflated by r and of every other base (centre distance >= 2r), at every sample and at
      4 points inside every step (a straight move);
    * the platform inside the floor, 0 < z < exit height, and outside every obstacle volume;
    * every cable, from (x_j, y_j, exit_height) to the platform, sampled at 600 points against
      every obstacle cylinder (a point inside by more than 1e-9 m in radius, height and floor);
    * stored µ > 0 at every sample; on the chosen samples the LP margin s > 0 (µ > 0 by an
      independent route), and the stored µ not above what s allows (s >= min(µ/2, min_j (c_j -
      t_min)/2) - 1e-8, test_statics.test_lp_margin_bounds_mu);
    * bookkeeping: the segment records cover the samples in order; stats.n_samples and
      stats.mu_min match the samples.
    """
    out: list[str] = []
    robot = scene.robot
    r, H = float(robot.base_radius), float(robot.exit_height)
    s = plan.samples
    bases = np.asarray(s.bases, dtype=float)
    plat = np.asarray(s.platform, dtype=float)
    mu = np.asarray(s.mu, dtype=float)
    seg = np.asarray(s.segment)
    t = np.asarray(s.t, dtype=float)
    T = plat.shape[0]
    if not (T >= 2 and bases.shape == (T, 4, 3) and plat.shape == (T, 3) and mu.shape == (T,)
            and seg.shape == (T,) and t.shape == (T,)):
        return [f"format: shapes bases {bases.shape}, platform {plat.shape}, mu {mu.shape}, segment {seg.shape}, "
                f"t {t.shape}"]
    if not (np.isfinite(bases).all() and np.isfinite(plat).all() and np.isfinite(mu).all() and np.isfinite(t).all()):
        return ["format: non-finite values in the samples"]

    # ---------------------------------------------------------------- way-points and segments
    wps = np.asarray(plan.waypoints, dtype=float)
    L = wps.shape[0]
    own = [tuple(map(float, w.position)) for w in scene.waypoints]
    it = iter(map(tuple, wps.tolist()))
    if not all(any(w == q for q in it) for w in own):
        out.append("waypoints: the scene's way-points are not all among the plan's, in order")
    if seg[0] != 0 or seg[-1] != L - 2:
        out.append(f"segment: runs {int(seg[0])}..{int(seg[-1])}, expected 0..{L - 2}")
    dseg = np.diff(seg)
    bad = np.flatnonzero((dseg < 0) | (dseg > 1))
    if bad.size:
        out.append(f"segment: index jumps at samples {_first(bad + 1)}")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        out.append(f"t: not increasing at samples {_first(bad + 1)}")
    if not np.array_equal(plat[0], wps[0]):
        out.append(f"waypoint: sample 0 at {plat[0].tolist()}, not way-point 0 {wps[0].tolist()}")
    for i in range(L - 1):
        idx = np.flatnonzero(seg == i)
        if idx.size == 0:
            out.append(f"waypoint: segment {i} has no sample (way-point {i + 1} skipped)")
        elif not np.array_equal(plat[idx[-1]], wps[i + 1]):
            out.append(f"waypoint: segment {i} ends at {plat[idx[-1]].tolist()}, not way-point {i + 1} "
                       f"{wps[i + 1].tolist()}")

    # ---------------------------------------------------------------- spacing
    dxy = bases[1:, :, :2] - bases[:-1, :, :2]                                   # (T-1, 4, 2)
    step = np.sqrt(dxy[..., 0] ** 2 + dxy[..., 1] ** 2)                          # (T-1, 4)
    bad = np.flatnonzero(step.max(axis=1) > BASE_SPACING + SPACING_TOL)
    if bad.size:
        out.append(f"spacing: a base moves {step.max():.6f} m > {BASE_SPACING} m (samples {_first(bad + 1)})")
    pstep = np.sqrt(((plat[1:] - plat[:-1]) ** 2).sum(axis=1))
    bad = np.flatnonzero(pstep > PLATFORM_SPACING + SPACING_TOL)
    if bad.size:
        out.append(f"spacing: the platform moves {pstep.max():.6f} m > {PLATFORM_SPACING} m (samples {_first(bad + 1)})")

    # ---------------------------------------------------------------- differential drive
    yaw = bases[:, :, 2]
    mean = yaw[:-1] + 0.5 * _wrap(yaw[1:] - yaw[:-1])
    off = np.abs(_wrap(np.arctan2(dxy[..., 1], dxy[..., 0]) - mean))             # [0, pi]
    off_line = np.degrees(np.minimum(off, math.pi - off))                       # forward or backward
    sideways = (step > IN_PLACE) & (off_line > HEADING_TOL_DEG + 1e-9)
    if sideways.any():
        k, j = np.argwhere(sideways)[0]
        out.append(f"heading: base {j} moves {off_line[k, j]:.3f} deg off its heading line between samples "
                   f"{k} and {k + 1} ({int(sideways.any(axis=1).sum())} steps)")

    # ---------------------------------------------------------------- bases: floor, obstacles, each other
    x0, y0, x1, y1 = map(float, scene.bounds)
    f = np.array([0.2, 0.4, 0.6, 0.8])[:, None, None, None]
    inner = (bases[None, :-1, :, :2] + f * (bases[None, 1:, :, :2] - bases[None, :-1, :, :2])).reshape(-1, 4, 2)
    pos = np.concatenate([bases[:, :, :2], inner])                               # samples, then points inside steps
    owner = np.concatenate([np.arange(T), np.tile(np.arange(1, T), 4)])          # the sample (or step end) of each
    px, py = pos[..., 0], pos[..., 1]
    off_floor = ((px < x0 + r - CONTACT_TOL) | (px > x1 - r + CONTACT_TOL)
                 | (py < y0 + r - CONTACT_TOL) | (py > y1 - r + CONTACT_TOL)).any(axis=1)
    if off_floor.any():
        out.append(f"base-floor: a base footprint leaves the floor at samples {_first(np.unique(owner[off_floor]))}")
    obst = _obstacle_rows(scene)
    for cx, cy, rad, _h in obst:
        hit = (np.sqrt((px - cx) ** 2 + (py - cy) ** 2) < rad + r - CONTACT_TOL).any(axis=1)
        if hit.any():
            out.append(f"base-obstacle: a base within {rad + r:.3f} m of the obstacle at ({cx}, {cy}) at samples "
                       f"{_first(np.unique(owner[hit]))}")
    for j in range(4):
        for k in range(j + 1, 4):
            hit = np.sqrt((px[:, j] - px[:, k]) ** 2 + (py[:, j] - py[:, k]) ** 2) < 2 * r - CONTACT_TOL
            if hit.any():
                out.append(f"base-base: bases {j} and {k} closer than {2 * r} m at samples "
                           f"{_first(np.unique(owner[hit]))}")

    # ---------------------------------------------------------------- platform
    qx, qy, qz = plat[:, 0], plat[:, 1], plat[:, 2]
    bad = np.flatnonzero((qx < x0) | (qx > x1) | (qy < y0) | (qy > y1) | (qz <= 0) | (qz >= H))
    if bad.size:
        out.append(f"platform: outside the floor box or not 0 < z < {H} at samples {_first(bad)}")
    for cx, cy, rad, h in obst:
        bad = np.flatnonzero((np.sqrt((qx - cx) ** 2 + (qy - cy) ** 2) < rad - CONTACT_TOL) & (qz <= h + CONTACT_TOL))
        if bad.size:
            out.append(f"platform: inside the obstacle at ({cx}, {cy}) at samples {_first(bad)}")

    # ---------------------------------------------------------------- cables
    hits = cable_hits(bases, plat, obst, H)                                      # (T, 4, M)
    for m in np.flatnonzero(hits.any(axis=(0, 1))):
        cx, cy, rad, h = obst[m]
        out.append(f"cable: a cable passes through the obstacle at ({cx}, {cy}) (height {h}) at samples "
                   f"{_first(np.flatnonzero(hits[:, :, m].any(axis=1)))}")

    # ---------------------------------------------------------------- µ
    bad = np.flatnonzero(mu <= 0)
    if bad.size:
        out.append(f"mu: stored µ <= 0 at samples {_first(bad)}")
    chosen = _mu_samples(mu, n_mu, seed)
    s_lp = np.empty(chosen.size)
    if robots is None and seg.size and int(seg.max()) + 1 == len(scene.waypoints) - 1:
        robots = scene.segment_robots()
    per_seg = np.asarray([rb.platform_mass for rb in robots]) if robots is not None else None
    for m in ([robot.platform_mass] if per_seg is None else np.unique(per_seg)):
        rows = (np.ones(chosen.size, bool) if per_seg is None
                else per_seg[np.clip(seg[chosen], 0, per_seg.size - 1)] == m)
        if rows.any():
            s_lp[rows] = oracle_lp_margin(bases[chosen[rows]], plat[chosen[rows]],
                                          dataclasses.replace(robot, platform_mass=float(m)))
    bad = chosen[s_lp <= 0]
    if bad.size:
        out.append(f"mu: the LP finds no positive tension margin (µ <= 0) at samples {_first(bad)}")
    half = 0.5 * (oracle_caps(bases[chosen], plat[chosen], robot) - robot.tension_min).min(axis=1)
    over = chosen[(mu[chosen] > 0) & (s_lp < np.minimum(mu[chosen] / 2.0, half) - 1e-8)]
    if over.size:
        out.append(f"mu: stored µ larger than the LP margin allows at samples {_first(over)}")

    # ---------------------------------------------------------------- bookkeeping
    recs = plan.segments
    if len(recs) != L - 1:
        out.append(f"segments: {len(recs)} records for {L - 1} way-point pairs")
    else:
        for i, rec in enumerate(recs):
            idx = np.flatnonzero(seg == i)
            if rec.index != i or rec.to != i + 1:
                out.append(f"segments[{i}]: joins {rec.index} -> {rec.to}")
            if idx.size and (rec.sample_stop != idx[-1] + 1 or (i > 0 and rec.sample_start != idx[0])
                             or (i == 0 and rec.sample_start != 0)):
                out.append(f"segments[{i}]: samples [{rec.sample_start}, {rec.sample_stop}) but segment {i} holds "
                           f"[{idx[0]}, {idx[-1] + 1})")
    if plan.stats.n_samples != T:
        out.append(f"stats.n_samples {plan.stats.n_samples} != {T} samples")
    if not math.isclose(plan.stats.mu_min, float(mu.min()), rel_tol=0, abs_tol=1e-12):
        out.append(f"stats.mu_min {plan.stats.mu_min} != smallest stored µ {mu.min()}")
    if not plan.stats.success:
        out.append("stats.success is false")
    return out


def oracle_lp_support_mu(bases, platform, robot, accel=None):
    """µ from support functions, each found by a linear programme: min over the facet normals n of the
    Available Wrench Set of h_A(n) - h_RWS(n), per pose (N,).

    The AWS is A = {W t : t_min <= t_j <= c_j}; its facet normals are the normalised cross products of
    pairs of cable directions (both signs); h_A(n) = max n.(W t) over the tension box is solved with
    ``scipy.optimize.linprog`` (all poses and normals in one LP: the problems share no variable), and
    h_RWS(n) = max over the RWS vertices of n.f (the RWS around m_p (a + g z) with ``accel``). The
    largest r with RWS + r Ball inside A is this minimum (for a polytope A, over its facet normals).
    Poses with (near) parallel cable pairs are the caller's to leave out.
    """
    bases = np.asarray(bases, float)
    platform = np.asarray(platform, float)
    n_pose = len(bases)
    u = oracle_directions(bases, platform, robot)                              # (N, 4, 3)
    caps = oracle_caps(bases, platform, robot)                                 # (N, 4)
    normals = []
    for j, k in itertools.combinations(range(4), 2):
        c = np.cross(u[:, j], u[:, k])
        c /= np.linalg.norm(c, axis=1, keepdims=True)
        normals += [c, -c]
    nrm = np.stack(normals, axis=1)                                            # (N, 12, 3)
    gain = np.einsum("nfk,njk->nfj", nrm, u)                                   # n . u_j, (N, 12, 4)
    lo = np.full(caps.shape, robot.tension_min)
    res = linprog(-gain.reshape(-1), bounds=np.column_stack([np.repeat(lo[:, None, :], 12, 1).reshape(-1),
                                                              np.repeat(caps[:, None, :], 12, 1).reshape(-1)]),
                  method="highs")
    assert res.status == 0, res.message
    t = res.x.reshape(n_pose, 12, 4)
    h_a = (gain * t).sum(axis=2)                                               # (N, 12)
    out = np.empty(n_pose)
    for i in range(n_pose):
        verts = rws_vertices(robot, None if accel is None else accel[i])       # (8, 3)
        h_b = (verts @ nrm[i].T).max(axis=0)                                   # (12,)
        out[i] = (h_a[i] - h_b).min()
    return out
