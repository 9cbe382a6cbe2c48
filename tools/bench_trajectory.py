"""Task duration of the paper's case study under the default motion limits, and with each limit halved.

    python tools/bench_trajectory.py [--plan PLAN.json]

Plans ``scenes/paper_fig4.toml`` with the greedy planner (unless a plan file is given), times it with
:func:`mcdpr_ompl.trajectory.time_parameterise` and prints a markdown table; then a second table of
the dynamic-margin floor: the same plan and the greedy first-solution plan (``--first-solution
--no-optimise``) timed with no floor, the default floor (half the plan's µ min) and 90 % of its µ min;
then (``--payload KG``, default 1) the case study planned with that payload from its pick to its place.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mcdpr_ompl.errors import PlanningFailed  # noqa: E402
from mcdpr_ompl.pipeline import PlanOptions, plan_scene  # noqa: E402
from mcdpr_ompl.plan import read_plan  # noqa: E402
from mcdpr_ompl.scene import load_scene, parse_scene  # noqa: E402
from mcdpr_ompl.trajectory import check_trajectory, time_parameterise  # noqa: E402

LIMITS = ("base_speed_max", "base_accel_max", "base_yaw_rate_max", "winch_speed_max",
          "platform_speed_max", "platform_accel_max")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plan")
    ap.add_argument("--dwell", type=float, default=0.0)
    ap.add_argument("--payload", type=float, default=1.0, help="kg picked up at the case study's pick (0: skip)")
    args = ap.parse_args(argv)
    plan = read_plan(args.plan) if args.plan else plan_scene(load_scene(ROOT / "scenes" / "paper_fig4.toml"),
                                                             PlanOptions(seed=0))
    robot = plan.robot
    t0 = time.perf_counter()
    base = time_parameterise(plan, robot, dwell=args.dwell)
    t_param = time.perf_counter() - t0
    assert not check_trajectory(base, robot), check_trajectory(base, robot)
    print(f"{plan.scene}: {plan.stats.n_samples} samples, time parameterisation {t_param:.2f} s\n")
    print("| limits | value | task duration [s] | change |\n|---|---|---:|---:|")
    print(f"| defaults | | {base.duration:.1f} | |")
    for name in LIMITS:
        r = replace(robot, **{name: getattr(robot, name) / 2})
        tr = time_parameterise(plan, r, dwell=args.dwell)
        problems = check_trajectory(tr, r)
        if problems:
            print(f"| {name} halved | | check failed: {problems[0]} | |")
            continue
        print(f"| `{name}` halved | {getattr(r, name):.3g} | {tr.duration:.1f} | {100 * (tr.duration / base.duration - 1):+.0f} % |")
    plans = [("default plan", plan)]
    if not args.plan:
        first = plan_scene(load_scene(ROOT / "scenes" / "paper_fig4.toml"),
                           PlanOptions(seed=0, margin={"enabled": False}, optimise={"enabled": False}))
        plans.append(("`--first-solution --no-optimise`", first))
    print("\n| plan | µ min [N] | dynamic floor | floor [N] | task duration [s] | dynamic µ min [N] |")
    print("|---|---:|---|---:|---:|---:|")
    for label, pl in plans:
        mu_min = float(pl.samples.mu.min())
        for what, floor in (("none", -math.inf), ("default (½ µ min)", None), ("0.9 µ min", 0.9 * mu_min)):
            tr = time_parameterise(pl, pl.robot, dwell=args.dwell, mu_dyn_min=floor)
            assert not check_trajectory(tr, pl.robot), check_trajectory(tr, pl.robot)
            f = "–" if not math.isfinite(tr.mu_dyn_min) else f"{tr.mu_dyn_min:.2f}"
            print(f"| {label} | {mu_min:.2f} | {what} | {f} | {tr.duration:.1f} | {tr.mu_dyn.min():.2f} |")
    if args.payload > 0 and not args.plan:
        text = (ROOT / "scenes" / "paper_fig4.toml").read_text()
        at = text.index('task = "pick"') + len('task = "pick"')
        scene = parse_scene(text[:at] + f"\npayload = {args.payload!r}" + text[at:], "paper_fig4 + payload")
        t0 = time.perf_counter()
        try:
            loaded = plan_scene(scene, PlanOptions.from_scene(scene, seed=0))
        except PlanningFailed as exc:
            print(f"\ncase study with a {args.payload:g} kg payload from its pick to its place: no plan "
                  f"({time.perf_counter() - t0:.1f} s): {exc}")
            return 0
        t_plan = time.perf_counter() - t0
        masses = ", ".join(f"{r.details['platform_mass']:g}" for r in loaded.segments)
        print(f"\ncase study with a {args.payload:g} kg payload from its pick to its place: planned in {t_plan:.1f} s, "
              f"µ min {loaded.stats.mu_min:.2f} N, platform mass per segment [kg]: {masses}\n")
        print("| plan | dynamic floor | task duration [s] | dynamic µ min [N] |\n|---|---|---:|---:|")
        for what, floor in (("none", -math.inf), ("default (½ µ min)", None)):
            tr = time_parameterise(loaded, loaded.robot, dwell=args.dwell, mu_dyn_min=floor)
            assert not check_trajectory(tr, loaded.robot), check_trajectory(tr, loaded.robot)
            print(f"| {args.payload:g} kg payload | {what} | {tr.duration:.1f} | {tr.mu_dyn.min():.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
