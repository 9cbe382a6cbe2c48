"""Intermediate way-points (paper, section 4): via points that keep the robot away from obstacles.

"Some intermediate way-points are placed in order to guide the system to navigate between the two
consecutive task locations. These intermediate way-points are interpolated between the two task
locations while maximizing the distance from the nearest obstacle."

Between consecutive way-points a route is found on an 8-connected grid over the floor by a
clearance-weighted shortest path (``scipy.sparse.csgraph.dijkstra``): a step of length ds costs
``ds * (1 + weight / max(c, c_min))`` with c the distance from the grid node to the nearest obstacle
footprint, so the route trades length against clearance. Nodes inside an obstacle that is at least
as tall as the lower of the two way-points are forbidden, but for an obstacle one of them stands
over (a pick on a table); nodes above a low table are allowed but expensive.
Via points are then placed along the route every ``spacing`` metres, their height interpolated
linearly between the two way-points.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .errors import InputError, PlanningFailed
from .scene import Scene, Waypoint

__all__ = ["clearance_route", "insert_via_points", "grid_graph", "sealed_off", "line_blockers", "points_along",
           "route_length", "base_reach", "within_clearance"]

_C_MIN = 0.05


def grid_graph(free: np.ndarray, resolution: float, node_cost: np.ndarray | None = None):
    """Sparse graph of an 8-connected grid: edges between free neighbouring nodes.

    Parameters
    ----------
    free : ndarray of bool, shape (nx, ny) — usable nodes (node id = i * ny + j).
    resolution : grid spacing [m].
    node_cost : ndarray, shape (nx, ny), optional — an edge of length ds costs
        ``ds * (cost_a + cost_b) / 2`` (default 1: plain length).

    Returns
    -------
    scipy.sparse.csr_matrix, shape (nx*ny, nx*ny), symmetric.
    """
    nx, ny = free.shape
    ids = np.arange(nx * ny).reshape(nx, ny)
    cost = np.ones(free.shape) if node_cost is None else node_cost
    rows, cols, vals = [], [], []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        a = (slice(max(0, -di), nx - max(0, di)), slice(max(0, -dj), ny - max(0, dj)))
        b = (slice(max(0, di), nx - max(0, -di)), slice(max(0, dj), ny - max(0, -dj)))
        ok = free[a] & free[b]
        w = resolution * math.hypot(di, dj) * 0.5 * (cost[a] + cost[b])
        rows.append(ids[a][ok])
        cols.append(ids[b][ok])
        vals.append(w[ok])
    r, c, v = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    return coo_matrix((np.concatenate([v, v]), (np.concatenate([r, c]), np.concatenate([c, r]))),
                      shape=(nx * ny, nx * ny)).tocsr()


def _grid(scene: Scene, resolution: float):
    xmin, ymin, xmax, ymax = scene.bounds
    xs = np.arange(xmin + resolution / 2, xmax, resolution)
    ys = np.arange(ymin + resolution / 2, ymax, resolution)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return xs, ys, gx, gy


def clearance_route(scene: Scene, a, b, *, resolution: float = 0.1, weight: float = 0.5) -> np.ndarray:
    """Clearance-weighted route between two platform positions, as a 2-D polyline.

    Parameters
    ----------
    scene : Scene
    a, b : array-like, shape (3,) — platform positions [m].
    resolution : grid spacing [m]; weight : clearance weight [m].

    Returns
    -------
    ndarray, shape (n, 2): from a's (x, y) to b's (x, y) exactly.

    Raises
    ------
    PlanningFailed if the two points are not connected on the grid.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    xs, ys, gx, gy = _grid(scene, resolution)
    nx, ny = gx.shape
    z = min(a[2], b[2])
    clear = np.full(gx.shape, np.inf)
    blocked = np.zeros(gx.shape, dtype=bool)
    for o in scene.obstacles:
        d = np.hypot(gx - o.center[0], gy - o.center[1]) - o.radius
        clear = np.minimum(clear, d)
        # an obstacle an end point stands over (a pick on a table: the platform is above it there) is
        # passable, if expensive, however low the other end is
        over = any(math.hypot(p[0] - o.center[0], p[1] - o.center[1]) < o.radius for p in (a, b))
        if o.height >= z and not over:
            blocked |= d < 0.0
    # also keep away from the walls
    xmin, ymin, xmax, ymax = scene.bounds
    clear = np.minimum(clear, np.minimum.reduce([gx - xmin, xmax - gx, gy - ymin, ymax - gy]))
    node_cost = 1.0 + weight / np.maximum(clear, _C_MIN)
    ids = np.arange(nx * ny).reshape(nx, ny)
    graph = grid_graph(~blocked, resolution, node_cost)

    def nearest(p):
        i = int(np.clip(np.round((p[0] - xs[0]) / resolution), 0, nx - 1))
        j = int(np.clip(np.round((p[1] - ys[0]) / resolution), 0, ny - 1))
        return ids[i, j]

    s, t = nearest(a), nearest(b)
    dist, pred = dijkstra(graph, indices=s, return_predecessors=True)
    if not np.isfinite(dist[t]):
        raise PlanningFailed(f"no obstacle-free route from {a.tolist()} to {b.tolist()} for via points")
    path = [t]
    while path[-1] != s:
        path.append(pred[path[-1]])
    path.reverse()
    pts = np.column_stack([gx.ravel()[path], gy.ravel()[path]])
    return np.vstack([a[:2], pts[1:-1], b[:2]]) if len(pts) > 2 else np.vstack([a[:2], b[:2]])


