"""Benchmark of mcdpr_ompl.geometry.CollisionChecker (single thread).

Prints configurations/s (median of several repeats) for ``violations`` at batch 1, 10, 100 and
10 000 on a random 20-obstacle scene (target: >= 200 000 /s at batch 10 000), then motions/s of
the swept checks for short (0.05 m, a plan's sample spacing) and long (2 m) base motions, and
the dense-versus-STRtree comparison (violations with bases within 2.5 m of the platform,
swept motions) that sets ``geometry.STRTREE_MIN_OBSTACLES``.

Usage: ``python tools/bench_geometry.py [--repeats 7] [--seed 0] [--no-crossover]``
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from mcdpr_ompl.geometry import STRTREE_MIN_OBSTACLES, CollisionChecker  # noqa: E402
from mcdpr_ompl.robot import Robot  # noqa: E402


def random_scene(rng: np.random.Generator, m: int, area_per_obstacle: float = 2.8):
    """Floor of about ``m * area_per_obstacle`` m² (8 m x 7 m for m = 20) with m random cylinders."""
    side = np.sqrt(max(m, 1) * area_per_obstacle / 56.0)
    bounds = (0.0, 0.0, 8.0 * side, 7.0 * side)
    centers = rng.uniform((0.0, 0.0), bounds[2:], size=(m, 2))
    radii = rng.uniform(0.1, 0.5, size=m)
    heights = rng.uniform(0.5, 2.0, size=m)
    return bounds, centers, radii, heights


def random_configurations(rng: np.random.Generator, bounds, n: int):
    lo = np.array(bounds[:2])
    hi = np.array(bounds[2:])
    bases = np.concatenate([rng.uniform(lo, hi, size=(n, 4, 2)), rng.uniform(-np.pi, np.pi, size=(n, 4, 1))], axis=-1)
    platform = np.concatenate([rng.uniform(lo, hi, size=(n, 2)), rng.uniform(0.05, 1.15, size=(n, 1))], axis=-1)
    return bases, platform


def random_motions(rng: np.random.Generator, bounds, n: int, length: float):
    start = rng.uniform(bounds[:2], bounds[2:], size=(n, 4, 2))
    ang = rng.uniform(-np.pi, np.pi, size=(n, 4))
    end = start + length * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    return start, end


def median_time(fn, repeats: int) -> float:
    fn()  # warm up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def rate(fn, n: int, repeats: int, min_time: float = 0.05) -> float:
    """Items/s of ``fn`` processing n items; small batches are looped to last >= min_time."""
    loops = 1
    while True:
        t = median_time(lambda: [fn() for _ in range(loops)], 1)
        if t >= min_time or loops >= 1 << 16:
            break
        loops *= 4
    t = median_time(lambda: [fn() for _ in range(loops)], repeats)
    return n * loops / t


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-crossover", action="store_true", help="skip the dense-vs-STRtree sweep")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    robot = Robot()

    bounds, c, r, h = random_scene(rng, 20)
    checker = CollisionChecker(bounds, c, r, h, robot)
    bases, platform = random_configurations(rng, bounds, 10_000)
    free = checker.is_free(bases, platform).mean()
    print(f"scene: 20 obstacles on {bounds[2]:.1f} m x {bounds[3]:.1f} m; {free:.1%} of the random configurations are free")
    print("violations (configurations/s, median of", args.repeats, "repeats, 1 thread):")
    for n in (1, 10, 100, 10_000):
        b, p = (bases[0], platform[0]) if n == 1 else (bases[:n], platform[:n])
        print(f"  batch {n:>6}: {rate(lambda: checker.violations(b, p), n, args.repeats):12,.0f} /s")

    print("swept checks, dense kernel, 20 obstacles (motions/s):")
    for length in (0.05, 2.0):
        s, e = random_motions(rng, bounds, 10_000, length)
        v4 = rate(lambda: checker.swept_violations(s, e), 10_000, args.repeats)
        v1 = rate(lambda: checker.swept_free_xy(s[:, 0], e[:, 0]), 10_000, args.repeats)
        v4s = rate(lambda: checker.swept_violations(s[0], e[0]), 1, args.repeats)
        print(f"  length {length:4.2f} m: swept_violations (4 bases) batch 10000 {v4:12,.0f} /s, batch 1 {v4s:10,.0f} /s;"
              f" swept_free_xy (1 base) batch 10000 {v1:12,.0f} /s")
    print("base_free_xy batch 10000:", f"{rate(lambda: checker.base_free_xy(bases[:, 0, :2]), 10_000, args.repeats):,.0f} /s")

    if args.no_crossover:
        return
    print(f"dense vs STRtree pruning (batch 2000, items/s; prune='auto' uses the tree from M >= {STRTREE_MIN_OBSTACLES}):")
    for m in (20, 50, 100, 200, 500, 1000):
        bnd, cm, rm, hm = random_scene(rng, m)
        dense = CollisionChecker(bnd, cm, rm, hm, robot, prune="dense")
        tree = CollisionChecker(bnd, cm, rm, hm, robot, prune="strtree")
        b, p = local_configurations(rng, bnd, 2000)
        assert np.array_equal(dense.violations(b, p), tree.violations(b, p))
        vd = rate(lambda: dense.violations(b, p), 2000, args.repeats)
        vt = rate(lambda: tree.violations(b, p), 2000, args.repeats)
        line = f"  M {m:>5}: violations dense {vd:10,.0f} strtree {vt:10,.0f}"
        for length in (0.05, 2.0):
            s, e = random_motions(rng, bnd, 2000, length)
            assert np.array_equal(dense.swept_violations(s, e), tree.swept_violations(s, e))
            vd = rate(lambda: dense.swept_violations(s, e), 2000, args.repeats)
            vt = rate(lambda: tree.swept_violations(s, e), 2000, args.repeats)
            line += f" | swept {length:4.2f} m dense {vd:10,.0f} strtree {vt:10,.0f}"
        print(line)


def local_configurations(rng: np.random.Generator, bounds, n: int, spread: float = 2.5):
    """Platform anywhere on the floor, bases within ``spread`` m of it along x and y (as in a plan)."""
    platform = np.concatenate([rng.uniform(bounds[:2], bounds[2:], size=(n, 2)), rng.uniform(0.05, 1.15, size=(n, 1))], axis=-1)
    xy = platform[:, None, :2] + rng.uniform(-spread, spread, size=(n, 4, 2))
    bases = np.concatenate([xy, rng.uniform(-np.pi, np.pi, size=(n, 4, 1))], axis=-1)
    return bases, platform

if __name__ == "__main__":
    main()
