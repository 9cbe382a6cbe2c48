"""Planner benchmark: the shipped scenes, and a scaling study on random scenes.

1. **Full benchmark** (:func:`mcdpr_ompl.compare.run_comparison`): every scene of ``scenes/``
   (or ``--scenes``), planners ``greedy``, ``ompl:RRTConnect`` and ``ompl:RRTstar`` (or
   ``--planners``), ``--runs`` seeded runs of each sampling planner (greedy once: it is
   deterministic). Prints the markdown table; ``--out DIR`` also writes CSV, JSON, markdown and
   the OMPL benchmark logs.
2. **Scaling study** (``tools/random_scene.py`` scenes on a fixed ``--floor`` W x D floor):
   planning time and success against the number of obstacles (way-points fixed at
   ``--fixed-waypoints``) and against the number of way-points (obstacles fixed at
   ``--fixed-obstacles``), ``--scenes-per-setting`` random scenes per setting, one run per
   scene and planner (seeded by the scene's seed). Prints a markdown table.

Budgets of the sampling planners: ``--iterations`` per sub-problem and ``--time-limit`` [s] per
segment (defaults: ``mcdpr_ompl.OmplOptions``).
Runs are serial, in this process; times are wall clock on this machine.

Usage::

    python tools/bench_planners.py [--runs 5] [--time-limit 10] [--iterations N] [--planners greedy ompl:RRTConnect]
                                   [--scenes scenes/*.toml] [--out DIR] [--no-full] [--no-scaling]
                                   [--obstacles 0 2 4 6] [--waypoints 2 3 4 5] [--scenes-per-setting 5]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from mcdpr_ompl.random_scene import generate  # noqa: E402

from mcdpr_ompl.compare import run_comparison  # noqa: E402
from mcdpr_ompl.errors import InputError  # noqa: E402
from mcdpr_ompl.options import OmplOptions  # noqa: E402
from mcdpr_ompl.scene import parse_scene  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FULL_PLANNERS = ("greedy", "ompl:RRTConnect", "ompl:RRTstar")
SCALING_PLANNERS = ("greedy", "ompl:RRTConnect")


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _progress(done, total, r):
    what = f"µ min {r.mu_min:.2f} N" if r.success else f"{r.outcome}: {r.failure_reason[:80]}"
    _log(f"  [{done}/{total}] {r.scene} {r.planner} seed {r.seed}: {r.time_s:.2f} s, {what}")


def full_benchmark(args) -> str:
    scenes = args.scenes or sorted(str(p) for p in (ROOT / "scenes").glob("*.toml"))
    t0 = time.perf_counter()
    res = run_comparison(scenes, args.planners or FULL_PLANNERS, args.runs, args.time_limit, args.iterations,
                         args.seed, _progress)
    _log(f"full benchmark: {time.perf_counter() - t0:.1f} s")
    if args.out:
        out = Path(args.out)
        (out / "ompl").mkdir(parents=True, exist_ok=True)
        res.write_csv(out / "comparison.csv")
        res.write_json(out / "comparison.json")
        res.write_markdown(out / "comparison.md")
        res.write_ompl_logs(out / "ompl")
    return res.markdown_table()


def _scaling_setting(n_obst: int, n_wp: int, args, planners) -> list:
    rows = []
    for k in range(args.scenes_per_setting):
        seed = args.seed + 1000 * n_obst + 100 * n_wp + k
        sc = parse_scene(generate(seed, n_obst, n_wp, size=tuple(args.floor)), f"<random seed {seed}>")
        # one run per scene and planner, seeded by the scene's seed
        rows += run_comparison([sc], planners, 1, args.time_limit, args.iterations, seed, _progress).rows
    return rows


def _fmt(x: float) -> str:
    return "–" if math.isnan(x) else f"{x:.2f}"


def scaling_study(args) -> str:
    planners = args.scaling_planners or SCALING_PLANNERS
    settings = [("obstacles", n, args.fixed_waypoints) for n in args.obstacles]
    settings += [("way-points", args.fixed_obstacles, n) for n in args.waypoints]
    lines = ["| varied | obstacles | way-points | planner | scenes | success | time median [s] | time IQR [s] | "
             "time median, solved [s] | segments solved |", "|" + "---|" * 10]
    t0 = time.perf_counter()
    for varied, n_obst, n_wp in settings:
        rows = _scaling_setting(n_obst, n_wp, args, planners)
        for p in planners:
            rs = [r for r in rows if r.planner == p]
            t = np.array([r.time_s for r in rs])
            ts = np.array([r.time_s for r in rs if r.success])
            seg = sum(r.segments_solved for r in rs) / max(1, sum(r.segments for r in rs))
            lines.append(f"| {varied} | {n_obst} | {n_wp} | {p} | {len(rs)} | {sum(r.success for r in rs)}/{len(rs)} | "
                         f"{np.median(t):.2f} | {np.percentile(t, 25):.2f}–{np.percentile(t, 75):.2f} | "
                         f"{_fmt(float(np.median(ts)) if ts.size else math.nan)} | {100 * seg:.0f} % |")
    _log(f"scaling study: {time.perf_counter() - t0:.1f} s")
    it = args.iterations if args.iterations is not None else OmplOptions.iterations
    tl = args.time_limit if args.time_limit is not None else OmplOptions.time_limit
    budget = f"{it} iterations per sub-problem, {tl:g} s per segment"
    lines += ["", f"Random scenes (tools/random_scene.py) on a {args.floor[0]:g} m x {args.floor[1]:g} m floor, "
                  f"{args.scenes_per_setting} scenes per setting, one run per scene and planner; sampling budget: "
                  f"{budget}. Segments solved: share of all way-point pairs planned (before a failure)."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="seeded runs per sampling planner and scene (default 5)")
    ap.add_argument("--time-limit", type=float, default=None, help="time limit per segment of the sampling planners [s]")
    ap.add_argument("--iterations", type=int, default=None, help="iteration budget per sub-problem of the sampling planners")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--planners", nargs="+", help=f"planner specs of the full benchmark (default {' '.join(FULL_PLANNERS)})")
    ap.add_argument("--scenes", nargs="+", help="scene files (default: scenes/*.toml)")
    ap.add_argument("--out", help="folder for CSV / JSON / markdown / OMPL logs of the full benchmark")
    ap.add_argument("--no-full", action="store_true", help="skip the full benchmark")
    ap.add_argument("--no-scaling", action="store_true", help="skip the scaling study")
    ap.add_argument("--scaling-planners", nargs="+", help=f"planner specs of the scaling study "
                                                          f"(default {' '.join(SCALING_PLANNERS)})")
    ap.add_argument("--obstacles", type=int, nargs="+", default=[0, 2, 4, 6], help="obstacle counts (scaling)")
    ap.add_argument("--waypoints", type=int, nargs="+", default=[2, 3, 4, 5], help="way-point counts (scaling)")
    ap.add_argument("--fixed-waypoints", type=int, default=3, help="way-points while obstacles vary (default 3)")
    ap.add_argument("--fixed-obstacles", type=int, default=2, help="obstacles while way-points vary (default 2)")
    ap.add_argument("--scenes-per-setting", type=int, default=5)
    ap.add_argument("--floor", type=float, nargs=2, default=[5.0, 5.0], metavar=("W", "D"),
                    help="floor of the random scenes [m] (default 5 5)")
    args = ap.parse_args(argv)
    try:
        if not args.no_full:
            print("## Planners on the shipped scenes\n")
            print(full_benchmark(args))
        if not args.no_scaling:
            print("## Scaling with obstacles and way-points (random scenes)\n")
            print(scaling_study(args))
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
