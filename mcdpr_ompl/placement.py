"""Base placement search for a given platform position.

Used for the initial placement when a scene has no ``[start]`` (the paper assumes one is given),
for ``mcdpr check``'s per-way-point report, and by the sampling planner's goal region.

Search: seeded random placements with one base per quadrant around the platform (radius and
angle jittered, random headings), every collision rule checked in one batch, scored by µ in one
batch; optionally the best one is then improved by the greedy grid search of Algorithm 1.
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import CollisionChecker
from .motion import wrap_angle

__all__ = ["random_placements", "aim_headings", "match_slots", "valid_placements", "best_placement", "segment_placement",
           "mu_bound", "bound_margins", "payload_margins", "with_payloads", "waypoint_margins", "waypoint_placement",
           "search_placement", "pooled_placement", "pooled_placements", "refine_placement", "reach_margins",
           "clear_placement", "CLEAR_REACH", "REACH_DRAWS", "ESCALATION_DRAWS", "waypoint_placements"]

#: Seeded draws of the placement search, restricted to where the bases can drive, before
#: :func:`reach_margins` reports nothing at a way-point.
REACH_DRAWS = 3
#: Wider pooled draws of :func:`search_placement` after its first searches find no µ above the floor.
ESCALATION_DRAWS = 3


def random_placements(rng: np.random.Generator, platform, n: int, *, r_min: float = 0.45,
                      r_max: float = 2.2) -> np.ndarray:
    """Random base placements around a platform position, one base per quadrant (anticlockwise).

    Parameters
    ----------
    rng : numpy.random.Generator
    platform : array-like, shape (3,) [m]
    n : number of placements

    Returns
    -------
    ndarray, shape (n, 4, 3): x, y, yaw of each base.
    """
    p = np.asarray(platform, dtype=np.float64)
    rot = rng.uniform(0.0, 2 * math.pi, (n, 1))
    ang = rot + (np.arange(4) * (math.pi / 2))[None, :] + rng.uniform(-0.6, 0.6, (n, 4))
    rad = rng.uniform(r_min, r_max, (n, 4))
    out = np.empty((n, 4, 3))
    out[:, :, 0] = p[0] + rad * np.cos(ang)
    out[:, :, 1] = p[1] + rad * np.sin(ang)
    out[:, :, 2] = rng.uniform(-math.pi, math.pi, (n, 4))
    return out


def aim_headings(placements: np.ndarray, platform, robot, rng: np.random.Generator, *,
                 jitter: float = 0.1) -> np.ndarray:
    """Headings that turn a corner of each base's support polygon towards the platform.

    A cable pulls its base towards the platform; the tipping limit is largest when the support
    polygon reaches farthest in that direction, i.e. when one of its vertices (a wheel contact)
    points at the platform. Each base gets the heading that aims a random one of its contacts at
    the platform, plus a uniform jitter of ±``jitter`` [rad].

    Parameters
    ----------
    placements : ndarray, shape (n, 4, 3) — x, y [m] used, yaw replaced.
    platform : array-like, shape (3,) or (n, 3) [m]

    Returns
    -------
    ndarray, shape (n, 4, 3): a copy with the new headings, wrapped to [-pi, pi).
    """
    out = np.array(placements, dtype=np.float64, copy=True)
    p = np.broadcast_to(np.asarray(platform, dtype=np.float64), (out.shape[0], 3))
    contacts = np.asarray(robot.wheel_contacts, dtype=np.float64)
    vertex = np.arctan2(contacts[:, 1], contacts[:, 0])                             # (k,)
    toward = np.arctan2(p[:, None, 1] - out[..., 1], p[:, None, 0] - out[..., 0])    # (n, 4)
    pick = vertex[rng.integers(0, vertex.size, out.shape[:2])]
    yaw = toward - pick + rng.uniform(-jitter, jitter, out.shape[:2])
    out[..., 2] = wrap_angle(yaw)
    return out


def match_slots(placements: np.ndarray, bases) -> tuple[np.ndarray, np.ndarray]:
    """Reorder each placement's slots to the bases: the order of least total displacement.

    The four bases are alike (base j keeps cable j wherever it stands), so a placement may be
    taken up in any order; this one makes base j go to the nearest slot overall.

    Parameters
    ----------
    placements : ndarray, shape (n, 4, 3); bases : array-like, shape (4, 3) — current poses.

    Returns
    -------
    reordered : ndarray (n, 4, 3); moved : ndarray (n,) — the sum of the four straight-line
    displacements [m] in that order.
    """
    from itertools import permutations
    c = np.asarray(placements, dtype=np.float64)
    nb = np.asarray(bases, dtype=np.float64)[:, :2]
    d = np.linalg.norm(c[:, None, :, :2] - nb[None, :, None, :], axis=-1)          # (n, base, slot)
    perms = np.array(list(permutations(range(4))))                                # (24, 4)
    cost = d[:, np.arange(4)[None, :], perms].sum(axis=-1)                        # (n, 24)
    k = np.argmin(cost, axis=1)
    return c[np.arange(c.shape[0])[:, None], perms[k]], cost[np.arange(c.shape[0]), k]


def _radii(checker: CollisionChecker, platform) -> tuple[float, float, float]:
    """Base distances from the platform worth sampling [m]: (inner, outer of the height-adapted
    ring, outer of the wide ring). Close bases for a high platform; for the default robot the rings
    span 0.45-2.2 m, and large bases (radius r over 0.4 m) get an inner radius r + 0.2 m (their
    footprints clear of the platform) and a wide ring reaching 2 r beyond it."""
    robot = checker.robot
    r = robot.base_radius
    drop = max(robot.exit_height - float(platform[2]), 0.05)
    r_min = max(0.45, min(1.5 * r, r + 0.2))
    r_out = max(2.2, r_min + 2.0 * r)
    return r_min, float(np.clip(5.0 * drop, r_min + 0.3, r_out)), r_out


def _candidates(checker: CollisionChecker, p: np.ndarray, rng: np.random.Generator, n: int,
                widen: float = 0.0) -> np.ndarray:
    """Half the placements in the height-adapted ring, half in the wide default ring; both rings'
    outer radius ``widen`` [m] larger (room for a platform that moves)."""
    lo, hi, out = _radii(checker, p)
    return np.concatenate([random_placements(rng, p, n - n // 2, r_min=lo, r_max=hi + widen),
                           random_placements(rng, p, n // 2, r_min=lo, r_max=out + widen)])


def valid_placements(checker: CollisionChecker, platform, rng: np.random.Generator, n: int = 4000,
                     mu_min: float = 0.0, *, aim: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Collision-free placements with µ > mu_min, best first.

    With ``aim``, half the candidates get headings from :func:`aim_headings` (many more valid
    placements where few are: a high platform, a heavy base on a small footprint).

    Returns
    -------
    bases : ndarray, shape (m, 4, 3); mu : ndarray, shape (m,) [N] — sorted by decreasing µ.
    """
    from .statics import capacity_margin
    p = np.asarray(platform, dtype=np.float64)
    cand = _candidates(checker, p, rng, n)
    if aim:
        cand[::2] = aim_headings(cand[::2], p, checker.robot, rng)
    free = checker.violations(cand, np.broadcast_to(p, (n, 3))) == 0
    cand = cand[free]
    if cand.shape[0] == 0:
        return cand, np.empty(0)
    mu = capacity_margin(cand, np.broadcast_to(p, (cand.shape[0], 3)), checker.robot)
    keep = mu > mu_min
    order = np.argsort(-mu[keep], kind="stable")
    return cand[keep][order], mu[keep][order]


