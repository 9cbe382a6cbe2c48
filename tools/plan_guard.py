"""Guard for refactors that must not change any plan (a tool, not a test).

    python tools/plan_guard.py plan OUT_DIR [--src CHECKOUT] [--iterations N] [--flags=--first-solution]
    python tools/plan_guard.py diff DIR_A DIR_B

``plan`` plans every shipped scene with the greedy planner (seed 0) and ``paper_fig4`` and
``narrow_gap`` with the sampling planner (seeds 0-2, iteration budget: with ``--iterations`` the raised
tries end on their iterations too, so these plans do not depend on the machine's load), all with ``--no-timings``,
through the command line of the code in ``--src`` (default: this checkout), and writes one plan file
per run into OUT_DIR. Running it on two commits in one environment (``git worktree add /tmp/old
<commit>``, then ``--src /tmp/old``) and then ``diff`` shows whether a change moved any plan:

- the samples (``t``, ``segment``, ``bases``, ``platform``, ``mu``) must be identical to the bit;
- every statistic and every per-segment key of DIR_A must exist in DIR_B with the same value
  at every depth (keys that DIR_B adds are allowed; wall-clock times are left out by
  ``--no-timings``).

``diff`` exits 0 when every plan matches, 1 otherwise (each difference printed).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GREEDY_SCENES = ("paper_fig4", "open_floor", "narrow_gap", "warehouse_posts", "custom_robot")
OMPL_SCENES = ("paper_fig4", "narrow_gap")
OMPL_SEEDS = (0, 1, 2)
SAMPLE_KEYS = ("t", "segment", "bases", "platform", "mu")


def runs():
    """(file stem, scene stem, extra CLI arguments) for every guarded run."""
    for s in GREEDY_SCENES:
        yield f"{s}-greedy", s, ["--planner", "greedy", "--seed", "0"]
    for s in OMPL_SCENES:
        for seed in OMPL_SEEDS:
            yield f"{s}-ompl-{seed}", s, ["--planner", "ompl", "--seed", str(seed)]


def plan_all(out: Path, src: Path, iterations: int, flags: list[str]) -> int:
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, PYTHONPATH=str(src))
    failed = 0
    for stem, scene, extra in runs():
        cmd = [sys.executable, "-m", "mcdpr_ompl.cli", "plan", str(src / "scenes" / f"{scene}.toml"),
               "--plan-out", str(out / f"{stem}.json"), "--no-timings", "--quiet", *extra, *flags]
        if "ompl" in extra:
            cmd += ["--iterations", str(iterations)]
        r = subprocess.run(cmd, env=env, cwd=src, capture_output=True, text=True)
        print(f"{stem}: exit {r.returncode}" + (f" ({r.stderr.strip()})" if r.returncode else ""), flush=True)
        failed += r.returncode != 0
    return 1 if failed else 0


def _same(a, b) -> bool:
    """b holds a: equal values, where every mapping of b has at least the keys of a (added keys allowed)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and all(k in b and _same(v, b[k]) for k, v in a.items())
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return json.dumps(a) == json.dumps(b)


def diff_plans(a: dict, b: dict) -> list[str]:
    """Differences that matter between plan dicts a (before) and b (after)."""
    out = []
    for k in SAMPLE_KEYS:
        x, y = np.asarray(a["samples"][k]), np.asarray(b["samples"][k])
        if x.shape != y.shape:
            out.append(f"samples.{k}: shape {x.shape} != {y.shape}")
        elif not np.array_equal(x, y):
            out.append(f"samples.{k}: max |difference| {np.max(np.abs(x - y)):.3g}")
    for k, v in a["stats"].items():
        if k not in b["stats"]:
            out.append(f"stats.{k}: missing")
        elif not _same(v, b["stats"][k]):
            out.append(f"stats.{k}: {v!r} != {b['stats'][k]!r}")
    if len(a["segments"]) != len(b["segments"]):
        out.append(f"segments: {len(a['segments'])} != {len(b['segments'])}")
        return out
    for i, (sa, sb) in enumerate(zip(a["segments"], b["segments"])):
        for k, v in sa.items():
            if k not in sb:
                out.append(f"segments[{i}].{k}: missing")
            elif not _same(v, sb[k]):
                out.append(f"segments[{i}].{k}: differs")
    for k in a:
        if k not in ("samples", "stats", "segments") and not _same(a[k], b.get(k)):
            out.append(f"{k}: differs")
    return out


def diff_all(da: Path, db: Path) -> int:
    bad = 0
    for stem, _, _ in runs():
        fa, fb = da / f"{stem}.json", db / f"{stem}.json"
        if not fa.exists() or not fb.exists():
            print(f"{stem}: missing in {'A' if not fa.exists() else 'B'}")
            bad += 1
            continue
        d = diff_plans(json.loads(fa.read_text()), json.loads(fb.read_text()))
        print(f"{stem}: {'identical' if not d else 'DIFFERENT'}")
        for line in d:
            print(f"    {line}")
        bad += bool(d)
    print("all plans identical" if not bad else f"{bad} plan(s) differ")
    return 1 if bad else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("plan")
    p.add_argument("out", type=Path)
    p.add_argument("--src", type=Path, default=ROOT)
    p.add_argument("--iterations", type=int, default=20000)
    p.add_argument("--flags", default="", help="more CLI flags for every run, e.g. '--first-solution' (a "
                                               "behaviour that a change must keep reproducible)")
    d = sub.add_parser("diff")
    d.add_argument("a", type=Path)
    d.add_argument("b", type=Path)
    args = ap.parse_args(argv)
    if args.cmd == "plan":
        return plan_all(args.out, args.src.resolve(), args.iterations, args.flags.split())
    return diff_all(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