def route_length(route: np.ndarray) -> float:
    """Length [m] of a 2-D polyline ``route`` (m, 2)."""
    return float(np.linalg.norm(np.diff(route, axis=0), axis=1).sum())


def points_along(route: np.ndarray, n: int, z0: float, z1: float) -> np.ndarray:
    """``n`` points spread evenly along the 2-D polyline ``route`` (m, 2) of length > 0, its ends
    left out, their height interpolated along the route from ``z0`` at its start to ``z1`` at its end
    -> (n, 3) [m]."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(route, axis=0), axis=1))])
    marks = np.linspace(0.0, s[-1], n + 2)[1:-1]
    return np.column_stack([np.interp(marks, s, route[:, 0]), np.interp(marks, s, route[:, 1]),
                            z0 + (z1 - z0) * marks / s[-1]])


def insert_via_points(scene: Scene, spacing: float = 0.6, *, resolution: float = 0.1, weight: float = 0.5) -> Scene:
    """A copy of the scene with via points inserted between consecutive way-points.

    Between way-points i and i+1 whose route is longer than ``spacing``, via points (task
    ``"via"``) are placed along the clearance route every ``spacing`` metres.

    Parameters
    ----------
    spacing : float [m] — distance between via points along the route (> 0).
    """
    if not (isinstance(spacing, (int, float)) and math.isfinite(spacing) and spacing > 0):
        raise InputError(f"via spacing must be a finite number > 0, got {spacing!r}")
    out: list[Waypoint] = [scene.waypoints[0]]
    for w0, w1 in zip(scene.waypoints[:-1], scene.waypoints[1:]):
        a, b = np.asarray(w0.position), np.asarray(w1.position)
        route = clearance_route(scene, a, b, resolution=resolution, weight=weight)
        total = route_length(route)
        n = int(math.floor(total / spacing - 1e-9))
        if n >= 1 and total > spacing:
            # evenly spread n via points, none closer than spacing/2 to the ends
            out.extend(Waypoint((float(x), float(y), float(z)), "via") for x, y, z in points_along(route, n, a[2], b[2]))
        out.append(w1)
    return replace(scene, waypoints=tuple(out))


def _tall(scene: Scene):
    """The obstacles at least as tall as the cable exits: no cable and no platform passes over them
    (the platform hangs below the exits, and a cable runs between the exit height and the platform)."""
    return [o for o in scene.obstacles if o.height >= scene.robot.exit_height]


def _free_parts(box, circles) -> tuple[list, list]:
    """The connected parts of the shapely polygon ``box`` minus the discs ``circles`` ((centre
    (x, y), radius) [m] each, as inscribed 64-gons): (parts, discs)."""
    import shapely

    discs = [shapely.Point(c[0], c[1]).buffer(radius, quad_segs=16) for c, radius in circles]
    free = box.difference(shapely.unary_union(discs)) if discs else box
    return list(getattr(free, "geoms", [free])), discs


def sealed_off(scene: Scene, a, b) -> tuple[str, ...] | None:
    """Obstacles that close every route of the platform between way-points ``a`` and ``b``, or None.

    A proof, not a search: the platform (x, y) must stay outside every obstacle at least as tall
    as the cable exits, since it hangs below them (``robot.exit_height``) and the cables run from
    the exits down to it. If ``a`` and ``b`` (shape (3,) [m]) lie in different connected parts of
    the floor minus those footprints, no plan joins them. The footprints are inscribed polygons
    (slightly smaller than the discs), so a passage the discs leave is never taken for a wall.

    Returns the names of the tall obstacles bounding ``a``'s part of the floor when it is sealed
    from ``b``'s (every name, unnamed ones as ``obstacle-k``), else None.
    """
    import shapely

    tall = _tall(scene)
    if not tall:
        return None
    parts, discs = _free_parts(shapely.box(*scene.bounds), [(o.center, o.radius) for o in tall])
    pa, pb = shapely.Point(a[0], a[1]), shapely.Point(b[0], b[1])
    ka = [k for k, g in enumerate(parts) if g.covers(pa)]
    kb = [k for k, g in enumerate(parts) if g.covers(pb)]
    if not ka or not kb or set(ka) & set(kb):
        return None                  # inside a footprint (reported elsewhere), or connected
    edge = parts[ka[0]].boundary.buffer(1e-6)
    line = shapely.LineString([(a[0], a[1]), (b[0], b[1])])
    wall = sorted((line.distance(shapely.Point(o.center)), k) for k, (o, d) in enumerate(zip(tall, discs))
                  if d.intersects(edge))
    return tuple(tall[k].name for _, k in wall)


def within_clearance(scene: Scene, p, c: float) -> str | None:
    """The name of an obstacle whose cylinder grown by ``c`` [m] holds the platform point ``p`` (3,)
    [m] (the cables, which start there, cannot keep the clearance), or None."""
    for o in scene.obstacles:
        if math.hypot(p[0] - o.center[0], p[1] - o.center[1]) < o.radius + c and p[2] < o.height + c:
            return o.name
    return None


def line_blockers(scene: Scene, a, b) -> tuple[str, ...]:
    """The obstacles taller than the cable exits whose footprint the straight platform line
    ``a`` -> ``b`` (shape (3,) [m]) crosses: the platform must go round them, with its cables."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    d = b[:2] - a[:2]
    out = []
    for o in _tall(scene):
        c = np.asarray(o.center, dtype=np.float64) - a[:2]
        t = float(np.clip(c @ d / (d @ d), 0.0, 1.0)) if d @ d > 0 else 0.0
        if math.hypot(*(c - t * d)) < o.radius:
            out.append(o.name)
    return tuple(out)