def best_placement(checker: CollisionChecker, platform, rng: np.random.Generator, *, n: int = 4000,
                   refine: bool = True, allowed=None) -> tuple[np.ndarray | None, float]:
    """The collision-free placement of largest µ found for ``platform``.

    ``allowed``: a callable ``xy (..., 2) -> bool`` (:func:`~.waypoints.base_reach`); only
    placements with every base where it is True.

    Returns
    -------
    bases : ndarray (4, 3) or None when no collision-free placement was found; mu : float [N]
        (-inf when none was found).
    """
    from .statics import capacity_margin
    p = np.asarray(platform, dtype=np.float64)
    cand = _candidates(checker, p, rng, n)
    free = checker.violations(cand, np.broadcast_to(p, (n, 3))) == 0
    if allowed is not None:
        free &= allowed(cand[..., :2]).all(axis=-1)
    if not free.any():
        return None, -math.inf
    cand = cand[free]
    mu = capacity_margin(cand, np.broadcast_to(p, (cand.shape[0], 3)), checker.robot)
    k = int(np.argmax(mu))
    best, best_mu = cand[k], float(mu[k])
    return refine_placement(checker, p, best, best_mu, allowed) if refine else (best, best_mu)


def refine_placement(checker: CollisionChecker, p, best: np.ndarray, best_mu: float,
                     allowed=None) -> tuple[np.ndarray, float]:
    """A short greedy base search from ``best`` (4, 3) for platform ``p`` (3,); the better of the two
    (4, 3) and its µ [N] (``best_mu`` is µ of ``best``; with ``allowed``, as for
    :func:`best_placement`, the search's result only where every base is allowed)."""
    p = np.asarray(p, dtype=np.float64)
    from .greedy import GreedyParams, base_search
    res = base_search(best, p, checker, GreedyParams(base_step=0.2, min_step=0.025, max_iterations=80))
    if res.mu[-1] > best_mu and (allowed is None or allowed(res.keyframes[-1][:, :2]).all()):
        return res.keyframes[-1], float(res.mu[-1])
    return best, best_mu


