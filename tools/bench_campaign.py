"""Campaign throughput: the same iteration-bounded campaign serially, on a 2-worker local pool and
on a local Dask cluster of 2 worker processes, side by side in one run.

Usage::

    python tools/bench_campaign.py [--runs 10] [--iterations 2000] [--repeats 1] [--no-dask]

The campaign: ``ompl:RRTConnect`` on ``scenes/open_floor.toml`` and ``scenes/paper_fig4.toml``,
``--runs`` seeded runs each (20 runs by default), every solve ended by its iteration budget. The
wall clock covers the whole :func:`mcdpr_ompl.compare.run_comparison` call (for the pool and the
cluster: starting the worker processes, each importing the package once; the Dask cluster itself is
started before the clock). Every configuration must give the serial figures (times aside): the
benchmark says so or fails. Prints a markdown table: wall time (median over ``--repeats``), runs
per minute and the speed-up over serial.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
import time
from pathlib import Path

from mcdpr_ompl.compare import run_comparison

ROOT = Path(__file__).resolve().parents[1]
SCENES = [ROOT / "scenes" / "open_floor.toml", ROOT / "scenes" / "paper_fig4.toml"]
TIMES = ("time_s", "first_solution_s")


def figures(res):
    return [repr({k: v for k, v in dataclasses.asdict(r).items() if k not in TIMES}) for r in res.rows]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=10, help="seeded runs per scene (default 10: 20 runs)")
    ap.add_argument("--iterations", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=1, help="times each configuration runs (median)")
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args(argv)
    camp = dict(planners=["ompl:RRTConnect"], runs=args.runs, iterations=args.iterations, time_limit=120.0, seed=0)
    configs = [("serial (1 process)", {}), ("--workers 2", {"workers": 2})]
    cluster = None
    if not args.no_dask:
        from distributed import LocalCluster
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
        configs.append(("--dask (LocalCluster, 2 processes)", {"dask": cluster.scheduler_address}))
    times: dict[str, list[float]] = {name: [] for name, _ in configs}
    ref = None
    try:
        for _ in range(args.repeats):
            for name, kw in configs:
                with tempfile.TemporaryDirectory() as d:
                    t0 = time.perf_counter()
                    res = run_comparison(SCENES, **camp, store=Path(d) / "runs.jsonl", **kw)
                    times[name].append(time.perf_counter() - t0)
                f = figures(res)
                if ref is None:
                    ref = f
                elif f != ref:
                    print(f"error: {name} gave other figures than serial", file=sys.stderr)
                    return 1
                print(f"{name}: {times[name][-1]:.1f} s", file=sys.stderr, flush=True)
    finally:
        if cluster is not None:
            cluster.close()
    n = len(ref)
    base = statistics.median(times[configs[0][0]])
    print(f"| campaign ({n} runs) | wall time [s] | runs / min | speed-up |")
    print("|---|---|---|---|")
    for name, _ in configs:
        t = statistics.median(times[name])
        print(f"| {name} | {t:.1f} | {60 * n / t:.1f} | {base / t:.2f}× |")
    print(f"\nRRTConnect on open_floor and paper_fig4, {args.runs} seeds each, {args.iterations} iterations per "
          f"sub-problem; median of {args.repeats} repeat(s); identical figures in every configuration.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
