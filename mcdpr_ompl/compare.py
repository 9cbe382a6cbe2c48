"""Comparison of planners on scenes: seeded runs, independent re-check, tables and benchmark logs.

:func:`run_comparison` plans every scene with every planner spec — ``"greedy"``,
``"ompl:<Name>"`` (an OMPL planner of :data:`mcdpr_ompl.options.OMPL_PLANNERS`, e.g.
``"ompl:RRTstar"``) or ``"auto"`` / ``"auto:<Name>"`` (the ladder). The greedy planner's search is deterministic, so it runs **once** per scene
(with ``seed``, which sets only its start placement search and the post-optimisation's random
shortcuts: another seed may give another plan); a sampling planner runs ``runs`` times with seeds
``seed, seed + 1, ...``.

Each run is timed (wall clock around :func:`mcdpr_ompl.pipeline.plan_scene`) and every returned
plan is **re-verified independently**: :func:`mcdpr_ompl.validation.validate_samples` against the
scene's own way-points and a fresh :class:`~mcdpr_ompl.geometry.CollisionChecker`; µ along the path
is recomputed with :func:`mcdpr_ompl.statics.capacity_margin` and the path lengths from the samples
(the plan's own ``stats`` are not trusted). The outcome of a run is one of

- ``solved``  — a plan was returned and passes the re-check (the only *success*);
- ``failed``  — :class:`~mcdpr_ompl.errors.PlanningFailed` (its ``segment`` and ``reason`` are kept);
- ``invalid`` — a plan was returned but fails the re-check (a bug: it should never happen);
- ``error``   — any other exception (a bug as well; type and message are kept);
- ``timeout`` — the run went over the campaign's ``run_timeout`` and was stopped;
- ``crashed`` — the process running it died every time it was started (e.g. a segfault).

Campaigns (:mod:`mcdpr_ompl.campaign`): the runs go to one process (``workers=1``), a local pool of
``workers`` processes, or a Dask cluster (``dask=ADDRESS``); the plans and figures do not depend on
which (times aside) when the iteration budget, not a wall clock, ends every solve. With a
``store`` (``OUT/runs.jsonl``) every finished run is appended at once as one fsynced JSON line,
keyed by its **run identity** (:func:`run_identity`: a hash of the scene's content, the planner
spec, its resolved options with the seed and budgets, the run timeout and the package version);
``resume=True`` skips the runs already recorded, and the result is rebuilt from the store in job
order, so a campaign killed at any moment loses at most the runs in flight.

Results: :attr:`ComparisonResult.rows` (one :class:`RunRecord` per run) and
:meth:`ComparisonResult.summary` (per scene × planner). Writers (all atomic): CSV, JSON, a markdown
table, and OMPL benchmark logs that ``ompl_benchmark_statistics LOG... -d DB`` (shipped with the
ompl wheel) turns into an SQLite database — one log file (one experiment) per scene, since that
parser reads one experiment per file.

Budgets of the sampling planners, as in :class:`mcdpr_ompl.options.OmplOptions`: ``iterations``
bounds each sub-problem (reproducible), ``time_limit`` [s] caps each segment in wall-clock
seconds; an argument left at None keeps its default. A run is reproducible when the iteration
budget, not the wall-clock cap, ends every solve: given ``iterations``, the quick raised-threshold
tries of :class:`~mcdpr_ompl.options.MarginOptions` also end on their iteration budget (their
``trial_time_limit`` becomes the segment's cap), so the plans do not depend on the machine's load.
The greedy planner ignores both.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import re
import socket
import sys
import time
import tomllib
from dataclasses import asdict, dataclass, field, fields
from datetime import datetime
from os import PathLike
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .campaign import Job, Outcome, RunStore, run_jobs
from .errors import InputError, PlanningFailed
from .geometry import CollisionChecker
from .options import OBJECTIVES, OMPL_PLANNERS, REFUSED_OMPL_PLANNERS, OmplOptions, PlanOptions, iteration_bound, option_dict, replace_options
from .motion import path_lengths
from .pipeline import plan_scene
from .placement import mu_bound
from .quality import plan_quality
from .plan import write_plan
from .planfile import atomic_write_text
from .random_scene import campaign_scenes
from .scene import Scene, load_scene
from .statics import capacity_margin
from .validation import scene_segment_robots, segment_margins, validate_samples

__all__ = ["RunRecord", "ComparisonResult", "CampaignSpec", "parse_planner_spec", "run_comparison", "compare_main",
           "run_identity", "load_campaign_spec", "execute_run", "plan_file_name", "OUTCOMES", "DEFAULT_PLANNERS",
           "RUNS_FILE"]

#: Outcomes of a run, in the order of the OMPL log's ``outcome`` enum (0, 1, 2, ...).
OUTCOMES = ("solved", "failed", "invalid", "error", "timeout", "crashed")
#: The campaign's store of finished runs, in the output folder.
RUNS_FILE = "runs.jsonl"
#: Planner specs compared when none are given.
DEFAULT_PLANNERS = ("greedy", "ompl:RRTConnect")

Progress = Callable[[int, int, "RunRecord"], None]


def parse_planner_spec(spec: str) -> tuple[str, str | None]:
    """``"greedy"`` -> ``("greedy", None)``; ``"ompl:RRTstar"`` -> ``("ompl", "RRTstar")``;
    ``"auto"`` -> ``("auto", "RRTConnect")`` (the ladder of ``--planner auto``; ``"auto:<Name>"`` with
    another OMPL planner on its sampling rungs).

    ``"ompl"`` alone means the default OMPL planner (``OmplOptions().planner``); the comparison
    then labels it ``"ompl:<Name>"``. Unknown names are an :class:`InputError` listing the choices.
    """
    if not isinstance(spec, str):
        raise InputError(f"planner spec: expected a string like 'greedy' or 'ompl:RRTstar', got {spec!r}")
    s = spec.strip()
    if s == "greedy":
        return "greedy", None
    for kind in ("ompl", "auto"):
        if s == kind or s.startswith(kind + ":"):
            name = s[len(kind) + 1:].strip() if ":" in s else OmplOptions.planner
            if name not in OMPL_PLANNERS:
                why = REFUSED_OMPL_PLANNERS.get(name)
                what = f"OMPL planner {name!r} is not supported: {why}" if why else f"unknown OMPL planner {name!r}"
                raise InputError(f"planner spec {spec!r}: {what}; choose one of {', '.join(OMPL_PLANNERS)}")
            return kind, name
    raise InputError(f"planner spec {spec!r}: expected 'greedy', 'ompl:<Name>' (e.g. 'ompl:RRTConnect') or "
                     f"'auto' (the ladder, with the default OMPL planner; 'auto:<Name>' with another)")


@dataclass(frozen=True)
class RunRecord:
    """One planning run.

    Attributes
    ----------
    scene, scene_path : scene name and file (``Scene.source``).
    planner : the spec, ``"greedy"``, ``"ompl:<Name>"`` or ``"auto[:<Name>]"``.
    run : index of the run for this scene and planner (0-based); seed : its seed.
    deterministic : True for the greedy planner (run once).
    outcome : one of :data:`OUTCOMES`; success : ``outcome == "solved"``.
    time_s [s] : wall-clock planning time (to the plan or to the failure).
    mu_min, mu_mean [N] : capacity margin along the plan's samples (NaN unless a plan was returned).
    base_path_lengths [m] : the 4 bases' path lengths; base_path_length_total, _max: their sum, max.
    platform_path_length [m]
    n_samples : samples of the plan (0 without a plan).
    segments, segments_solved : way-point pairs of the scene, and pairs planned before the
        failure (all of them on success; ``PlanningFailed.segment`` on failure, 0 if unknown).
    failure_segment : ``PlanningFailed.segment`` (-1 if none).
    failure_reason : ``PlanningFailed.reason``, the re-check's first violation, or the exception.
    first_solution_s [s] : sampling planners, solved runs: the sum over the segments of OMPL's time
        to the first solution (the rest of ``time_s`` goes to path improvement, smoothing and
        checks); NaN otherwise.
    mu_p5, mu_bound, mu_min_fraction, drive_reversals, platform_detour, clearance_base_obstacle,
    clearance_base_base, clearance_cable_obstacle, clearance_base_wall : the quality figures of
        :func:`mcdpr_ompl.quality.plan_quality` (without the task duration); the bound is the
        scene's, computed once per scene; NaN unless a plan was returned.
    """

    scene: str
    scene_path: str
    planner: str
    run: int
    seed: int
    deterministic: bool
    outcome: str
    success: bool
    time_s: float
    mu_min: float
    mu_mean: float
    base_path_length_total: float
    base_path_length_max: float
    platform_path_length: float
    n_samples: int
    segments: int
    segments_solved: int
    failure_segment: int
    failure_reason: str
    first_solution_s: float = math.nan
    base_path_lengths: tuple[float, float, float, float] = (math.nan,) * 4
    mu_p5: float = math.nan
    mu_bound: float = math.nan
    mu_min_fraction: float = math.nan
    drive_reversals: float = math.nan
    platform_detour: float = math.nan
    clearance_base_obstacle: float = math.nan
    clearance_base_base: float = math.nan
    clearance_cable_obstacle: float = math.nan
    clearance_base_wall: float = math.nan


#: CSV columns: every RunRecord field except the per-base tuple (its sum and max are columns).
CSV_COLUMNS = tuple(f.name for f in fields(RunRecord) if f.name != "base_path_lengths")


def _nanmedian(x) -> float:
    a = np.asarray([v for v in x if not math.isnan(v)], dtype=np.float64)
    return float(np.median(a)) if a.size else math.nan


@dataclass
class ComparisonResult:
    """Rows of a comparison plus its configuration.

    Attributes
    ----------
    rows : list of RunRecord, in run order (scene by scene, planner by planner).
    scenes : scene names in input order; planners : planner specs in input order.
    config : runs, time_limit, iterations, seed, ompl options, start date, host.
    """

    rows: list[RunRecord]
    scenes: list[str]
    planners: list[str]
    config: dict = field(default_factory=dict)
    scene_info: dict = field(default_factory=dict)

    # -- summaries
    def summary(self) -> list[dict]:
        """One dict per scene × planner (input order).

        Keys: scene, planner, deterministic, runs, successes, success_rate, invalid, errors, timeouts, crashed,
        time_median_s, time_q1_s, time_q3_s, time_min_s, time_max_s (over all runs with a measured
        time: a crashed run has none),
        first_solution_median_s (sampling planners, over successful runs),
        mu_min_median, mu_mean_median, base_path_length_median (total of the 4 bases),
        platform_path_length_median, mu_min_fraction_median, drive_reversals_median,
        platform_detour_median (these over successful runs; NaN when none),
        segments, segments_solved_median, segments_solved_min.
        """
        out = []
        for sc in self.scenes:
            for pl in self.planners:
                rs = [r for r in self.rows if r.scene == sc and r.planner == pl]
                if not rs:
                    continue
                t = np.array([r.time_s for r in rs if math.isfinite(r.time_s)]) if rs else np.empty(0)
                if not t.size:                      # e.g. every run crashed: no time measured
                    t = np.array([math.nan])
                ok = [r for r in rs if r.success]
                solved = np.array([r.segments_solved for r in rs])
                out.append({
                    "scene": sc, "planner": pl, "deterministic": rs[0].deterministic,
                    "runs": len(rs), "successes": len(ok), "success_rate": len(ok) / len(rs),
                    "invalid": sum(r.outcome == "invalid" for r in rs),
                    "errors": sum(r.outcome == "error" for r in rs),
                    "timeouts": sum(r.outcome == "timeout" for r in rs),
                    "crashed": sum(r.outcome == "crashed" for r in rs),
                    "time_median_s": float(np.median(t)),
                    "time_q1_s": float(np.percentile(t, 25)), "time_q3_s": float(np.percentile(t, 75)),
                    "time_min_s": float(t.min()), "time_max_s": float(t.max()),
                    "first_solution_median_s": _nanmedian(r.first_solution_s for r in ok),
                    "mu_min_median": _nanmedian(r.mu_min for r in ok),
                    "mu_mean_median": _nanmedian(r.mu_mean for r in ok),
                    "base_path_length_median": _nanmedian(r.base_path_length_total for r in ok),
                    "platform_path_length_median": _nanmedian(r.platform_path_length for r in ok),
                    "mu_min_fraction_median": _nanmedian(r.mu_min_fraction for r in ok),
                    "drive_reversals_median": _nanmedian(r.drive_reversals for r in ok),
                    "platform_detour_median": _nanmedian(r.platform_detour for r in ok),
                    "segments": rs[0].segments,
                    "segments_solved_median": float(np.median(solved)),
                    "segments_solved_min": int(solved.min()),
                })
        return out

    def markdown_table(self) -> str:
        """The summary as a markdown table (for the README), with a note on the budgets."""
        def num(x, fmt="{:.2f}"):
            return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else fmt.format(x)

        head = ("| scene | planner | runs | success | time median [s] | time IQR [s] | time min–max [s] | "
                "1st solution [s] | µ min [N] | µ min / bound | µ mean [N] | base paths [m] | platform path [m] | "
                "reversals | detour | segments solved |")
        lines = [head, "|" + "---|" * 16]
        for s in self.summary():
            runs = f"{s['runs']} (deterministic)" if s["deterministic"] else str(s["runs"])
            succ = f"{s['successes']}/{s['runs']}"
            bad = [f"{s[k]} {label}" for k, label in (("invalid", "invalid"), ("errors", "errors"),
                                                      ("timeouts", "timeouts"), ("crashed", "crashed")) if s[k]]
            if bad:
                succ += f" ({', '.join(bad)})"
            single = s["runs"] == 1
            iqr = "–" if single else f"{s['time_q1_s']:.2f}–{s['time_q3_s']:.2f}"
            mm = "–" if single else f"{s['time_min_s']:.2f}–{s['time_max_s']:.2f}"
            seg = f"{num(s['segments_solved_median'], '{:g}')}/{s['segments']}"
            if not single and s["segments_solved_min"] != s["segments_solved_median"]:
                seg += f" (min {s['segments_solved_min']})"
            lines.append(f"| {s['scene']} | {s['planner']} | {runs} | {succ} | {s['time_median_s']:.2f} | {iqr} | "
                         f"{mm} | {num(s['first_solution_median_s'])} | {num(s['mu_min_median'])} | "
                         f"{num(s['mu_min_fraction_median'], '{:.0%}')} | {num(s['mu_mean_median'])} | "
                         f"{num(s['base_path_length_median'])} | {num(s['platform_path_length_median'])} | "
                         f"{num(s['drive_reversals_median'], '{:g}')} | {num(s['platform_detour_median'])} | {seg} |")
        c = self.config
        res = c.get("ompl_resolved", {})
        # the budgets and objective each scene's runs used (a scene's [planner.ompl] table may set its own)
        used = [i["ompl_resolved"] for i in (self.scene_info or {}).values() if "ompl_resolved" in i] or [res]

        values = {key: sorted({i.get(key) for i in used if i.get(key) is not None}, key=str)
                  for key in ("iterations", "time_limit", "objective")}
        budget = []
        if values["iterations"]:
            budget.append(f"{' / '.join(str(v) for v in values['iterations'])} iterations per sub-problem")
        if values["time_limit"]:
            budget.append(f"{' / '.join(f'{v:g}' for v in values['time_limit'])} s per segment")
        if values["objective"]:
            budget.append(f"objective {' / '.join(str(v) for v in values['objective'])}")
        note = []
        if "greedy" in self.planners:
            note.append("Greedy runs once per scene, with the first seed: its search is deterministic, the seed "
                        "sets only its start placement search and the post-optimisation's shortcuts.")
        if any(p != "greedy" for p in self.planners):
            runs = c.get("runs")
            note.append(f"Sampling planners: {runs} seeded run{'' if runs == 1 else 's'} (seeds {c.get('seed')}…), budget "
                        f"{', '.join(budget) or 'unbounded'}.")
        note.append("Success = a plan that passes the validation gate on re-check. Times over all runs (wall clock, "
                    "whole pipeline); 1st solution = OMPL's time to its first solution summed over the segments; "
                    "it, µ and path lengths are medians over successful runs (base paths: sum of the 4 bases).")
        lines += ["", " ".join(note)]
        return "\n".join(lines) + "\n"

    # -- writers
    def write_csv(self, path: str | PathLike[str]) -> Path:
        """One line per run, columns :data:`CSV_COLUMNS` (atomic write)."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(CSV_COLUMNS)
        for r in self.rows:
            d = asdict(r)
            w.writerow([_csv_value(d[c]) for c in CSV_COLUMNS])
        return atomic_write_text(path, buf.getvalue())

    def to_dict(self) -> dict:
        """JSON-ready dict: ``format``, ``config``, ``rows`` (all fields), ``summary`` (NaN -> None)."""
        return _json_clean({"format": "mcdpr-comparison/1", "config": self.config, "scenes": self.scenes,
                            "planners": self.planners, "rows": [asdict(r) for r in self.rows],
                            "summary": self.summary()})

    def write_json(self, path: str | PathLike[str]) -> Path:
        """:meth:`to_dict` as JSON (atomic write)."""
        return atomic_write_text(path, json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n")

    def write_markdown(self, path: str | PathLike[str]) -> Path:
        """:meth:`markdown_table` (atomic write)."""
        return atomic_write_text(path, self.markdown_table())

    def ompl_log_text(self, scene: str | None = None) -> str:
        """One scene's results in OMPL's benchmark log format (one experiment).

        ``scene`` may be omitted when the comparison has a single scene. Each planner spec is a
        planner of the experiment; run properties: ``time REAL``, ``solved BOOLEAN``,
        ``correct solution BOOLEAN`` (re-check passed), ``solution length REAL`` (platform path),
        ``time to first solution REAL``, ``platform path length REAL``, ``base path length REAL``
        (sum of 4), ``base path length max REAL``, ``mu min REAL``, ``mu mean REAL``, ``segments INTEGER``, ``segments solved
        INTEGER``, ``failure segment INTEGER``, ``seed INTEGER``, ``outcome ENUM``
        (:data:`OUTCOMES`). Undefined values are written as ``nan`` (NULL in the database).
        """
        if scene is None:
            if len(self.scenes) != 1:
                raise InputError(f"ompl log: {len(self.scenes)} scenes; name one of {', '.join(self.scenes)} "
                                 "(one experiment per log file)")
            scene = self.scenes[0]
        if scene not in self.scenes:
            raise InputError(f"ompl log: unknown scene {scene!r}; choose one of {', '.join(self.scenes)}")
        return _ompl_log(self, scene)

    def write_ompl_log(self, path: str | PathLike[str], scene: str | None = None) -> Path:
        """:meth:`ompl_log_text` of one scene to ``path`` (atomic write)."""
        return atomic_write_text(path, self.ompl_log_text(scene))

    def write_ompl_logs(self, folder: str | PathLike[str]) -> list[Path]:
        """One OMPL log per scene, ``<folder>/<scene>.log``; returns the paths in scene order."""
        folder = Path(folder)
        return [self.write_ompl_log(folder / f"{_token(sc)}.log", sc) for sc in self.scenes]


# ---------------------------------------------------------------------------------------------
def _csv_value(v):
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return v


def _json_clean(v):
    if isinstance(v, dict):
        return {k: _json_clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_clean(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return None if not math.isfinite(v) else float(v)
    if isinstance(v, np.integer):
        return int(v)
    return v


def _token(s: str) -> str:
    """A name without whitespace (the OMPL log reads the experiment name as one token)."""
    return re.sub(r"[^A-Za-z0-9_.:+-]+", "_", s.strip()) or "scene"


_LOG_PROPERTIES = (
    ("time", "REAL", lambda r: r.time_s),
    ("time to first solution", "REAL", lambda r: r.first_solution_s),
    ("solved", "BOOLEAN", lambda r: r.outcome in ("solved", "invalid")),
    ("correct solution", "BOOLEAN", lambda r: r.success),
    ("solution length", "REAL", lambda r: r.platform_path_length),
    ("platform path length", "REAL", lambda r: r.platform_path_length),
    ("base path length", "REAL", lambda r: r.base_path_length_total),
    ("base path length max", "REAL", lambda r: r.base_path_length_max),
    ("mu min", "REAL", lambda r: r.mu_min),
    ("mu mean", "REAL", lambda r: r.mu_mean),
    ("segments", "INTEGER", lambda r: r.segments),
    ("segments solved", "INTEGER", lambda r: r.segments_solved),
    ("failure segment", "INTEGER", lambda r: math.nan if r.failure_segment < 0 else r.failure_segment),
    ("seed", "INTEGER", lambda r: r.seed),
    ("outcome", "ENUM", lambda r: OUTCOMES.index(r.outcome)),
)


def _log_value(v) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    v = float(v)
    return "nan" if not math.isfinite(v) else f"{v:.9g}"


def _ompl_log(res: ComparisonResult, scene: str) -> str:
    from . import __version__
    c = res.config
    info = res.scene_info.get(scene, {})
    rows = [r for r in res.rows if r.scene == scene]
    planners = [p for p in res.planners if any(r.planner == p for r in rows)]
    resolved = info.get("ompl_resolved", c.get("ompl_resolved", {}))
    tl = resolved.get("time_limit") or 0.0
    out = [f"mcdpr_ompl version {__version__}",
           f"Experiment {_token(scene)}",
           "3 experiment properties",
           f"obstacles INTEGER = {info.get('obstacles', 0)}",
           f"waypoints INTEGER = {info.get('waypoints', 0)}",
           f"iterations INTEGER = {resolved.get('iterations') or 0}",
           f"Running on {_token(c.get('host', 'unknown'))}",
           f"Starting at {c.get('date', '')}",
           "<<<|",
           f"mcdpr_ompl comparison of scene {scene} ({info.get('path', '')})",
           f"planners: {', '.join(planners)}; greedy runs once (a deterministic search), sampling planners "
           f"{c.get('runs')} seeded runs; iterations per sub-problem, time limit per segment; 0 = none.",
           f"ompl options: {json.dumps(_json_clean(c.get('ompl', {})), sort_keys=True)}",
           "|>>>",
           f"{int(c.get('seed', 0))} is the random seed",
           f"{float(tl):g} seconds per run",
           "0 MB per run",
           f"{int(c.get('runs', 0))} runs per planner",
           f"{sum(r.time_s for r in rows):.6g} seconds spent to collect the data",
           "1 enum type",
           "outcome|" + "|".join(OUTCOMES),
           f"{len(planners)} planners"]
    for p in planners:
        rs = [r for r in rows if r.planner == p]
        kind, name = p.split(":", 1) if ":" in p else (p, None if p == "greedy" else OmplOptions.planner)
        common = {"deterministic": int(kind == "greedy")}
        if kind != "greedy":
            common.update(resolved)
            common["planner"] = name
        out.append(p)
        out.append(f"{len(common)} common properties")
        out += [f"{k} = {v}" for k, v in sorted(common.items())]
        out.append(f"{len(_LOG_PROPERTIES)} properties for each run")
        out += [f"{n} {t}" for n, t, _ in _LOG_PROPERTIES]
        out.append(f"{len(rs)} runs")
        for r in rs:
            out.append("".join(f"{_log_value(get(r))}; " for _, _, get in _LOG_PROPERTIES))
        out.append(".")
    return "\n".join(out) + "\n"


# ---------------------------------------------------------------------------------------------
def _one_run(scene: Scene, checker: CollisionChecker, spec: str, kind: str, opts: PlanOptions,
             run: int, clock, bound: float = math.nan):
    """The run's record and, where it verified, its plan (else None)."""
    n_seg = len(scene.waypoints) - 1
    base = dict(scene=scene.name, scene_path=str(scene.source), planner=spec, run=run, seed=int(opts.seed),
                deterministic=kind == "greedy", segments=n_seg)
    nan = math.nan
    empty = dict(mu_min=nan, mu_mean=nan, base_path_length_total=nan, base_path_length_max=nan,
                 platform_path_length=nan, n_samples=0)
    t0 = clock()
    try:
        plan = plan_scene(scene, opts)
    except PlanningFailed as exc:
        dt = clock() - t0
        segf = exc.segment if isinstance(exc.segment, int) else -1
        return RunRecord(**base, **empty, outcome="failed", success=False, time_s=dt,
                         segments_solved=max(segf, 0), failure_segment=segf, failure_reason=str(exc.reason)), None
    except Exception as exc:  # noqa: BLE001 — recorded as an "error" outcome (a bug), not hidden
        dt = clock() - t0
        return RunRecord(**base, **empty, outcome="error", success=False, time_s=dt, segments_solved=0,
                         failure_segment=-1, failure_reason=f"{type(exc).__name__}: {exc}"), None
    dt = clock() - t0
    try:
        s = plan.samples
        robots = scene_segment_robots(scene, scene.waypoint_array)
        payload = any(r != scene.robot for r in robots)
        rep = validate_samples(s, scene.waypoint_array, checker, robots=robots if payload else None)
        bases = np.asarray(s.bases, dtype=np.float64)
        plat = np.asarray(s.platform, dtype=np.float64)
        mu = (segment_margins(bases, plat, np.asarray(s.segment), robots) if payload
              else capacity_margin(bases, plat, scene.robot))
        lb, lp = path_lengths(bases, plat)
        ok, why = rep.ok, ("" if rep.ok else f"re-check: {rep.first(1)[0]} ({rep.summary()})")
        first = [getattr(seg.history, "time_to_first_solution_s", None) for seg in plan.segments]
        first_s = (float(sum(first)) if kind != "greedy" and first and all(isinstance(x, (int, float)) for x in first)
                   else math.nan)
        vals = dict(first_solution_s=first_s, mu_min=float(mu.min()), mu_mean=float(mu.mean()),
                    base_path_length_total=float(lb.sum()),
                    base_path_length_max=float(lb.max()), platform_path_length=lp, n_samples=int(plat.shape[0]),
                    base_path_lengths=tuple(float(x) for x in lb))
        q = plan_quality(plan, scene, bound=bound, duration=False)
        vals.update(mu_p5=q.mu_p5, mu_bound=bound,
                    mu_min_fraction=math.nan if q.mu_min_fraction is None else q.mu_min_fraction,
                    drive_reversals=float(q.drive_reversals), platform_detour=q.platform_detour,
                    clearance_base_obstacle=q.clearance_base_obstacle, clearance_base_base=q.clearance_base_base,
                    clearance_cable_obstacle=q.clearance_cable_obstacle, clearance_base_wall=q.clearance_base_wall)
    except Exception as exc:  # noqa: BLE001 — an unreadable plan is an invalid plan
        ok, why, vals = False, f"re-check: unreadable plan ({type(exc).__name__}: {exc})", empty
    return RunRecord(**base, **vals, outcome="solved" if ok else "invalid", success=ok, time_s=dt,
                     segments_solved=n_seg if ok else 0, failure_segment=-1, failure_reason=why), plan if ok else None


def execute_run(scene: Scene, spec: str, kind: str, opts: PlanOptions, run: int,
                bound: float = math.nan, keep_plan: bool = False):
    """One run, self-contained (what a campaign worker executes): plan ``scene`` and re-check it.

    Builds its own :class:`~mcdpr_ompl.geometry.CollisionChecker`; ``bound`` is the scene's µ
    bound (:func:`mcdpr_ompl.placement.mu_bound`, computed once per scene by the caller).
    Returns the :class:`RunRecord`; with ``keep_plan``, the pair (record, the
    :class:`~mcdpr_ompl.plan.Plan` if it verified, else None), so that the client can write it.
    """
    rec, plan = _one_run(scene, CollisionChecker.from_scene(scene), spec, kind, opts, run, time.perf_counter, bound)
    return (rec, plan) if keep_plan else rec


def plan_file_name(rec: RunRecord, key: str) -> str:
    """Where ``--keep-plans`` puts a run's plan, inside ``OUT/plans``:
    ``<scene>_<planner>_seed<seed>_<id>.json``, ``<id>`` the first 8 hex digits of the run's identity
    ``key`` (:func:`run_identity`: two runs never share a file, whatever their scene names), characters
    other than letters, digits, ``.``, ``-`` and ``+`` as ``-``."""
    def safe(text):
        return re.sub(r"[^A-Za-z0-9.+-]", "-", text)
    return f"{safe(rec.scene)}_{safe(rec.planner)}_seed{rec.seed}_{key[:8]}.json"


def _canonical(v):
    """A JSON-ready copy of ``v`` with a stable form (tuples as lists, floats exact)."""
    if isinstance(v, dict):
        return {str(k): _canonical(x) for k, x in sorted(v.items(), key=lambda kv: str(kv[0]))}
    if isinstance(v, (list, tuple)):
        return [_canonical(x) for x in v]
    if isinstance(v, (bool, str)) or v is None:
        return v
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, np.ndarray):
        return _canonical(v.tolist())
    if hasattr(v, "__dataclass_fields__"):
        return _canonical(asdict(v))
    return repr(v)


def scene_digest(scene: Scene) -> str:
    """SHA-256 of a scene's content (everything but its ``source`` path), hex."""
    d = asdict(scene)
    d.pop("source", None)
    return hashlib.sha256(json.dumps(_canonical(d), sort_keys=True).encode()).hexdigest()


def run_identity(scene: Scene, spec: str, opts: PlanOptions, run_timeout: float | None = None) -> str:
    """The identity of a run (hex SHA-256): what makes two runs the same run.

    It hashes the scene's content (:func:`scene_digest`), the planner spec, the resolved
    :class:`~mcdpr_ompl.options.PlanOptions` (seed, budgets and every other option), the run
    timeout and the package version; not the scene's path, the host or the date.
    """
    from . import __version__
    key = {"scene": scene_digest(scene), "planner": spec, "options": _canonical(opts),
           "run_timeout": None if run_timeout is None else repr(float(run_timeout)), "version": __version__}
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()


_FLOAT_FIELDS = {f.name for f in fields(RunRecord) if f.type in ("float", float)}


def _exact(v):
    """Strict-JSON form of a record value: non-finite floats as the strings "nan", "inf", "-inf"."""
    if isinstance(v, (list, tuple)):
        return [_exact(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else repr(float(v))
    if isinstance(v, np.integer):
        return int(v)
    return v


def _float(v) -> float:
    return math.nan if v is None else float(v)


def _record_entry(key: str, rec: RunRecord, attempts: int) -> dict:
    return {"id": key, "scene": rec.scene, "planner": rec.planner, "run": rec.run, "seed": rec.seed,
            "attempts": int(attempts), "record": {k: _exact(v) for k, v in asdict(rec).items()}}


def _record_from_entry(entry: dict) -> RunRecord:
    """The RunRecord of a store entry (exact: floats, inf and NaN round-trip)."""
    d = dict(entry["record"])
    for name in _FLOAT_FIELDS:
        d[name] = _float(d.get(name))
    d["base_path_lengths"] = tuple(_float(x) for x in d.get("base_path_lengths") or (None,) * 4)
    known = {f.name for f in fields(RunRecord)}
    return RunRecord(**{k: v for k, v in d.items() if k in known})


def _lost_record(scene: Scene, spec: str, kind: str, run: int, seed: int, out: Outcome) -> RunRecord:
    nan = math.nan
    return RunRecord(scene=scene.name, scene_path=str(scene.source), planner=spec, run=run, seed=seed,
                     deterministic=kind == "greedy", outcome=out.status, success=False,
                     time_s=float(out.elapsed_s), mu_min=nan, mu_mean=nan, base_path_length_total=nan,
                     base_path_length_max=nan, platform_path_length=nan, n_samples=0,
                     segments=len(scene.waypoints) - 1, segments_solved=0, failure_segment=-1,
                     failure_reason=out.detail)


def _scenes(scene_paths) -> list[Scene]:
    if isinstance(scene_paths, (str, PathLike, Scene)):
        scene_paths = [scene_paths]
    scenes = [s if isinstance(s, Scene) else load_scene(s) for s in scene_paths]
    if not scenes:
        raise InputError("compare: no scenes given")
    seen: dict[str, str] = {}
    for s in scenes:
        if s.name in seen:
            raise InputError(f"compare: two scenes are named {s.name!r} ({seen[s.name]} and {s.source}); "
                             "scene names must be unique")
        seen[s.name] = str(s.source)
    return scenes


def _check_budget(time_limit, iterations, runs, seed):
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise InputError(f"runs: expected an integer >= 1, got {runs!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: expected an integer >= 0, got {seed!r}")
    if time_limit is not None and (isinstance(time_limit, bool) or not isinstance(time_limit, (int, float))
                                   or not math.isfinite(time_limit) or time_limit <= 0):
        raise InputError(f"time_limit: expected a finite number of seconds > 0, got {time_limit!r}")
    if iterations is not None and (isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer))
                                   or iterations < 1):
        raise InputError(f"iterations: expected an integer >= 1, got {iterations!r}")


def run_comparison(scene_paths: Sequence, planners: Sequence[str] = DEFAULT_PLANNERS, runs: int = 5,
                   time_limit: float | None = None, iterations: int | None = None, seed: int = 0,
                   progress: Progress | None = None, *, ompl: dict | None = None,
                   plan_options: PlanOptions | None = None, workers: int = 1, dask: str | None = None,
                   run_timeout: float | None = None, store: str | PathLike[str] | RunStore | None = None,
                   resume: bool = False, plans_dir: str | PathLike[str] | None = None) -> ComparisonResult:
    """Plan every scene with every planner and re-check every plan.

    Parameters
    ----------
    scene_paths : sequence of scene files (or :class:`~mcdpr_ompl.scene.Scene` objects); scene
        names must be unique.
    planners : planner specs, ``"greedy"``, ``"ompl:<Name>"`` or ``"auto[:<Name>]"`` (:func:`parse_planner_spec`).
    runs : seeded runs of each sampling planner per scene (seeds ``seed .. seed + runs - 1``);
        the greedy planner runs once (seed ``seed``).
    time_limit [s], iterations : budget of the sampling planners (see the module doc); None keeps
        the default of :class:`~mcdpr_ompl.options.OmplOptions`.
    seed : first seed.
    progress : called as ``progress(done, total, record)`` after each run (``done`` counts the
        runs taken from the store on a resume).
    ompl : further sampling-planner options (fields of :class:`~mcdpr_ompl.options.OmplOptions`, e.g. ``base_model``);
        ``planner``, ``time_limit`` and ``iterations`` come from the arguments.
    plan_options : base :class:`PlanOptions` (greedy/platform parameters, smoothing, mu_min); its
        planner, seed and timings are replaced per run and the OMPL budget and ``ompl`` options
        merged in. Default: ``PlanOptions.from_scene(scene)`` for each scene, so a scene's
        ``[planner.*]`` tables apply exactly as in ``mcdpr plan``.
    workers : processes running the plans (1: this process, unless ``run_timeout`` is set).
    dask : address of a Dask scheduler to run the plans on instead (``workers`` is then ignored).
    run_timeout [s] : wall-clock cap per run (outcome ``"timeout"``); None: none.
    store : the campaign's ``runs.jsonl`` (a path or a :class:`~mcdpr_ompl.campaign.RunStore`);
        every finished run is appended at once.
    resume : skip the runs whose identity the store already holds. Without it, a store that
        holds runs is an :class:`InputError` (nothing is overwritten).
    plans_dir : write the plan of every run that verified there (:func:`plan_file_name`,
        atomically, as it finishes; on a resume, the runs taken from the store are not planned again).

    Returns
    -------
    ComparisonResult
        Rows in job order (scene, planner, run), whatever order the runs finished in.

    Raises
    ------
    InputError
        Unknown planner specs or option keys, bad budgets, unreadable or duplicate scenes, a
        store that holds runs without ``resume`` (all checked before the first run).
    """
    _check_budget(time_limit, iterations, runs, seed)
    if isinstance(planners, str):
        planners = [planners]
    specs = [("greedy" if k == "greedy" else "auto" if k == "auto" and n == OmplOptions.planner else f"{k}:{n}", k, n)
             for k, n in map(parse_planner_spec, planners)]
    if not specs:
        raise InputError("compare: no planners given")
    if len({s for s, _, _ in specs}) != len(specs):
        raise InputError(f"compare: duplicate planner specs in {list(planners)!r}")
    extra = dict(ompl or {})
    clash = sorted({"planner", "time_limit", "iterations"} & set(extra))
    if clash:
        raise InputError(f"compare: ompl options {clash} come from the planner spec and the budget arguments")
    unknown = sorted(set(extra) - set(option_dict(OmplOptions())))
    if unknown:
        raise InputError(f"compare: unknown ompl option(s) {', '.join(unknown)}; known: {', '.join(option_dict(OmplOptions()))}")
    if not isinstance(resume, bool):
        raise InputError(f"resume: expected true or false, got {resume!r}")
    budget = {}
    if time_limit is not None:
        budget["time_limit"] = float(time_limit)
    if iterations is not None:
        budget["iterations"] = int(iterations)
    scenes = _scenes(scene_paths)

    def options(sc, kind, k, o):
        # the scene's [planner.*] tables as `mcdpr plan` reads them, unless the caller gave options
        over = dict(planner=kind, seed=int(seed) + k, timings=True, ompl=o)
        if plan_options is not None:
            opts = replace_options(plan_options, **over)
        else:
            opts = PlanOptions.from_scene(sc, **over)
        if kind != "greedy" and iterations is not None:
            # an iteration-bounded campaign: the raised tries end on their iterations too (their
            # quick wall-clock cap would make the plans depend on the machine's load)
            opts = iteration_bound(opts)
        return opts

    jobs = []
    for sc in scenes:
        for spec, kind, name in specs:
            n = 1 if kind == "greedy" else int(runs)
            for k in range(n):
                o = {**extra, **budget, "planner": name} if kind != "greedy" else {}
                opts = options(sc, kind, k, o)
                jobs.append((run_identity(sc, spec, opts, run_timeout), sc, spec, kind, k, opts))
    if store is not None and not isinstance(store, RunStore):
        store = RunStore(store)
    recorded = store.load() if store is not None else {}
    if recorded and not resume:
        raise InputError(f"{store.path} already holds {len(recorded)} finished run(s): pass --resume to finish "
                         "that campaign, --restart to discard it, or choose another --out")
    config = {"runs": int(runs), "time_limit": time_limit, "iterations": iterations, "seed": int(seed),
              "ompl": extra, "ompl_resolved": {k: v for k, v in {**option_dict(OmplOptions()), **extra, **budget}.items()
                                               if k != "planner"},
              "workers": None if dask is not None else int(workers), "dask": dask, "run_timeout": run_timeout,
              "date": datetime.now().strftime("%Y-%m-%d %H:%M:%S"), "host": socket.gethostname()}
    info = {sc.name: {"path": str(sc.source), "obstacles": len(sc.obstacles), "waypoints": len(sc.waypoints)}
            for sc in scenes}
    for _, sc, _, kind, _, opts in jobs:
        if kind != "greedy":
            info[sc.name]["ompl_resolved"] = {k: v for k, v in option_dict(opts.ompl).items() if k != "planner"}
    by_key = {key: (sc, spec, kind, k, opts) for key, sc, spec, kind, k, opts in jobs}
    done: dict[str, RunRecord] = {key: _record_from_entry(recorded[key]) for key in by_key if key in recorded}
    config["resumed_runs"] = len(done)
    config["other_runs"] = sum(1 for key in recorded if key not in by_key)
    todo = [j for j in jobs if j[0] not in done]
    bounds = {sc.name: mu_bound(sc) for sc in {j[1].name: j[1] for j in todo}.values()}
    keep = plans_dir is not None
    if keep:
        plans_dir = Path(plans_dir)
        plans_dir.mkdir(parents=True, exist_ok=True)
    work = [Job(key, execute_run, (sc, spec, kind, opts, k, bounds[sc.name], keep))
            for key, sc, spec, kind, k, opts in todo]

    def finished(out: Outcome):
        sc, spec, kind, k, opts = by_key[out.key]
        rec = out.value if out.status == "done" else _lost_record(sc, spec, kind, k, int(opts.seed), out)
        if keep and out.status == "done":
            rec, plan = rec
            if plan is not None:
                write_plan(plans_dir / plan_file_name(rec, out.key), plan)
        if store is not None:
            store.append(_record_entry(out.key, rec, out.attempts))
        done[out.key] = rec
        if progress is not None:
            progress(len(done), len(jobs), rec)

    run_jobs(work, finished, workers=workers, dask=dask, timeout=run_timeout)
    rows = [done[key] for key, *_ in jobs]
    return ComparisonResult(rows=rows, scenes=[s.name for s in scenes], planners=[s for s, _, _ in specs],
                            config=config, scene_info=info)


# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CampaignSpec:
    """A campaign in one file (TOML; see ``docs/formats.md``): every field may be left out.

    scenes : scene files (relative paths are read from the spec file's folder);
    random : ``{"count", "seed", "obstacles", "waypoints"}`` seeded random scenes
        (:func:`mcdpr_ompl.random_scene.campaign_scenes`), or None;
    planners, runs, seed, time_limit, iterations, objective, run_timeout, workers : as the ``mcdpr
        compare`` options of the same names (None: the command line's value or its default).
    """

    scenes: tuple[Path, ...] = ()
    random: dict | None = None
    planners: tuple[str, ...] | None = None
    runs: int | None = None
    seed: int | None = None
    time_limit: float | None = None
    iterations: int | None = None
    objective: str | None = None
    run_timeout: float | None = None
    workers: int | None = None


_SPEC_KEYS = ("scenes", "random", "planners", "runs", "seed", "time_limit", "iterations", "objective", "run_timeout",
              "workers")
_RANDOM_KEYS = ("count", "seed", "obstacles", "waypoints")


def load_campaign_spec(path: str | PathLike[str]) -> CampaignSpec:
    """Read a campaign spec file; any problem is an :class:`InputError` naming the key."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"--spec {path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"--spec {path}: cannot read ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"--spec {path}: not valid TOML ({exc})") from None
    bad = sorted(set(doc) - set(_SPEC_KEYS))
    if bad:
        raise InputError(f"--spec {path}: unknown key(s) {', '.join(bad)}; known: {', '.join(_SPEC_KEYS)}")

    def fail(key, rule):
        return InputError(f"--spec {path}: {key} {rule}, got {doc.get(key)!r}")

    def integer(key, low, tbl=None, name=None):
        v = (doc if tbl is None else tbl).get(key)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise InputError(f"--spec {path}: {name or key} must be an integer >= {low}, got {v!r}")
        return v

    def seconds(key):
        v = doc.get(key)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise fail(key, "must be a number of seconds > 0")
        return float(v)

    scenes = doc.get("scenes", [])
    if not isinstance(scenes, list) or not all(isinstance(x, str) and x for x in scenes):
        raise fail("scenes", "must be a list of scene file names")
    planners = doc.get("planners")
    if planners is not None:
        if not isinstance(planners, list) or not planners or not all(isinstance(x, str) for x in planners):
            raise fail("planners", "must be a non-empty list of planner specs like \"greedy\", \"ompl:RRTConnect\"")
        for p in planners:
            parse_planner_spec(p)
    objective = doc.get("objective")
    if objective is not None and objective not in OBJECTIVES:
        raise fail("objective", f"must be one of {', '.join(OBJECTIVES)}")
    rnd = doc.get("random")
    if rnd is not None:
        if not isinstance(rnd, dict):
            raise fail("random", "must be a table with count, seed, obstacles, waypoints")
        extra = sorted(set(rnd) - set(_RANDOM_KEYS))
        if extra:
            raise InputError(f"--spec {path}: unknown key(s) random.{', random.'.join(extra)}; known: "
                             f"{', '.join(_RANDOM_KEYS)}")
        if "count" not in rnd:
            raise InputError(f"--spec {path}: random.count is missing (the number of random scenes)")
        rnd = {"count": integer("count", 1, rnd, "random.count"), "seed": integer("seed", 0, rnd, "random.seed") or 0,
               "obstacles": integer("obstacles", 0, rnd, "random.obstacles"),
               "waypoints": integer("waypoints", 2, rnd, "random.waypoints")}
        rnd = {k: v for k, v in rnd.items() if v is not None}
    base = path.resolve().parent
    return CampaignSpec(scenes=tuple((base / x) if not Path(x).is_absolute() else Path(x) for x in scenes),
                        random=rnd, planners=None if planners is None else tuple(planners),
                        runs=integer("runs", 1), seed=integer("seed", 0), time_limit=seconds("time_limit"),
                        iterations=integer("iterations", 1), objective=objective, run_timeout=seconds("run_timeout"),
                        workers=integer("workers", 1))


def random_scenes(random: dict | None) -> list[Scene]:
    """The random scenes of a spec's ``random`` table (none for None)."""
    if not random:
        return []
    return campaign_scenes(random["count"], random.get("seed", 0), random.get("obstacles", 3),
                           random.get("waypoints", 3))


class _Progress:
    """A bar on a terminal (runs done/total, failures, ETA), else one line per finished run."""

    def __init__(self, quiet: bool, stream=None):
        self.quiet = quiet
        self.stream = stream or sys.stdout
        self.bar = None
        self.failures = 0
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, done, total, r: RunRecord):
        if self.quiet:
            return
        if not r.success:
            self.failures += 1
        if self.tty:
            if self.bar is None:
                from tqdm import tqdm
                self.bar = tqdm(total=total, initial=done - 1, unit="run", file=self.stream, dynamic_ncols=True)
            self.bar.set_postfix_str(f"{self.failures} not solved, last: {r.scene} {r.planner} #{r.run}", refresh=False)
            self.bar.update(1)
            return
        what = (f"µ min {r.mu_min:.2f} N" if r.success else f"{r.outcome}: {r.failure_reason[:90]}")
        print(f"[{done}/{total}] {r.scene} {r.planner} run {r.run} (seed {r.seed}): {r.time_s:.2f} s, {what}",
              file=self.stream, flush=True)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def compare_main(scene_paths: Sequence, planners: Sequence[str] = DEFAULT_PLANNERS, runs: int = 5,
                 time_limit: float | None = None, iterations: int | None = None,
                 out_dir: str | PathLike[str] | None = None, seed: int = 0, *, quiet: bool = False,
                 workers: int = 1, dask: str | None = None, run_timeout: float | None = None,
                 resume: bool = False, restart: bool = False, random: dict | None = None,
                 objective: str | None = None, keep_plans: bool = False) -> int:
    """The ``mcdpr compare`` command: run, print the table, write the results; returns 0 (130 if interrupted).

    Writes into ``out_dir`` (created if missing; default ``compare-out``): ``runs.jsonl`` (each
    run as it finishes), then ``comparison.csv``, ``comparison.json``, ``comparison.md`` and
    ``ompl/<scene>.log`` (for ``ompl_benchmark_statistics OUT/ompl/*.log -d OUT/benchmark.db``),
    all rebuilt from ``runs.jsonl``. ``resume`` finishes the campaign recorded there; ``restart``
    discards it first. ``random`` adds seeded random scenes (``{"count", "seed", ...}``, see
    :class:`CampaignSpec`). Progress: a bar on a terminal, else one line per run, none if
    ``quiet``. ``objective``: the sampling planners' optimisation objective (one of
    :data:`~mcdpr_ompl.options.OBJECTIVES`; None: the default, ``mu``). ``keep_plans``: every verified
    plan is also written to ``OUT/plans/`` (:func:`plan_file_name`). Bad input raises :class:`InputError` (exit 2 in the CLI); a KeyboardInterrupt
    (Ctrl-C, or SIGTERM turned into one by the CLI) stops the campaign: the finished runs stay in
    ``runs.jsonl`` and 130 is returned.
    """
    out = Path(out_dir) if out_dir is not None else Path("compare-out")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a folder")
    if resume and restart:
        raise InputError("--resume and --restart exclude each other")
    scenes = list(scene_paths) + random_scenes(random)
    store = RunStore(out / RUNS_FILE)
    if restart:
        _scenes(scenes)          # bad input is reported before anything is discarded
        store.clear()
        if (out / "plans").is_dir():       # the plans --keep-plans wrote for the discarded runs
            for p in (out / "plans").glob("*.json"):
                p.unlink()
    progress = _Progress(quiet)
    try:
        res = run_comparison(scenes, planners, runs, time_limit, iterations, seed, progress, workers=workers,
                             dask=dask, run_timeout=run_timeout, store=store, resume=resume,
                             ompl=None if objective is None else {"objective": objective},
                             plans_dir=out / "plans" if keep_plans else None)
    except KeyboardInterrupt:
        progress.close()
        n = len(store.load())
        print(f"interrupted: {n} finished run(s) are in {store.path}; the same command with --resume finishes "
              "the campaign", file=sys.stderr)
        return 130
    progress.close()
    (out / "ompl").mkdir(parents=True, exist_ok=True)
    paths = [store.path, res.write_csv(out / "comparison.csv"), res.write_json(out / "comparison.json"),
             res.write_markdown(out / "comparison.md")]
    logs = res.write_ompl_logs(out / "ompl")
    print(res.markdown_table(), end="")
    if res.config.get("resumed_runs"):
        print(f"resumed: {res.config['resumed_runs']} of {len(res.rows)} runs were taken from {store.path}")
    if res.config.get("other_runs"):
        print(f"note: {store.path} also holds {res.config['other_runs']} run(s) of other scenes, planners or options; "
              "they stay there but are not in these tables")
    if keep_plans:
        paths.append(out / "plans")
    print("written: " + ", ".join(str(p) for p in paths + logs))
    print(f"OMPL database: ompl_benchmark_statistics {out / 'ompl'}/*.log -d {out / 'benchmark.db'}")
    return 0
