"""Benchmark of mcdpr_ompl.sampling: time to first solution and final min µ per planner.

Scenes (4 m x 4 m floor, default robot, platform z = 0.75 m, tall pillars (x, y, radius)):
  open    : platform (1, 2) -> (3, 2), no obstacle (a direct joint motion is valid)
  gate    : same, pillars (2, 1, 0.15), (2, 3, 0.15), (3.2, 3.3, 0.15): the bases must narrow
            their formation to pass between two pillars
  pillars : same, pillars (2, 2, 0.2), (1.3, 3.2, 0.15), (2.8, 0.8, 0.15): a pillar on the
            straight platform line (narrow passage in the 15-D space)
Validity: the project's CollisionChecker (pillars 2 m tall: they block bases, cables and the
platform) and µ > 0 (mcdpr_ompl.statics).

    python tools/bench_sampling.py --planners RRTConnect,RRTstar --time-limit 5 --seeds 5
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from mcdpr_ompl import sampling as S
from mcdpr_ompl.options import OmplOptions
from mcdpr_ompl.geometry import CollisionChecker
from mcdpr_ompl.robot import Robot
from mcdpr_ompl.statics import capacity_margin

ROBOT = Robot()
BOUNDS = (0.0, 0.0, 4.0, 4.0)
SQUARE = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
YAWS = np.array([math.pi / 4, -math.pi / 4, math.pi / 4, -math.pi / 4])
SCENES = {
    "open": [],
    "gate": [(2.0, 1.0, 0.15), (2.0, 3.0, 0.15), (3.2, 3.3, 0.15)],
    "pillars": [(2.0, 2.0, 0.2), (1.3, 3.2, 0.15), (2.8, 0.8, 0.15)],
}


def make_problem(pillars, start_p=(1.0, 2.0, 0.75), goal_p=(3.0, 2.0, 0.75)):
    pil = np.asarray(pillars, dtype=float).reshape(-1, 3)

    def mu_batch(bases, platform):
        return np.asarray(capacity_margin(bases, platform, ROBOT), dtype=float).reshape(-1)

    # the project's own collision rules (tall pillars: they block bases, cables and the platform)
    checker = CollisionChecker(BOUNDS, pil[:, :2], pil[:, 2], np.full(len(pil), 2.0), ROBOT)

    def valid_batch(bases, platform):
        return (checker.violations(bases, platform) == 0) & (mu_batch(bases, platform) > 0.0)

    start_p = np.asarray(start_p, dtype=float)
    goal_p = np.asarray(goal_p, dtype=float)
    start_b = np.zeros((4, 3))
    start_b[:, :2] = start_p[:2] + 0.7 * SQUARE
    start_b[:, 2] = YAWS

    def sampler(rng, n):
        s = rng.uniform(0.55, 0.95, size=(n, 1, 1))
        b = np.zeros((n, 4, 3))
        b[:, :, :2] = goal_p[:2] + s * SQUARE[None] + rng.normal(0.0, 0.05, size=(n, 4, 2))
        b[:, :, 2] = YAWS + rng.normal(0.0, 0.2, size=(n, 4))
        return b[valid_batch(b, np.broadcast_to(goal_p, (n, 3)))]

    return S.SegmentProblem(robot=ROBOT, bounds=BOUNDS, start_bases=start_b, start_platform=start_p,
                            goal_platform=goal_p, z_range=(0.3, 1.0), valid_batch=valid_batch,
                            mu_batch=mu_batch, goal_bases_sampler=sampler)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--planners", default=",".join(S.PLANNERS))
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--objective", default="mu", choices=S.OBJECTIVES)
    ap.add_argument("--base-model", default="reeds-shepp", choices=S.BASE_MODELS)
    args = ap.parse_args()
    print(f"time_limit {args.time_limit} s, {args.seeds} seeds, objective {args.objective}, {args.base_model}")
    print(f"{'scene':8s} {'planner':16s} solved  t_first med/max [s]  first µ  final µ med/min [N]  length [m]  wall [s]")
    for scene in args.scenes.split(","):
        problem = make_problem(SCENES[scene])
        for planner in args.planners.split(","):
            rows = []
            for seed in range(args.seeds):
                t0 = time.perf_counter()
                opts = OmplOptions(planner=planner, time_limit=args.time_limit, iterations=None, improve_rounds=None,
                                   objective=args.objective, base_model=args.base_model)
                r = S.plan_segment(problem, opts, seed=seed)
                if not r.solved:
                    rows.append([math.nan] * 5)
                    continue
                st = r.stats
                rows.append([st["time_to_first_solution_s"], st["best_cost"][0][1], st["mu_min"],
                             st["path_length"], time.perf_counter() - t0])
            a = np.array(rows)
            ok = np.isfinite(a[:, 0])
            if ok.any():
                g = a[ok]
                print(f"{scene:8s} {planner:16s} {ok.sum()}/{len(a)}    {np.median(g[:, 0]):6.3f} / {g[:, 0].max():6.3f}"
                      f"      {np.median(g[:, 1]):5.2f}    {np.median(g[:, 2]):5.2f} / {g[:, 2].min():5.2f}"
                      f"        {np.median(g[:, 3]):5.2f}     {np.median(g[:, 4]):5.2f}", flush=True)
            else:
                print(f"{scene:8s} {planner:16s} 0/{len(a)}", flush=True)


if __name__ == "__main__":
    main()