#: Easing [m] of the boundaries of :func:`base_reach`'s parts of the floor (far above the collision
#: rules' contact tolerance, far below any passage a base could use).
REACH_TOL = 1e-6


def base_reach(scene: Scene, bases) -> tuple | None:
    """Where the bases can drive from the placement ``bases`` (4, 2 or 3) [m], when obstacles and
    walls close off parts of the floor; None when they close off nothing.

    A proof, not a search: a base centre must stay in the floor inset by the base radius and
    outside every obstacle's footprint widened by it (every obstacle, low tables included: a base
    does not pass under one). The floor minus those discs falls into connected parts; a base never
    leaves its own. The discs are inscribed polygons (slightly smaller) and every boundary is eased by
    :data:`REACH_TOL` (the collision rules' contact tolerance is finer), so a passage they leave is never
    taken for a wall, nor a base touching a wall or an obstacle for one outside the floor.

    Returns
    -------
    None when every part holds a base of ``bases``; else (allowed, closed): ``allowed`` a callable
    ``xy (..., 2) -> bool (...)``, True inside the parts that hold a base; ``closed`` the areas
    [m²] of base-centre room of the other parts, largest first.
    """
    import shapely

    r = scene.robot.base_radius
    xmin, ymin, xmax, ymax = scene.bounds
    if xmax - xmin <= 2 * r or ymax - ymin <= 2 * r:
        return None
    e = REACH_TOL
    room = shapely.box(xmin + r - e, ymin + r - e, xmax - r + e, ymax - r + e)
    parts, _ = _free_parts(room, [(o.center, o.radius + r - e) for o in scene.obstacles])
    b = np.asarray(bases, dtype=np.float64).reshape(-1, np.shape(bases)[-1])
    held = [g for g in parts if shapely.intersects_xy(g, b[:, 0], b[:, 1]).any()]
    if not held or len(held) == len(parts):
        return None
    reach = shapely.unary_union(held)
    shapely.prepare(reach)

    def allowed(xy) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64)
        return shapely.intersects_xy(reach, xy[..., 0], xy[..., 1])

    return allowed, sorted((g.area for g in parts if g not in held), reverse=True)
