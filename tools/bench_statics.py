#!/usr/bin/env python
"""Benchmark of the capacity margin µ: configurations per second on one core, and pycapacity.

Times :func:`mcdpr_ompl.statics.capacity_margin` on seeded random poses for batches of 1, 10, 100,
1 000, 10 000 and 1 000 000 configurations (median over repeats, input checking included; batches of
up to ``statics.SMALL_BATCH`` poses go to the compiled kernel of ``mcdpr_ompl._kernels``, and for
those sizes the numpy path is timed beside it, forced by setting that limit to 0), and, side by
side in the same run, the pycapacity route on a smaller batch: per pose,
``pycapacity.algorithms.hyper_plane_shift_method(W, t_min, c)`` on the same tipping-capped
tension box (W and the caps computed beforehand, batched, and not timed), then the H-rep
``H f <= d`` shifted by the Required Wrench Set vertices, µ = min(d - H f_v). Both routes give
the same µ (the maximum difference is printed). Prints a markdown table ready for the README.

Usage::

    python tools/bench_statics.py [--repeats 7] [--pycapacity-batch 2000] [--cpu 0]

Numerical libraries are limited to one thread before numpy is imported; ``--cpu`` also pins the
process to one core.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import itertools  # noqa: E402
import platform as _platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import mcdpr_ompl.statics as statics  # noqa: E402
from mcdpr_ompl.robot import Robot  # noqa: E402
from mcdpr_ompl.statics import (  # noqa: E402
    cable_vectors,
    capacity_margin,
    capacity_margin_one,
    tension_caps_from_tipping,
)

SQUARE = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def random_poses(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n poses: bases on a perturbed square of half-side 0.4..2 m around the platform, random yaws.

    Returns bases (n, 4, 3) and platform (n, 3); about half of them are feasible (µ > 0).
    """
    p = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(0.3, 1.1, n)])
    scale = rng.uniform(0.4, 2.0, (n, 1, 1))
    b = np.empty((n, 4, 3))
    b[..., :2] = p[:, None, :2] + scale * (SQUARE + rng.normal(0.0, 0.2, (n, 4, 2)))
    b[..., 2] = rng.uniform(-np.pi, np.pi, (n, 4))
    return b, p


def median_time(func, number: int, repeats: int) -> tuple[float, float]:
    """Median over ``repeats`` of the mean wall time and of the mean CPU time of ``number`` calls [s].

    The CPU time (of this process) is what the calls cost on one core; the wall time also counts
    the time the process waited for a core on a shared machine.
    """
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(number):
            func()
        wall.append((time.perf_counter() - t0) / number)
        cpu.append((time.process_time() - c0) / number)
    return statistics.median(wall), statistics.median(cpu)


def rws_vertices(robot: Robot) -> np.ndarray:
    f0 = np.array([0.0, 0.0, robot.platform_weight])
    half = np.array(robot.rws_half_width)
    return np.array([f0 + np.array(s) * half for s in itertools.product((-1.0, 1.0), repeat=3)])


def pycapacity_mu(W: np.ndarray, caps: np.ndarray, robot: Robot, vertices: np.ndarray) -> np.ndarray:
    """µ by pycapacity's hyperplane shifting method, one pose at a time. W (n, 3, 4), caps (n, 4)."""
    from pycapacity.algorithms import hyper_plane_shift_method

    tmin = np.full(4, robot.tension_min)
    out = np.empty(len(W))
    for i in range(len(W)):
        H, d = hyper_plane_shift_method(W[i], tmin, caps[i])
        out[i] = (np.asarray(d).reshape(-1, 1) - np.asarray(H) @ vertices.T).min()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=7, help="repeats per measurement (median)")
    ap.add_argument("--pycapacity-batch", type=int, default=2000, help="poses for the pycapacity route")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 10, 100, 1_000, 10_000, 1_000_000])
    ap.add_argument("--seed", type=int, default=2019)
    ap.add_argument("--cpu", type=int, default=None, help="pin the process to this core")
    args = ap.parse_args(argv)
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})

    robot = Robot()
    rng = np.random.default_rng(args.seed)
    rows = []
    rate = {}
    for n in args.sizes:
        b, p = random_poses(rng, n)
        if n == 1:
            b, p = b[0], p[0]
            one = (b.tolist(), p.tolist())
        number = max(1, min(2000, int(20_000 / n)))
        capacity_margin(b, p, robot)                         # warm-up
        wall, cpu = median_time(lambda: capacity_margin(b, p, robot), number, args.repeats)
        rate[n] = n / wall
        small = 1 < n <= statics.SMALL_BATCH
        rows.append((f"`capacity_margin`, batch of {n:,}" + (" (compiled kernel)" if small else ""), n, wall, cpu))
        if small:
            limit, statics.SMALL_BATCH = statics.SMALL_BATCH, 0
            try:
                wall, cpu = median_time(lambda: capacity_margin(b, p, robot), number, args.repeats)
            finally:
                statics.SMALL_BATCH = limit
            rows.append((f"`capacity_margin`, batch of {n:,} (numpy path)", n, wall, cpu))
    if 1 in args.sizes:
        wall, cpu = median_time(lambda: capacity_margin_one(*one, robot), 2000, args.repeats)
        rows.append(("`capacity_margin_one` (same pose, no input checks)", 1, wall, cpu))

    # pycapacity route on the same kind of poses and the same tension box
    m = args.pycapacity_batch
    b, p = random_poses(rng, m)
    W = np.swapaxes(cable_vectors(b, p, robot)[0], -1, -2)    # (m, 3, 4)
    caps = tension_caps_from_tipping(b, p, robot)
    vertices = rws_vertices(robot)
    pycapacity_mu(W[:10], caps[:10], robot, vertices)        # warm-up (imports)
    wall, cpu = median_time(lambda: pycapacity_mu(W, caps, robot, vertices), 1, max(3, args.repeats // 2))
    py_rate = m / wall
    rows.append((f"pycapacity `hyper_plane_shift_method` + RWS shift, per pose, {m:,} poses", m, wall, cpu))
    mu_py = pycapacity_mu(W, caps, robot, vertices)
    mu_us = capacity_margin(b, p, robot)
    ok = caps.min(axis=1) > robot.tension_min
    diff = float(np.abs(mu_py[ok] - mu_us[ok]).max())

    from importlib.metadata import version

    print(f"numpy {np.__version__}, pycapacity {version('pycapacity')}, Python {_platform.python_version()}, "
          f"{_cpu_name()}, load average {os.getloadavg()[0]:.2f}; median of {args.repeats} repeats, "
          "one thread")
    print()
    print("| route | configurations per call | wall time per call | configurations / s (wall) "
          "| configurations / CPU-s |")
    print("|---|---:|---:|---:|---:|")
    for name, n, wall, cpu in rows:
        tt = f"{wall * 1e6:,.1f} µs" if wall < 1e-2 else f"{wall * 1e3:,.1f} ms"
        print(f"| {name} | {n:,} | {tt} | {n / wall:,.0f} | {n / cpu:,.0f} |")
    print()
    for n in args.sizes:
        print(f"- batch of {n:,}: {rate[n] / py_rate:,.0f}x the configurations per second of the pycapacity route")
    print(f"- same µ: max |µ - µ_pycapacity| = {diff:.1e} N over {int(ok.sum())} poses "
          f"({int((mu_us > 0).sum())} with µ > 0)")
    return 0


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return _platform.machine()


if __name__ == "__main__":
    raise SystemExit(main())