#: How far [m] :func:`clear_placement` moves the bases: the rings it tries, nearest first.
CLEAR_REACH = (0.05, 0.1, 0.2)


def clear_placement(checker: CollisionChecker, platform, bases, rng: np.random.Generator, *, n: int = 600,
                    above: float = -math.inf) -> tuple[np.ndarray | None, float]:
    """A placement near ``bases`` (4, 3) that ``checker`` passes, with the platform at ``platform`` (3,):
    where a segment planned with a smaller clearance ended, one the next segment can start from with
    the larger one of ``checker``.

    ``n`` seeded random moves per ring of :data:`CLEAR_REACH`, nearest ring first: each base stays
    (with probability one half) or moves by up to the ring's radius, keeping its heading. Of the
    first ring with a collision-free move whose µ is above ``above`` [N], the one of largest µ.

    Returns
    -------
    bases : ndarray (4, 3) or None when no ring has one; mu : float [N] (-inf when None).
    """
    from .statics import capacity_margin
    p = np.asarray(platform, dtype=np.float64)
    b = np.asarray(bases, dtype=np.float64)
    for reach in CLEAR_REACH:
        r = reach * np.sqrt(rng.random((n, b.shape[0])))
        a = rng.uniform(-math.pi, math.pi, (n, b.shape[0]))
        moves = rng.random((n, b.shape[0])) < 0.5
        cand = np.repeat(b[None], n, axis=0)
        cand[..., 0] += np.where(moves, r * np.cos(a), 0.0)
        cand[..., 1] += np.where(moves, r * np.sin(a), 0.0)
        cand = cand[checker.violations(cand, np.broadcast_to(p, (n, 3))) == 0]
        if cand.shape[0] == 0:
            continue
        mu = capacity_margin(cand, np.broadcast_to(p, (cand.shape[0], 3)), checker.robot)
        k = int(np.argmax(mu))
        if mu[k] > above:
            return cand[k], float(mu[k])
    return None, -math.inf


