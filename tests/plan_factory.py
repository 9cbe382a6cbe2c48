"""A realistic synthetic plan dict for the recording and plotting tests.

The plan is a plan-format mapping (``mcdpr-plan/1``, ``docs/formats.md`` including its optional
keys: floor, obstacles, tasks, segments with history, stats), kept as plain JSON data so that the
consumers' reading of mappings (``mcdpr_ompl.plan.Plan.from_dict``) is exercised too. Each segment
names its planner and each history its ``kind`` ("greedy" / "ompl"), as files written now do;
``legacy=True`` leaves both out, as in files written before the typed plan.

It is plausible, not planned: the four bases keep a 1.5 m square around the platform, turn in
place at the start of each segment and then drive along their headings (bases 1 and 3
backwards); µ is the real capacity margin of every sample (``mcdpr_ompl.statics.capacity_margin``).
It need not pass the validation gate.
"""

from __future__ import annotations

import math

import numpy as np

from mcdpr_ompl.robot import Robot
from mcdpr_ompl.statics import capacity_margin

__all__ = ["make_plan", "OBSTACLES", "TASKS"]

OBSTACLES = (
    {"name": "table-1", "center": [2.0, 5.5], "radius": 0.5, "height": 0.75},
    {"name": "pillar", "center": [6.3, 1.4], "radius": 0.3, "height": 2.0},
)
TASKS = ("pick", "via", "place")
_OFFSETS = np.array([[-0.75, -0.75], [0.75, -0.75], [0.75, 0.75], [-0.75, 0.75]])
_BACKWARD = np.array([0.0, math.pi, 0.0, math.pi])      # bases 1 and 3 drive backwards


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def _greedy_history(rng, end_bases, platform, robot, *, iterations):
    """Algorithm-1-like history: bases converging from a poor spread onto ``end_bases``."""
    k = np.arange(iterations)
    frac = (1.0 - k / (iterations - 1))[:, None, None]
    start = end_bases.copy()
    start[:, :2] = platform[:2] + 2.2 * (end_bases[:, :2] - platform[:2]) + rng.normal(0.0, 0.1, (4, 2))
    bases = end_bases[None] + frac * (start - end_bases)[None]           # (K, 4, 3)
    mu = capacity_margin(bases, np.broadcast_to(platform, (iterations, 3)), robot)
    step = np.linalg.norm(np.diff(bases[:, :, :2], axis=0), axis=2)      # (K-1, 4)
    step_sizes = np.vstack([np.full((1, 4), 0.4), np.maximum(step, 0.05)])
    candidates = []                          # K - 1 search steps: candidates around configuration k
    for it in range(iterations - 1):
        per_base = []
        for j in range(4):
            n_cand = 6 + int(rng.integers(0, 5))
            ang = np.linspace(0.0, 2.0 * math.pi, n_cand, endpoint=False) + rng.uniform(0, 1)
            ref = bases[it, j, :2]
            pts = ref + step_sizes[it + 1, j] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
            per_base.append(pts.tolist())
        candidates.append(per_base)
    return {
        "kind": "greedy",
        "mu": mu.tolist(),
        "bases": bases.tolist(),
        "step_sizes": step_sizes.tolist(),
        "step_reductions": int(rng.integers(0, 4)),
        "candidates": candidates,
    }


def _ompl_history(rng, a, b, *, n_edges):
    """RRT-like sparse tree of platform positions between way-points ``a`` and ``b``."""
    nodes = [np.asarray(a, dtype=float)]
    edges = []
    for _ in range(n_edges):
        target = a + rng.uniform(0.0, 1.0) * (b - a) + rng.normal(0.0, 0.4, 3) * [1.0, 1.0, 0.2]
        arr = np.asarray(nodes)
        near = arr[np.argmin(np.linalg.norm(arr - target, axis=1))]
        d = target - near
        new = near + d * min(1.0, 0.3 / max(np.linalg.norm(d), 1e-9))
        nodes.append(new)
        edges.append([near.tolist(), new.tolist()])
    times = np.sort(rng.uniform(0.02, 0.5, 8))
    cost = float(np.linalg.norm(b - a)) * (1.6 - 0.5 * (1.0 - np.exp(-np.arange(8) / 3.0)))
    return {
        "kind": "ompl",
        "planner": "RRTstar",
        "sub_problems": 1,
        "iterations": 40 * n_edges,
        "tree_states": n_edges + 1,
        "time_to_first_solution_s": float(times[0]),
        "best_cost": np.stack([times, cost], axis=1).tolist(),
        "tree_edges": edges,
    }


