"""Quality of the plans (a benchmark, not a test): valid is not good.

    python tools/bench_quality.py [--scenes paper_fig4,open_floor,...] [--seeds 1,2,3] [--iterations N]
                                  [--ompl-planner NAME] [--objective mu|length|mu+length] [--no-optimise]
                                  [--segment-floors] [--first-solution] [--clearance M] [--base-tries N]

Plans every scene with the greedy planner (deterministic, seed 0) and the sampling planner
(RRTConnect, default budget unless ``--iterations``), one run per seed, and prints one markdown row
per run with the figures of :mod:`mcdpr_ompl.quality`: µ min against the scene's µ bound, drive
reversals, platform detour, task duration, the smallest clearances and the planning time. The
bound is computed once per scene.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mcdpr_ompl import PlanOptions, PlanningFailed, load_scene, plan_scene  # noqa: E402
from mcdpr_ompl.cli import exit_process  # noqa: E402
from mcdpr_ompl.quality import mu_bound, plan_quality  # noqa: E402

SCENES = ("paper_fig4", "open_floor", "narrow_gap", "warehouse_posts", "custom_robot", "pick_and_carry")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--seeds", default="1,2,3", help="seeds of the sampling planner")
    ap.add_argument("--planners", default="greedy,ompl")
    ap.add_argument("--iterations", type=int, default=None, help="sampling planner: iterations per sub-problem")
    ap.add_argument("--base-tries", type=float, default=None,
                    help="partial shortcuts per sample of the assembled plan (default 2; 0: none)")
    ap.add_argument("--ompl-planner", default=None, help="sampling planner: the OMPL planner (default RRTConnect)")
    ap.add_argument("--objective", choices=("mu", "length", "mu+length"), default=None,
                    help="sampling planner: the optimisation objective (default mu; the planner column names it)")
    ap.add_argument("--no-optimise", action="store_true", help="the planners' raw segments (no post-optimisation)")
    ap.add_argument("--segment-floors", action="store_true",
                    help="every segment keeps its own smallest µ (no second pass down to the plan's)")
    ap.add_argument("--first-solution", action="store_true",
                    help="the first valid plan (µ > mu_min only, no raised thresholds): with --no-optimise and "
                         "--clearance 0, the plans of the first version")
    ap.add_argument("--clearance", type=float, default=None, help="required clearance [m] (default: 3 cm where kept)")
    args = ap.parse_args(argv)
    print("| scene | planner | seed | µ min [N] | µ bound [N] | µ min / bound | µ p5 [N] | reversals | detour | "
          "in-place turning [rad] | task duration [s] | base–obstacle [m] | base–base [m] | cable–obstacle [m] | "
          "planning [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in args.scenes.split(","):
        path = ROOT / "scenes" / f"{name}.toml"
        scene = load_scene(path)
        bound = mu_bound(scene)
        runs = []
        for planner in args.planners.split(","):
            seeds = [0] if planner == "greedy" else [int(s) for s in args.seeds.split(",")]
            runs += [(planner, s) for s in seeds]
        for planner, seed in runs:
            ompl = {"iterations": args.iterations} if args.iterations else {}
            if args.ompl_planner:
                ompl["planner"] = args.ompl_planner
            if args.objective:
                ompl["objective"] = args.objective
            extra = {} if args.clearance is None else {"clearance": args.clearance, "clearance_required": True}
            opts = PlanOptions.from_scene(scene, planner=planner, seed=seed, ompl=ompl,
                                          optimise={"enabled": not args.no_optimise, "plan_floor": not args.segment_floors,
                                                    **({} if args.base_tries is None else {"base_tries": args.base_tries})},
                                          margin={"enabled": not args.first_solution}, **extra)
            label = opts.label + (f" ({args.objective})" if args.objective and planner != "greedy" else "")
            t0 = time.perf_counter()
            try:
                plan = plan_scene(scene, opts)
            except PlanningFailed as exc:
                print(f"| {scene.name} | {label} | {seed} | failed: segment {exc.segment}, {exc.reason} |" + " |" * 11)
                continue
            dt = time.perf_counter() - t0
            q = plan_quality(plan, scene, bound=bound)
            print(f"| {scene.name} | {label} | {seed} | {q.mu_min:.2f} | {bound:.2f} | {q.mu_min_fraction:.0%} | "
                  f"{q.mu_p5:.2f} | {q.drive_reversals} | {q.platform_detour:.2f} | {q.in_place_turning:.1f} | {q.task_duration:.0f} | "
                  f"{q.clearance_base_obstacle:.3f} | {q.clearance_base_base:.3f} | {q.clearance_cable_obstacle:.3f} | "
                  f"{dt:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    # as the mcdpr command ends: no nanobind "leaked instance" report after BITstar
    exit_process(main())