def segment_placement(checker: CollisionChecker, p_start, p_goal, rng: np.random.Generator, *, n: int = 3000,
                      spacing: float = 0.1, near=None, above: float = -math.inf) -> tuple[np.ndarray | None, float]:
    """A placement that holds the platform all along the straight line ``p_start -> p_goal``.

    Seeded random placements around the middle of the line (the sampling ring widened by half
    the line's length) are checked against every collision rule with the platform at points of
    the line at most ``spacing`` apart, both ends included, and scored by their smallest µ there.
    The greedy planner parks its bases on such a placement when following the platform fails.
    With ``near`` (4, 3), the placement closest to it (sum of the base displacements, bases matched
    to slots in the best order) among those whose smallest µ is at least half the best one and
    above ``above`` [N] (a threshold the caller needs; the best placement when none is above it).

    Returns
    -------
    bases : ndarray (4, 3) or None when no placement is collision-free along the whole line;
    mu : float — its smallest µ along the line [N] (-inf when none was found; it may be <= 0).
    """
    from .statics import capacity_margin
    p0 = np.asarray(p_start, dtype=np.float64)
    p1 = np.asarray(p_goal, dtype=np.float64)
    length = float(np.linalg.norm(p1 - p0))
    k = max(2, int(math.ceil(length / spacing)) + 1)
    line = p0 + np.linspace(0.0, 1.0, k)[:, None] * (p1 - p0)                   # (k, 3)
    mid = 0.5 * (p0 + p1)
    cand = _candidates(checker, mid, rng, n, widen=0.5 * length)
    cand[::2] = aim_headings(cand[::2], mid, checker.robot, rng)
    worst = np.full(cand.shape[0], np.inf)
    alive = np.arange(cand.shape[0])
    for q in line:               # cheapest first: drop a candidate at its first failure
        c = cand[alive]
        qq = np.broadcast_to(q, (c.shape[0], 3))
        ok = checker.violations(c, qq) == 0
        mu = capacity_margin(c, qq, checker.robot)
        worst[alive] = np.minimum(worst[alive], np.where(ok, mu, -np.inf))
        alive = alive[ok]
        if alive.size == 0:
            return None, -math.inf
    best = float(worst[alive].max())
    if near is not None and best > 0.0 and best > above:
        alive = alive[(worst[alive] >= 0.5 * best) & (worst[alive] > above)]
        _, moved = match_slots(cand[alive], near)
        j = alive[int(np.argmin(moved))]
    else:
        j = alive[int(np.argmax(worst[alive]))]
    return cand[j].copy(), float(worst[j])


