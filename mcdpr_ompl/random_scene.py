"""Seeded generator of random, valid scene files (TOML, ``docs/formats.md``).

A scene has a rectangular floor (sides drawn from ``size_range``), ``n_obstacles`` vertical
cylinders of two kinds — **low tables** (radius 0.25–0.5 m, height 0.4–0.85 m: cables and the
platform may pass over them) and **tall posts** (radius 0.05–0.15 m, height 1.5–2.5 m: they block
cables) — and ``n_waypoints`` platform way-points, each either *on* a table (above its top, near
its centre) or *between* the obstacles (off every footprint, 0.6–1.0 m high, at least
min(1 m, 0.35 x the shorter floor side) from the floor's edges, room for the bases around it). The first way-point
is a pick, the last a place, the others via points. No ``[start]``: the planner places the bases.

Every generated text passes :func:`mcdpr_ompl.scene.parse_scene` (:func:`generate` checks it
before returning). *Valid* is not *plannable*: a random scene may well have no feasible plan.

:func:`campaign_scenes` gives the seeded scenes of a benchmark campaign (``mcdpr compare --random N
--random-seed S``): seed ``S + i`` for scene ``i``, the same text as ``generate(S + i, ...)``.

Command line (``tools/random_scene.py`` is a shortcut for it)::

    python -m mcdpr_ompl.random_scene --seed 3 --obstacles 4 --waypoints 3 [--size 4 4 | --size-range 3 5] [-o FILE]

prints the TOML (or writes it atomically to FILE).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from .errors import InputError
from .planfile import atomic_write_text
from .robot import Robot
from .scene import Scene, parse_scene

__all__ = ["generate", "campaign_scenes", "TABLE_RADIUS", "TABLE_HEIGHT", "POST_RADIUS", "POST_HEIGHT", "main"]

#: Radius and height ranges of the two obstacle kinds [m].
TABLE_RADIUS = (0.25, 0.5)
TABLE_HEIGHT = (0.4, 0.85)
POST_RADIUS = (0.05, 0.15)
POST_HEIGHT = (1.5, 2.5)
#: Height range of a way-point between obstacles, and above a table top [m].
FREE_Z = (0.6, 1.0)
ABOVE_TABLE = (0.1, 0.25)
#: Gap kept between obstacle footprints and around free way-points [m].
_GAP = 0.1
#: Minimum distance between consecutive way-points [m].
_MIN_WAYPOINT_STEP = 0.3
_ATTEMPTS = 500


def _count(value, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InputError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


def _size(value, name: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected two numbers, got {value!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and 2.0 <= a and 2.0 <= b):
        raise InputError(f"{name}: both values must be finite and >= 2 m, got {value!r}")
    return a, b


def _f(x: float) -> str:
    """A TOML float with 3 decimals (always with a decimal point)."""
    return f"{round(float(x), 3):.3f}"


def generate(seed: int | np.random.Generator, n_obstacles: int = 3, n_waypoints: int = 3, *,
             size: tuple[float, float] | None = None, size_range: tuple[float, float] = (3.0, 5.0),
             tall_fraction: float = 0.4, on_table_fraction: float = 0.5) -> str:
    """A random, valid scene as TOML text.

    Parameters
    ----------
    seed : int or numpy.random.Generator
        The same seed (and arguments) gives the same text.
    n_obstacles : int >= 0
    n_waypoints : int >= 2
    size : (width, depth) [m], optional
        Floor size; else both sides are drawn uniformly from ``size_range``.
    size_range : (low, high) [m]
        Range of the floor sides (each >= 2 m).
    tall_fraction : float in [0, 1]
        Probability that an obstacle is a tall post rather than a low table.
    on_table_fraction : float in [0, 1]
        Probability that a way-point is placed on a table (when there is one).

    Returns
    -------
    str
        TOML text that :func:`mcdpr_ompl.scene.parse_scene` accepts; the floor is
        ``[0, 0, width, depth]``, no ``[robot]`` table (MoPICK defaults), no ``[start]``.

    Raises
    ------
    InputError
        Bad arguments, or no room for the way-points on the floor.
    """
    n_obstacles = _count(n_obstacles, "n_obstacles", 0)
    n_waypoints = _count(n_waypoints, "n_waypoints", 2)
    for name, v in (("tall_fraction", tall_fraction), ("on_table_fraction", on_table_fraction)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
            raise InputError(f"{name}: expected a number in [0, 1], got {v!r}")
    if isinstance(seed, np.random.Generator):
        rng, label = seed, "generator"
    else:
        _count(seed, "seed", 0)
        rng, label = np.random.default_rng(int(seed)), str(int(seed))
    if size is None:
        lo, hi = _size(size_range, "size_range")
        if lo > hi:
            raise InputError(f"size_range: low must be <= high, got {size_range!r}")
        w, d = (round(float(v), 2) for v in rng.uniform(lo, hi, size=2))
    else:
        w, d = _size(size, "size")
    zmax = Robot().exit_height

    # --- obstacles: rejection sampling for a gap between footprints; after _ATTEMPTS tries the
    # last candidate is kept (overlapping cylinders are valid input)
    centers = np.empty((0, 2))
    radii = np.empty(0)
    kinds: list[str] = []
    heights: list[float] = []
    for _ in range(n_obstacles):
        tall = bool(rng.random() < tall_fraction)
        r = float(rng.uniform(*(POST_RADIUS if tall else TABLE_RADIUS)))
        h = float(rng.uniform(*(POST_HEIGHT if tall else TABLE_HEIGHT)))
        for _try in range(_ATTEMPTS):
            c = rng.uniform([r, r], [w - r, d - r])
            if not centers.size or (np.hypot(*(centers - c).T) >= radii + r + _GAP).all():
                break
        centers = np.vstack([centers, c])
        radii = np.append(radii, r)
        kinds.append("post" if tall else "table")
        heights.append(h)
    tables = [i for i, k in enumerate(kinds) if k == "table"]

    # --- way-points: on a table (above its top, within half its radius of the centre) or free
    margin = min(1.0, 0.35 * min(w, d))      # the bases stand about 1 m around the platform
    wps: list[tuple[float, float, float]] = []
    for k in range(n_waypoints):
        for _try in range(_ATTEMPTS):
            if tables and rng.random() < on_table_fraction:
                i = tables[int(rng.integers(len(tables)))]
                rho, phi = 0.5 * radii[i] * math.sqrt(rng.random()), rng.uniform(-math.pi, math.pi)
                x = min(max(centers[i, 0] + rho * math.cos(phi), 0.0), w)
                y = min(max(centers[i, 1] + rho * math.sin(phi), 0.0), d)
                z = min(heights[i] + rng.uniform(*ABOVE_TABLE), zmax - 0.1)
            else:
                x, y = rng.uniform([margin, margin], [w - margin, d - margin])
                z = rng.uniform(*FREE_Z)
                if centers.size and (np.hypot(centers[:, 0] - x, centers[:, 1] - y) < radii + _GAP).any():
                    continue
            p = (round(x, 3), round(y, 3), round(z, 3))
            if not wps or math.dist(p, wps[-1]) >= _MIN_WAYPOINT_STEP:
                break
        else:
            raise InputError(f"no room for way-point {k} on a {w} m x {d} m floor with {n_obstacles} obstacles")
        wps.append(p)

    name = f"random-{label}-o{n_obstacles}-w{n_waypoints}"
    n_tall = kinds.count("post")
    lines = [
        f"# Random scene (tools/random_scene.py): seed {label}, {n_obstacles} obstacles, {n_waypoints} way-points.",
        f'name = "{name}"',
        f'description = "Random {w} m x {d} m floor, {n_obstacles - n_tall} low table(s), {n_tall} tall post(s), '
        f'{n_waypoints} way-points (valid input, not necessarily plannable)."',
        "",
        "[floor]",
        f"bounds = [0.0, 0.0, {_f(w)}, {_f(d)}]",
    ]
    for i in range(n_obstacles):
        lines += ["", "[[obstacles]]", f'name = "{kinds[i]}-{i}"',
                  f"center = [{_f(centers[i, 0])}, {_f(centers[i, 1])}]",
                  f"radius = {_f(radii[i])}", f"height = {_f(heights[i])}"]
    for k, p in enumerate(wps):
        task = "pick" if k == 0 else "place" if k == n_waypoints - 1 else "via"
        lines += ["", "[[waypoints]]", f"position = [{_f(p[0])}, {_f(p[1])}, {_f(p[2])}]", f'task = "{task}"']
    text = "\n".join(lines) + "\n"
    parse_scene(text, f"<random scene {name}>")      # self-check: valid input, or a SceneError here
    return text


def campaign_scenes(count: int, seed: int = 0, n_obstacles: int = 3, n_waypoints: int = 3, *,
                    size_range: tuple[float, float] = (3.0, 5.0),
                    tall_fraction: float = 0.4) -> list[Scene]:
    """``count`` seeded random scenes for a campaign: scene ``i`` is ``generate(seed + i, ...)``.

    Each is parsed (source ``"random:<seed>"``); their names, ``random-<seed>-o<n>-w<m>``, are
    unique. Bad arguments are an :class:`InputError`.
    """
    count = _count(count, "random scene count", 1)
    seed = _count(seed, "random seed", 0)
    out = []
    for k in range(seed, seed + count):
        text = generate(k, n_obstacles, n_waypoints, size_range=size_range, tall_fraction=tall_fraction)
        out.append(parse_scene(text, f"random:{k}"))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--obstacles", type=int, default=3, help="number of obstacles (default 3)")
    ap.add_argument("--waypoints", type=int, default=3, help="number of way-points (default 3)")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--size", type=float, nargs=2, metavar=("W", "D"), help="floor size [m]")
    g.add_argument("--size-range", type=float, nargs=2, metavar=("LO", "HI"), default=(3.0, 5.0),
                   help="range of the floor sides [m] (default 3 5)")
    ap.add_argument("--tall-fraction", type=float, default=0.4)
    ap.add_argument("-o", "--out", help="write the scene to this file instead of stdout")
    args = ap.parse_args(argv)
    try:
        text = generate(args.seed, args.obstacles, args.waypoints, size=args.size, size_range=tuple(args.size_range),
                        tall_fraction=args.tall_fraction)
        if args.out:
            atomic_write_text(Path(args.out), text)
        else:
            sys.stdout.write(text)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