def make_plan(n_samples: int = 400, seed: int = 0, *, timed: bool = False, history: str = "greedy",
              legacy: bool = False) -> dict:
    """Build a plausible plan dict (JSON-like: lists, floats, ints, str, None).

    Parameters
    ----------
    n_samples : int
        Number of samples T (>= 20).
    seed : int
        Seed of the ``numpy.random.Generator`` jittering the way-points and the histories.
    timed : bool
        Samples ``t`` in seconds (0.05 s apart) and ``stats["timed"] = True``; else t = index.
    history : {"greedy", "ompl", "none"}
        Kind of per-segment search history ("none": the segments have no ``history`` key).
    legacy : bool
        Leave out the segments' ``planner`` and the histories' ``kind`` (the format before the
        typed plan: the planner is then the plan's own ``planner``). Same data otherwise.

    Returns
    -------
    plan : dict
        2 segments over 3 way-points, floor 8 m × 7 m with 2 obstacles.
    """
    if n_samples < 20:
        raise ValueError("make_plan needs n_samples >= 20")
    if history not in ("greedy", "ompl", "none"):
        raise ValueError(f"history must be 'greedy', 'ompl' or 'none', got {history!r}")
    rng = np.random.default_rng(seed)
    robot = Robot()
    wps = np.array([[2.0, 2.0, 0.8], [4.0, 3.2, 0.9], [5.6, 4.6, 0.7]])
    wps[1:, :2] += rng.uniform(-0.2, 0.2, (2, 2))
    n_seg = len(wps) - 1
    sizes = [n_samples // n_seg] * n_seg
    sizes[-1] += n_samples - sum(sizes)

    bases_l, plat_l, seg_l = [], [], []
    yaw_prev = np.array([math.pi / 4, -math.pi / 4, math.pi / 4, -math.pi / 4])
    for i, n in enumerate(sizes):
        a, b = wps[i], wps[i + 1]
        last = i == n_seg - 1
        d = b[:2] - a[:2]
        yaw_new = _wrap(math.atan2(d[1], d[0]) + _BACKWARD)
        n_turn = max(2, n // 10)
        n_move = n - n_turn
        # turn in place at a, then move a -> b (b reached at the last sample of the last segment,
        # otherwise at the first sample of the next segment)
        s = np.linspace(0.0, 1.0, n_move) if last else np.linspace(0.0, 1.0, n_move + 1)[:-1]
        turn = np.linspace(0.0, 1.0, n_turn)
        dyaw = _wrap(yaw_new - yaw_prev)
        yaws = np.concatenate([yaw_prev + turn[:, None] * dyaw, np.broadcast_to(yaw_new, (n_move, 4))])
        plat = np.concatenate([np.broadcast_to(a, (n_turn, 3)), a + s[:, None] * (b - a)])
        bases = np.empty((n, 4, 3))
        bases[:, :, :2] = plat[:, None, :2] + _OFFSETS
        bases[:, :, 2] = _wrap(yaws)
        bases_l.append(bases)
        plat_l.append(plat)
        seg_l.append(np.full(n, i))
        yaw_prev = yaw_new
    bases = np.concatenate(bases_l)
    platform = np.concatenate(plat_l)
    segment = np.concatenate(seg_l)
    mu = capacity_margin(bases, platform, robot)
    t = np.arange(n_samples) * 0.05 if timed else np.arange(n_samples, dtype=float)

    planner = "greedy" if history != "ompl" else "ompl:RRTstar"
    segments = []
    start = 0
    for i, n in enumerate(sizes):
        stop = start + n
        if history == "greedy":
            hist = _greedy_history(rng, bases[stop - 1], wps[i + 1], robot, iterations=12 + int(rng.integers(0, 8)))
            its = len(hist["mu"])
        elif history == "ompl":
            hist = _ompl_history(rng, wps[i], wps[i + 1], n_edges=150)
            its = hist["iterations"]
        else:
            hist = None
            its = 0
        rec = {
            "from": i, "to": i + 1, "planner": planner, "sample_start": start, "sample_stop": stop,
            "iterations": its, "mu_before": float(hist["mu"][0]) if history == "greedy" else float(mu[start]),
            "mu_after": float(mu[stop - 1]), "time_s": {"search": 0.1 * (i + 1)},
        }
        if hist is not None:
            rec["history"] = hist
        if legacy:
            rec.pop("planner")
            if hist is not None:
                hist.pop("kind")
        segments.append(rec)
        start = stop

    base_len = np.linalg.norm(np.diff(bases[:, :, :2], axis=0), axis=2).sum(axis=0)
    stats = {
        "success": True, "mu_min": float(mu.min()), "mu_mean": float(mu.mean()),
        "base_path_length": base_len.tolist(),
        "platform_path_length": float(np.linalg.norm(np.diff(platform, axis=0), axis=1).sum()),
        "plan_time_s": 0.42, "stage_time_s": {"search": 0.3, "smoothing": 0.12}, "seed": seed,
        "n_samples": n_samples, "timed": bool(timed),
    }
    return {
        "format": "mcdpr-plan/1",
        "scene": "factory",
        "planner": planner,
        "robot": robot.to_dict(),
        "waypoints": wps.tolist(),
        "tasks": list(TASKS),
        "floor": {"bounds": [0.0, 0.0, 8.0, 7.0]},
        "obstacles": [dict(o) for o in OBSTACLES],
        "samples": {"t": t.tolist(), "segment": segment.tolist(), "bases": bases.tolist(),
                    "platform": platform.tolist(), "mu": mu.tolist()},
        "segments": segments,
        "stats": stats,
    }