def pooled_placements(checker: CollisionChecker, platform, rng: np.random.Generator, *, n_positions: int = 4000,
                      n_combinations: int = 20000, rotations: int = 8,
                      mu_min: float = -math.inf, allowed=None) -> tuple[np.ndarray, np.ndarray]:
    """Placements combined from pools of positions that are free on their own (a stronger search
    where random placements find nothing: a random placement needs all four bases free at once,
    which is rare in clutter; this one needs each base free on its own).

    ``n_positions`` random positions in the wide ring around the platform (0.45 m to 2.2 m for the
    default robot, :func:`_radii`; uniform in area) are kept where a base fits (floor, obstacles);
    for each of ``rotations`` rotations of four 90° sectors, random combinations of one pooled position per sector (headings aimed at the
    platform half of the time) are checked against every rule. ``allowed``: as for
    :func:`best_placement` (positions where it is False are not pooled).

    Returns
    -------
    bases : ndarray (m, 4, 3); mu : ndarray (m,) [N] — the collision-free combinations with
        µ > ``mu_min``, best first (not refined).
    """
    from .statics import capacity_margin
    p = np.asarray(platform, dtype=np.float64)
    lo, _, out = _radii(checker, p)
    r = np.sqrt(rng.uniform(lo ** 2, out ** 2, n_positions))
    ang = rng.uniform(-math.pi, math.pi, n_positions)
    xy = p[None, :2] + r[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    keep = checker.base_free_xy(xy)
    if allowed is not None:
        keep &= allowed(xy)
    xy, ang = xy[keep], ang[keep]
    found, found_mu = [np.empty((0, 4, 3))], [np.empty(0)]
    per = max(1, n_combinations // rotations)
    for k in range(rotations):
        rot = k * (math.pi / 2) / rotations
        sector = np.floor(((ang - rot) % (2 * math.pi)) / (math.pi / 2)).astype(int)
        pools = [np.flatnonzero(sector == q) for q in range(4)]
        if any(pool.size == 0 for pool in pools):
            continue
        pick = np.stack([pool[rng.integers(0, pool.size, per)] for pool in pools], axis=1)     # (per, 4)
        cand = np.empty((per, 4, 3))
        cand[:, :, :2] = xy[pick]
        cand[:, :, 2] = rng.uniform(-math.pi, math.pi, (per, 4))
        half = per // 2
        if half:
            cand[:half] = aim_headings(cand[:half], p, checker.robot, rng)
        free = checker.violations(cand, np.broadcast_to(p, (per, 3))) == 0
        if not free.any():
            continue
        mu = capacity_margin(cand[free], np.broadcast_to(p, (int(free.sum()), 3)), checker.robot)
        keep = mu > mu_min
        found.append(cand[free][keep])
        found_mu.append(mu[keep])
    bases, mu = np.concatenate(found), np.concatenate(found_mu)
    order = np.argsort(-mu, kind="stable")
    return bases[order], mu[order]


def pooled_placement(checker: CollisionChecker, platform, rng: np.random.Generator, *, n_positions: int = 4000,
                     n_combinations: int = 20000, rotations: int = 8, allowed=None) -> tuple[np.ndarray | None, float]:
    """The best of :func:`pooled_placements` (where :func:`best_placement` finds nothing), refined
    by a greedy base search; its µ [N]. (None, -inf) when no combination is collision-free."""
    p = np.asarray(platform, dtype=np.float64)
    cand, mu = pooled_placements(checker, p, rng, n_positions=n_positions, n_combinations=n_combinations,
                                 rotations=rotations, allowed=allowed)
    if cand.shape[0] == 0:
        return None, -math.inf
    return refine_placement(checker, p, cand[0], float(mu[0]), allowed)


def search_placement(checker: CollisionChecker, platform, rng: np.random.Generator, *, n: int = 4000,
                     mu_min: float = 0.0, allowed=None) -> tuple[np.ndarray | None, float, str]:
    """:func:`best_placement` (``n`` random placements, refined), then :func:`pooled_placement` where
    that finds no µ above ``mu_min`` (only then: it is the slower one), then up to
    :data:`ESCALATION_DRAWS` wider pooled draws (three times the combinations, 16 rotations) while
    none is above ``mu_min``: a way-point whose placements are a thin set is not declared
    unreachable on one unlucky draw; ``allowed`` as there.

    Returns bases (4, 3) or None, their µ [N] (-inf when no placement tried is collision-free), and
    which search found them (``"search"`` or ``"pooled search"``).
    """
    bases, mu = best_placement(checker, platform, rng, n=n, refine=True, allowed=allowed)
    how = "search"
    for draw in range(1 + ESCALATION_DRAWS):
        if mu > mu_min:
            break
        wide = {} if draw == 0 else {"n_combinations": 60000, "rotations": 16}
        pooled, mu2 = pooled_placement(checker, platform, rng, allowed=allowed, **wide)
        if mu2 > mu:
            bases, mu, how = pooled, mu2, "pooled search"
    return bases, mu, how


def waypoint_placement(scene, checker: CollisionChecker, i: int, rng: np.random.Generator, *, samples: int = 4000,
                       mu_min: float = 0.0) -> tuple[np.ndarray | None, float, str]:
    """The placement the check takes at way-point ``i``: the scene's ``[start]`` at way-point 0 when
    it gives one (``"[start]"``, µ -inf when it collides), else :func:`search_placement`."""
    from .statics import capacity_margin

    p = np.asarray(scene.waypoints[i].position, dtype=np.float64)
    if i == 0 and scene.start is not None:
        b = np.asarray(scene.start, dtype=np.float64)
        return b, (float(capacity_margin(b, p, scene.robot)) if checker.violations(b, p) == 0 else -math.inf), "[start]"
    return search_placement(checker, p, rng, n=samples, mu_min=mu_min)


def waypoint_placements(scene, *, seed: int = 0, samples: int = 4000, mu_min: float = 0.0) -> list[tuple]:
    """What the placement search of ``mcdpr check`` finds at each way-point: per way-point (bases
    (4, 3) or None, µ [N]), :func:`waypoint_placement` seeded (``seed``), ``samples`` random
    placements per way-point; µ -inf where no collision-free placement is found."""
    checker = CollisionChecker.from_scene(scene)
    rng = np.random.default_rng(seed)
    return [waypoint_placement(scene, checker, i, rng, samples=samples, mu_min=mu_min)[:2]
            for i in range(len(scene.waypoints))]


def waypoint_margins(scene, *, seed: int = 0, samples: int = 4000, mu_min: float = 0.0) -> np.ndarray:
    """The best µ [N] that the placement search of ``mcdpr check`` finds at each way-point, (W,)
    (those of :func:`waypoint_placements`)."""
    return np.array([mu for _, mu in waypoint_placements(scene, seed=seed, samples=samples, mu_min=mu_min)],
                    dtype=np.float64)


def reach_margins(scene, checker: CollisionChecker, start, *, seed: int = 0, mu_min: float = 0.0,
                  found=None) -> tuple[np.ndarray, list] | None:
    """The best µ [N] at each way-point with every base where the bases can drive from the
    placement ``start`` (4, 3), when obstacles and walls close off parts of the floor from it
    (:func:`~.waypoints.base_reach`); None when they close off nothing.

    ``found`` (optional): per way-point, a placement (4, 3) already found there and its µ, or None
    (those of :func:`waypoint_placements`). Where that placement has every base in reach and µ >
    ``mu_min``, it answers; elsewhere :func:`search_placement` with ``allowed`` runs, up to
    :data:`REACH_DRAWS` seeded draws (a thin set of placements) until one finds µ > ``mu_min``.

    Returns
    -------
    mu : ndarray (W,) [N] (-inf where no allowed placement is collision-free; at way-point 0, µ of
        ``start`` itself); closed : the areas [m²] of base-centre room of the closed-off parts,
        largest first.
    """
    from .statics import capacity_margin
    from .waypoints import base_reach
    reach = base_reach(scene, start)
    if reach is None:
        return None
    allowed, closed = reach
    wps = scene.waypoint_array
    out = np.full(len(wps), -math.inf)
    out[0] = float(capacity_margin(np.asarray(start, dtype=np.float64), wps[0], checker.robot))
    for k in range(1, len(wps)):
        known = None if found is None else found[k]
        if known is not None and known[0] is not None and known[1] > mu_min and allowed(known[0][:, :2]).all():
            out[k] = known[1]
            continue
        for draw in range(REACH_DRAWS):
            rng = np.random.default_rng([seed, k, 211, draw])
            out[k] = max(out[k], search_placement(checker, wps[k], rng, mu_min=mu_min, allowed=allowed)[1])
            if out[k] > mu_min:
                break
    return out, closed


def payload_margins(scene, *, seed: int = 0, samples: int = 4000, mu_min: float = 0.0) -> list[tuple]:
    """The way-points' best µ with each payload the scene's segments carry.

    Returns
    -------
    list of (robot, mu, touched), lightest platform first, one per platform mass other than the
    scene's own that some segment carries (empty without a payload): ``robot`` the scene's robot
    with that platform mass, ``mu`` (W,) [N] the best µ that :func:`waypoint_margins` finds at
    each way-point with it, ``touched`` (W,) bool the way-points a segment with that mass starts
    or ends at (the ones that must hold it).
    """
    from dataclasses import replace
    robots = scene.segment_robots()
    n_seg, n_wp = len(robots), len(scene.waypoints)
    out = []
    for r in sorted(set(robots) - {scene.robot}, key=lambda r: r.platform_mass):
        mu = waypoint_margins(replace(scene, robot=r), seed=seed, samples=samples, mu_min=mu_min)
        touched = np.array([any(robots[i] == r for i in (k - 1, k) if 0 <= i < n_seg) for k in range(n_wp)])
        out.append((r, mu, touched))
    return out


def bound_margins(scene, *, seed: int = 0, samples: int = 4000, mu_min: float = 0.0) -> np.ndarray:
    """Per way-point (W,), the best µ [N] the placement search finds there with every platform mass
    it must hold: the smallest of :func:`waypoint_margins` and, where a loaded segment starts or
    ends, :func:`payload_margins`."""
    return with_payloads(waypoint_margins(scene, seed=seed, samples=samples, mu_min=mu_min),
                         payload_margins(scene, seed=seed, samples=samples, mu_min=mu_min))


def with_payloads(margins: np.ndarray, payloads: list) -> np.ndarray:
    """The way-point margins ``margins`` (W,) [N] lowered, where a loaded segment starts or ends, to
    the best µ with that payload (``payloads``: the list of :func:`payload_margins`) -> (W,) [N]."""
    for _, mu, touched in payloads:
        margins = np.minimum(margins, np.where(touched, mu, np.inf))
    return margins


def mu_bound(scene, *, seed: int = 0, samples: int = 4000) -> float:
    """The µ bound of a scene [N]: the smallest, over its way-points, of the best µ that the placement
    search of ``mcdpr check`` finds there with every platform mass the way-point must hold (its
    payload where a loaded segment starts or ends: :func:`bound_margins`). A lower estimate of the
    best achievable margin, blind to bottlenecks between way-points; -inf when a way-point has no
    collision-free placement."""
    return float(bound_margins(scene, seed=seed, samples=samples).min())
