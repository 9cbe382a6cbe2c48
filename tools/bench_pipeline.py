"""Benchmark of the whole planning pipeline (a benchmark, not a test).

    python tools/bench_pipeline.py [--repeats 5] [--ompl-seeds 3]

Prints markdown tables:

1. the paper's case study (``scenes/paper_fig4.toml``) with the greedy planner: whole pipeline
   (both stages, smoothing, validation, plan file written; Python start-up and imports excluded),
   median and spread of ``--repeats`` runs, stage breakdown, and the ratio to the paper's MATLAB
   time (109.9 min + 15.92 min); the defaults also with the compiled kernels off
   (``mcdpr_ompl._kernels.ENABLED = False``: numpy and plain Python only), the runs of both
   interleaved, and whether both give the same plan;
2. scaling with the number of way-points (open floor, a zig-zag of k way-points);
3. the sampling planner on the same case study (time to a verified plan, µ min), per seed;
4. reproducibility: two runs with the same seed give byte-identical plan files (``--no-timings``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mcdpr_ompl import _kernels  # noqa: E402
from mcdpr_ompl.errors import PlanningFailed  # noqa: E402
from mcdpr_ompl.pipeline import PlanOptions, plan_scene  # noqa: E402
from mcdpr_ompl.plan import plan_to_json, write_plan  # noqa: E402
from mcdpr_ompl.scene import load_scene, parse_scene  # noqa: E402

PAPER_MIN = 109.9 + 15.92


def _run(scene, opts, out: Path):
    t0 = time.perf_counter()
    plan = plan_scene(scene, opts)
    write_plan(out, plan)
    return time.perf_counter() - t0, plan


def _same(a, b) -> bool:
    """Two plans with the same segments and samples (to 1e-9; timings differ)."""
    import numpy as np

    sa, sb = a.samples, b.samples
    return (len(a.segments) == len(b.segments) and sa.bases.shape == sb.bases.shape
            and np.allclose(sa.bases, sb.bases, atol=1e-9, rtol=0)
            and np.allclose(sa.platform, sb.platform, atol=1e-9, rtol=0))


def zigzag_scene(k: int) -> str:
    wps = []
    for i in range(k):
        x = 1.5 + 0.9 * i
        y = 2.0 if i % 2 == 0 else 2.8
        wps.append(f"[[waypoints]]\nposition = [{x:.2f}, {y:.2f}, 0.8]\n")
    return f'name = "zigzag-{k}"\n[floor]\nbounds = [0.0, 0.0, {3.0 + 0.9 * k:.2f}, 5.0]\n' + "\n".join(wps)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--ompl-seeds", type=int, default=3)
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp())
    paper = load_scene(ROOT / "scenes" / "paper_fig4.toml")

    # 1. paper case study, greedy: the defaults (µ as the objective, post-optimisation, 3 cm clearance) and
    # the paper's behaviour (--first-solution --no-optimise --clearance 0)
    variants = (("defaults: µ as the objective, post-optimisation, 3 cm clearance", {}),
                ("--first-solution --no-optimise --clearance 0",
                 dict(margin={"enabled": False}, optimise={"enabled": False}, clearance=0.0)))
    for n, (label, over) in enumerate(variants):
        times, plan, plain, plain_plan = [], None, [], None
        for _ in range(args.repeats):
            t, plan = _run(paper, PlanOptions(seed=0, **over), tmp / "p.json")
            times.append(t)
            if n == 0:              # interleaved: the same run without the compiled kernels
                _kernels.ENABLED = False
                try:
                    t, plain_plan = _run(paper, PlanOptions(seed=0, **over), tmp / "q.json")
                finally:
                    _kernels.ENABLED = True
                plain.append(t)
        med = statistics.median(times)
        st = plan.stats.stage_time_s
        print(f"### Greedy planner on `scenes/paper_fig4.toml` ({label})\n")
        print("| quantity | value |\n|---|---|")
        print(f"| whole pipeline, median of {args.repeats} | {med:.3f} s (min {min(times):.3f}, max {max(times):.3f}) |")
        for k, v in st.items():
            print(f"| stage: {k.replace('_', ' ')} (last run) | {v:.3f} s |")
        print(f"| samples | {plan.stats.n_samples} |")
        print(f"| µ min / mean along the path | {plan.stats.mu_min:.2f} N / {plan.stats.mu_mean:.2f} N |")
        print(f"| paper (MATLAB): 109.9 min + 15.92 min | {PAPER_MIN * 60:.0f} s |")
        print(f"| speed-up over the paper | {PAPER_MIN * 60 / med:,.0f}x |")
        if plain:
            same = _same(plan, plain_plan)
            print(f"| the same without the compiled kernels (numpy only), median of {args.repeats} | "
                  f"{statistics.median(plain):.3f} s (min {min(plain):.3f}, max {max(plain):.3f}); "
                  f"same plan (samples to 1e-9): {same} |")
        print()

    # 2. scaling with way-points
    print("### Scaling with the number of way-points (open floor zig-zag, greedy, default options)\n")
    print("| way-points | segments | median time [s] | time per segment [s] |\n|---|---|---|---|")
    for k in (2, 4, 8, 16):
        scene = parse_scene(zigzag_scene(k))
        ts = []
        for _ in range(max(1, args.repeats // 2)):
            try:
                t, _ = _run(scene, PlanOptions(seed=0), tmp / "z.json")
            except PlanningFailed as exc:
                print(f"| {k} | failed: {exc} | | |")
                break
            ts.append(t)
        if ts:
            m = statistics.median(ts)
            print(f"| {k} | {k - 1} | {m:.3f} | {m / (k - 1):.3f} |")
    print()

    # 3. sampling planner on the case study
    print("### Sampling planner (OMPL RRTConnect) on `scenes/paper_fig4.toml`\n")
    print("| seed | verified plan in [s] | time to first solution per segment [s] | µ min [N] |\n|---|---|---|---|")
    for seed in range(args.ompl_seeds):
        try:
            t, p = _run(paper, PlanOptions(planner="ompl", seed=seed), tmp / "o.json")
        except PlanningFailed as exc:
            print(f"| {seed} | failed: {exc.reason} | | |")
            continue
        ttf = ", ".join(f"{s.history.time_to_first_solution_s:.2f}" for s in p.segments)
        print(f"| {seed} | {t:.2f} | {ttf} | {p.stats.mu_min:.2f} |")
    print()

    # 4. reproducibility
    a = plan_to_json(plan_scene(paper, PlanOptions(seed=3, timings=False)))
    b = plan_to_json(plan_scene(paper, PlanOptions(seed=3, timings=False)))
    print(f"Same scene, parameters and seed, timings left out: byte-identical plan files: {a == b}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())
