"""The plan: the product of a planning run, typed, and the only reader and writer of ``mcdpr-plan/1``.

A :class:`Plan` holds the scene it was made for (name, floor, obstacles, robot, way-points and
their tasks), the dense :class:`Samples`, one :class:`SegmentRecord` per way-point pair (which
planner produced it, its statistics and its search history: a :class:`GreedyHistory` or an
:class:`OmplHistory`) and the :class:`PlanStats`.

:meth:`Plan.to_dict` / :meth:`Plan.from_dict` convert to and from the JSON structure of
``docs/formats.md`` (unchanged on disk; files written before the segment records named their
planner still read, the planner is then taken from the plan's own ``planner``);
:meth:`Plan.to_json` / :meth:`Plan.from_json` add the text, :meth:`Plan.write` /
:meth:`Plan.read` the file (atomic write, via :mod:`.planfile`, which does I/O only).

Shapes: T samples, L way-points, M obstacles, K iterations of a greedy search; units SI (m, rad, N).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path, PurePath
from typing import Any, Mapping

import numpy as np

from .errors import InputError, PlanFileError
from .planfile import atomic_write_text, read_text
from .robot import Robot

__all__ = ["FORMAT", "Samples", "GreedyHistory", "OmplHistory", "SegmentRecord", "PlanStats", "Plan", "as_plan",
           "read_plan", "write_plan", "plan_to_json"]

FORMAT = "mcdpr-plan/1"
_REQUIRED = ("format", "scene", "planner", "robot", "waypoints", "samples", "segments", "stats")
_TOP_KEYS = ("format", "scene", "planner", "robot", "waypoints", "tasks", "floor", "obstacles", "samples",
             "segments", "stats")


# ------------------------------------------------------------------------------------ helpers
def _array(value: Any, name: str, shape: tuple, *, dtype=np.float64) -> np.ndarray:
    """``value`` as a finite array of ``shape`` (None = any length), else InputError naming ``name``."""
    try:
        a = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError):
        raise InputError(f"{name}: must be a numeric array of shape {_fmt(shape)}") from None
    if a.size == 0 and len(shape) > 1 and a.ndim == 1:
        a = a.reshape((0,) + tuple(s or 0 for s in shape[1:]))
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        raise InputError(f"{name}: expected shape {_fmt(shape)}, got {a.shape}")
    if a.dtype.kind == "f" and not np.isfinite(a).all():
        raise InputError(f"{name}: every value must be finite (got NaN or inf)")
    return a


def _fmt(shape: tuple) -> str:
    return str(tuple("N" if s is None else s for s in shape)).replace("'", "")


def _jsonable(obj: Any):
    """Plain JSON data: numpy arrays and scalars converted, non-finite floats as None."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def _mapping(value: Any, name: str) -> dict:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise InputError(f"{name} must be a mapping")
    return dict(value)


# ------------------------------------------------------------------------------------ samples
@dataclass(frozen=True, eq=False)
class Samples:
    """The dense path: T configurations, consecutive ones close enough to be checked as moves.

    t : ndarray, shape (T,)
        Path parameter (the sample index) until the plan is timed, then seconds.
    segment : ndarray of int, shape (T,)
        Way-point pair i of each sample (segment i runs from way-point i to i + 1).
    bases : ndarray, shape (T, 4, 3)
        x [m], y [m], yaw [rad] of each base.
    platform : ndarray, shape (T, 3) [m]
    mu : ndarray, shape (T,) [N]
        Capacity margin of each sample.
    """

    t: np.ndarray
    segment: np.ndarray
    bases: np.ndarray
    platform: np.ndarray
    mu: np.ndarray

    @classmethod
    def empty(cls) -> "Samples":
        return cls(np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros((0, 4, 3)), np.zeros((0, 3)), np.zeros(0))

    @classmethod
    def from_dict(cls, d: Any, where: str = "plan.samples") -> "Samples":
        """Checked arrays from the plan format's ``samples`` mapping (``t`` and ``segment`` may be absent)."""
        if d is None or (isinstance(d, Mapping) and not d):
            return cls.empty()
        if not isinstance(d, Mapping):
            raise InputError(f"{where}: missing or not a mapping")
        if "mu" not in d:
            raise InputError(f"{where}: missing key 'mu'")
        mu = _array(d["mu"], f"{where}.mu", (None,))
        n = mu.shape[0]
        missing = [k for k in ("bases", "platform") if k not in d]
        if missing:
            raise InputError(f"{where}: missing key(s) {', '.join(repr(k) for k in missing)}")
        bases = _array(d["bases"], f"{where}.bases", (n, 4, 3))
        platform = _array(d["platform"], f"{where}.platform", (n, 3))
        t = _array(d["t"], f"{where}.t", (n,)) if "t" in d else np.arange(n, dtype=np.float64)
        seg = _array(d["segment"], f"{where}.segment", (n,)) if "segment" in d else np.zeros(n)
        if np.any(seg != np.round(seg)):
            raise InputError(f"{where}.segment: expected integer segment indices")
        return cls(t, seg.astype(np.int64), bases, platform, mu)

    def to_dict(self) -> dict:
        return {"t": self.t, "segment": self.segment, "bases": self.bases, "platform": self.platform, "mu": self.mu}

    def __len__(self) -> int:
        return int(self.mu.shape[0])


# ---------------------------------------------------------------------------------- histories
@dataclass(eq=False)
class GreedyHistory:
    """The greedy base search of one segment (Algorithm 1), iteration by iteration.

    mu : ndarray, shape (K,) [N]
        µ at each iteration, the platform at the segment's target (in a segment the greedy planner
        routed through via points, at the target of the leg: a via point, then the next).
    bases : ndarray, shape (K, 4, 3), or None
        The bases at each iteration.
    step_sizes : ndarray, shape (K, 4) [m], or None
        Grid radius d_j of each base at each iteration.
    step_reductions, refinements : int
        How often a blocked base's step was reduced; how often the whole grid was refined.
    candidates : list of K-1 (or K) lists of 4 arrays (C_j, 2) [m], or None
        Each base's free candidate positions, per search step: K - 1 of them are shown with the
        step k -> k + 1 (first at iteration 1), K of them at iteration k (first at 0).
    extra : dict
        Keys this type does not know, kept as read.
    """

    kind = "greedy"
    mu: np.ndarray
    bases: np.ndarray | None = None
    step_sizes: np.ndarray | None = None
    step_reductions: int = 0
    refinements: int = 0
    candidates: list | None = None
    extra: dict = field(default_factory=dict)

    @property
    def first_candidate_iteration(self) -> int:
        return 0 if self.candidates is None else self.mu.shape[0] - len(self.candidates)

    @classmethod
    def from_dict(cls, d: Mapping, where: str) -> "GreedyHistory":
        d = dict(d)
        d.pop("kind", None)
        mu = _array(d.pop("mu", []), f"{where}.mu", (None,))
        k = mu.shape[0]
        raw_b = d.pop("bases", None)
        bases = _array(raw_b, f"{where}.bases", (k, 4, 3)) if raw_b is not None and len(raw_b) > 0 else None
        raw_s = d.pop("step_sizes", None)
        steps = _array(raw_s, f"{where}.step_sizes", (k, 4)) if raw_s is not None and len(raw_s) > 0 else None
        raw = d.pop("candidates", None)
        cands = None
        if raw is not None and len(raw) > 0:
            if len(raw) not in (k - 1, k):
                raise InputError(f"{where}.candidates: expected {k - 1} (or {k}) search steps for {k} iterations, "
                                 f"got {len(raw)}")
            cands = []
            for it, per_base in enumerate(raw):
                if len(per_base) != 4:
                    raise InputError(f"{where}.candidates[{it}]: expected one list per base (4)")
                cands.append([_array(pts, f"{where}.candidates[{it}][{j}]", (None, 2)) if len(pts)
                              else np.zeros((0, 2)) for j, pts in enumerate(per_base)])
        return cls(mu, bases, steps, int(d.pop("step_reductions", 0) or 0), int(d.pop("refinements", 0) or 0),
                   cands, d)

    def to_dict(self) -> dict:
        def listed(v):
            return [] if v is None else v
        return {"kind": self.kind, "mu": self.mu, "bases": listed(self.bases), "step_sizes": listed(self.step_sizes),
                "step_reductions": self.step_reductions, "refinements": self.refinements,
                "candidates": listed(self.candidates), **self.extra}


@dataclass(eq=False)
class OmplHistory:
    """The sampling planner's search on one segment, summed over its sub-problems.

    planner : OMPL planner name; sub_problems : how many were solved.
    iterations, tree_states, motion_checks, n_states : int
        Summed over the sub-problems (n_states: states of the dense path).
    exact : every sub-problem ended with an exact solution.
    mu_min [N] : the smallest µ of the planner's own paths (before smoothing).
    tree_edges : ndarray, shape (E, 2, 3) [m]
        A sparse sample of the trees' edges, as platform positions.
    time_to_first_solution_s, solve_time_s [s] : summed (None without timings).
    best_cost : ndarray, shape (C, 2), or None
        [time_s, cost] whenever the best cost improved (None without timings).
    extra : dict
        Keys this type does not know, kept as read.
    """

    kind = "ompl"
    planner: str | None = None
    sub_problems: int = 0
    iterations: int = 0
    tree_states: int = 0
    motion_checks: int = 0
    n_states: int = 0
    exact: bool = True
    mu_min: float = math.nan
    tree_edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3)))
    time_to_first_solution_s: float | None = None
    solve_time_s: float | None = None
    best_cost: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    _ORDER = ("planner", "sub_problems", "iterations", "tree_states", "motion_checks", "n_states", "exact",
              "mu_min", "tree_edges", "time_to_first_solution_s", "solve_time_s", "best_cost")

    @classmethod
    def from_dict(cls, d: Mapping, where: str) -> "OmplHistory":
        d = dict(d)
        d.pop("kind", None)
        kw = {}
        if "planner" in d:
            v = d.pop("planner")
            kw["planner"] = None if v is None else str(v)
        for name in ("sub_problems", "iterations", "tree_states", "motion_checks", "n_states"):
            if name in d:
                kw[name] = int(d.pop(name) or 0)
        if "exact" in d:
            kw["exact"] = bool(d.pop("exact"))
        if "mu_min" in d:
            v = d.pop("mu_min")
            kw["mu_min"] = math.nan if v is None else float(v)
        kw["tree_edges"] = _array(d.pop("tree_edges", []), f"{where}.tree_edges", (None, 2, 3))
        for name in ("time_to_first_solution_s", "solve_time_s"):
            if name in d:
                v = d.pop(name)
                kw[name] = None if v is None else float(v)
        if "best_cost" in d:
            kw["best_cost"] = _array(d.pop("best_cost"), f"{where}.best_cost", (None, 2))
        return cls(**kw, extra=d)

    def to_dict(self) -> dict:
        out = {"kind": self.kind}
        for name in self._ORDER:
            v = getattr(self, name)
            if v is not None or name == "planner":
                out[name] = v
        return {**out, **self.extra}


History = GreedyHistory | OmplHistory


def _history_from_dict(d: Any, planner: str, where: str) -> History | None:
    if d is None:
        return None
    if not isinstance(d, Mapping):
        raise InputError(f"{where} must be a mapping")
    kind = d.get("kind") or ("greedy" if planner == "greedy" else "ompl" if planner.startswith("ompl") else None)
    if kind is None:            # a plan file of unknown origin: the greedy history is the one with µ per iteration
        kind = "greedy" if "mu" in d else "ompl"
    if kind not in ("greedy", "ompl"):
        raise InputError(f"{where}.kind: expected 'greedy' or 'ompl', got {kind!r}")
    try:
        return (GreedyHistory if kind == "greedy" else OmplHistory).from_dict(d, where)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{where}: malformed value ({exc})") from None


# ---------------------------------------------------------------------------------- segments
@dataclass(eq=False)
class SegmentRecord:
    """How one way-point pair (``index`` -> ``index + 1``) was planned.

    index, to : int
        The way-points it joins (``from`` and ``to`` in the file).
    planner : str
        The planner that produced it: ``"greedy"`` or ``"ompl:<Name>"``.
    sample_start, sample_stop : int
        Its samples are ``samples[sample_start:sample_stop]`` (the first segment includes sample 0).
    iterations : int
        Greedy iterations, or OMPL iterations summed over the sub-problems.
    mu_before, mu_after [N] : µ at the target way-point with the bases as they start / end.
    mu_min [N] : smallest µ over the segment's samples.
    history : GreedyHistory, OmplHistory or None
    time_s : dict of stage -> seconds, or None (``--no-timings``)
    details : dict
        The planner's own statistics (greedy: ``attempt``, ``params``, ``relay_pieces``,
        ``step_reductions``, smoothing counts; OMPL: ``attempt``, ``sub_problems``, ...).
    """

    index: int
    to: int
    planner: str
    sample_start: int = 0
    sample_stop: int = 0
    iterations: int = 0
    mu_before: float = math.nan
    mu_after: float = math.nan
    mu_min: float = math.nan
    history: History | None = None
    time_s: dict | None = None
    details: dict = field(default_factory=dict)

    @property
    def kind(self) -> str:
        """``"greedy"`` or ``"ompl"``."""
        return self.planner.split(":", 1)[0]

    @classmethod
    def from_dict(cls, d: Any, plan_planner: str, where: str, i: int) -> "SegmentRecord":
        if not isinstance(d, Mapping):
            raise InputError(f"{where}: expected a mapping")
        d = dict(d)
        planner = str(d.pop("planner", None) or plan_planner or "")
        try:
            rec = cls(index=int(d.pop("from", i)), to=int(d.pop("to", i + 1)), planner=planner,
                      sample_start=int(d.pop("sample_start", 0)), sample_stop=int(d.pop("sample_stop", 0)),
                      iterations=int(d.pop("iterations", 0) or 0),
                      mu_before=_float(d.pop("mu_before", None)), mu_after=_float(d.pop("mu_after", None)),
                      mu_min=_float(d.pop("mu_min", None)))
        except (TypeError, ValueError) as exc:
            raise InputError(f"{where}: {exc}") from None
        rec.history = _history_from_dict(d.pop("history", None), planner, f"{where}.history")
        t = d.pop("time_s", None)
        rec.time_s = None if t is None else _mapping(t, f"{where}.time_s")
        rec.details = d
        return rec

    def to_dict(self) -> dict:
        out = {"from": self.index, "to": self.to, "planner": self.planner, "iterations": self.iterations,
               "mu_before": self.mu_before, "mu_after": self.mu_after, **self.details}
        if self.history is not None:
            out["history"] = self.history.to_dict()
        out.update(sample_start=self.sample_start, sample_stop=self.sample_stop, mu_min=self.mu_min)
        if self.time_s is not None:
            out["time_s"] = self.time_s
        return out


def _float(v) -> float:
    return math.nan if v is None else float(v)


# ------------------------------------------------------------------------------------- stats
@dataclass(eq=False)
class PlanStats:
    """Summary of a plan.

    success : the plan joins every way-point (False: a partial plan, never to be executed).
    validated : the validation gate passed it when it was made.
    mu_min, mu_mean [N] : over the samples.
    base_path_length : ndarray, shape (4,) [m] — planar path length of each base.
    platform_path_length [m] : 3-D.
    n_samples, seed : int.
    timed : ``samples.t`` are seconds (a time-parameterised plan).
    plan_time_s [s], stage_time_s {stage: s} : wall-clock times (None with ``--no-timings``).
    mu_bound [N] : the scene's µ bound the plan's thresholds were raised towards (None without).
    clearance [m] : the clearance every segment was planned with (the smallest over the segments;
        None in older plans, read as 0 by ``mcdpr verify``).
    extra : further keys (e.g. ``duration_s`` of a timed plan), kept as read.
    """

    success: bool = True
    mu_min: float = math.nan
    mu_mean: float = math.nan
    base_path_length: np.ndarray = field(default_factory=lambda: np.zeros(4))
    platform_path_length: float = math.nan
    n_samples: int = 0
    seed: int | None = None
    timed: bool = False
    validated: bool = False
    plan_time_s: float | None = None
    stage_time_s: dict | None = None
    mu_bound: float | None = None
    clearance: float | None = None
    extra: dict = field(default_factory=dict)

    _KNOWN = ("success", "mu_min", "mu_mean", "base_path_length", "platform_path_length", "n_samples", "seed",
              "timed", "validated", "plan_time_s", "stage_time_s", "mu_bound", "clearance")

    @classmethod
    def from_dict(cls, d: Any, where: str = "plan.stats") -> "PlanStats":
        d = _mapping(d, where)
        kw = {k: d.pop(k) for k in cls._KNOWN if k in d}
        try:
            for k in ("success", "timed", "validated"):
                if k in kw:
                    kw[k] = bool(kw[k])
            for k in ("mu_min", "mu_mean", "platform_path_length", "mu_bound", "clearance"):
                if k in kw:
                    kw[k] = _float(kw[k])
            for k in ("n_samples",):
                if k in kw:
                    kw[k] = int(kw[k])
            if "base_path_length" in kw:
                kw["base_path_length"] = _array(kw["base_path_length"], f"{where}.base_path_length", (None,))
        except InputError:
            raise
        except (TypeError, ValueError) as exc:
            raise InputError(f"{where}: {exc}") from None
        return cls(**kw, extra=d)

    def to_dict(self) -> dict:
        out = {k: getattr(self, k) for k in self._KNOWN}
        for k in ("plan_time_s", "stage_time_s", "mu_bound", "clearance"):
            if out[k] is None:
                del out[k]
        return {**out, **self.extra}


# --------------------------------------------------------------------------------------- plan
@dataclass(frozen=True)
class Obstacle:
    """A vertical cylinder of the plan's scene: name, center (x, y) [m], radius [m], height [m]."""

    name: str
    center: tuple[float, float]
    radius: float
    height: float


@dataclass(eq=False)
class Plan:
    """A plan: the scene it was made for, the dense samples, per-segment records and statistics.

    scene, planner : str
        Scene name; ``"greedy"`` or ``"ompl:<Name>"`` (the planner of the run; each segment names
        its own in :attr:`SegmentRecord.planner`).
    robot : Robot
    waypoints : ndarray, shape (L, 3) [m]; tasks : tuple of L (str or None)
    bounds : ndarray, shape (4,) [m], or None
        Floor xmin, ymin, xmax, ymax.
    obstacles : tuple of Obstacle
    samples : Samples; segments : tuple of SegmentRecord; stats : PlanStats
    extra : dict
        Top-level keys of a file that this type does not know, kept as read.
    """

    scene: str
    planner: str
    robot: Robot
    waypoints: np.ndarray
    tasks: tuple
    bounds: np.ndarray | None
    obstacles: tuple
    samples: Samples
    segments: tuple
    stats: PlanStats
    extra: dict = field(default_factory=dict)

    # ---- views
    @property
    def n_samples(self) -> int:
        return len(self.samples)

    @property
    def timed(self) -> bool:
        return bool(self.stats.timed)

    @property
    def obstacle_names(self) -> tuple:
        return tuple(o.name for o in self.obstacles)

    @property
    def obstacle_centers(self) -> np.ndarray:
        """(M, 2) [m]"""
        return np.asarray([o.center for o in self.obstacles], dtype=np.float64).reshape(-1, 2)

    @property
    def obstacle_radii(self) -> np.ndarray:
        """(M,) [m]"""
        return np.asarray([o.radius for o in self.obstacles], dtype=np.float64)

    @property
    def obstacle_heights(self) -> np.ndarray:
        """(M,) [m]"""
        return np.asarray([o.height for o in self.obstacles], dtype=np.float64)

    def floor_bounds(self) -> np.ndarray:
        """The floor (4,) [m]; from the data's extents (1 m around them) when the plan has none."""
        if self.bounds is not None:
            return self.bounds
        s = self.samples
        xy = np.concatenate([s.bases[:, :, :2].reshape(-1, 2), s.platform[:, :2], self.waypoints[:, :2],
                             self.obstacle_centers])
        if xy.shape[0] == 0:
            return np.array([0.0, 0.0, 1.0, 1.0])
        lo, hi = xy.min(axis=0) - 1.0, xy.max(axis=0) + 1.0
        return np.array([lo[0], lo[1], hi[0], hi[1]])

    def segment_robots(self) -> tuple:
        """The robot of each segment: :attr:`robot` with the platform mass the segment records
        (``platform_mass`` in its record when a payload was carried; else the robot's own)."""
        out = []
        n = max(len(self.waypoints) - 1, 0)
        masses = {r.index: r.details.get("platform_mass") for r in self.segments}
        for i in range(n):
            m = masses.get(i)
            if m is not None:
                if isinstance(m, bool) or not isinstance(m, (int, float)) or not math.isfinite(m) or m < 0:
                    raise InputError(f"plan segment {i}: platform_mass must be a mass in kg >= 0, got {m!r}")
                m = float(m)
            out.append(self.robot if m is None or m == self.robot.platform_mass
                       else replace(self.robot, platform_mass=m))
        return tuple(out)

    def with_samples(self, samples: Samples, **stats) -> "Plan":
        """A copy with other samples (e.g. timed ones) and some statistics changed or added
        (``n_samples`` follows the new samples unless given)."""
        stats = {"n_samples": len(samples), **stats}
        known = {k: v for k, v in stats.items() if k in PlanStats._KNOWN}
        extra = {k: v for k, v in stats.items() if k not in PlanStats._KNOWN}
        st = replace(self.stats, **known, extra={**self.stats.extra, **extra})
        return replace(self, samples=samples, stats=st)

    # ---- the format
    def to_dict(self) -> dict:
        """The plan-format structure (numpy arrays inside; :meth:`to_json` makes it text)."""
        out = {"format": FORMAT, "scene": self.scene, "planner": self.planner, "robot": self.robot.to_dict(),
               "waypoints": self.waypoints, "tasks": list(self.tasks)}
        if self.bounds is not None:
            out["floor"] = {"bounds": [float(v) for v in self.bounds]}
        out["obstacles"] = [{"name": o.name, "center": list(o.center), "radius": o.radius, "height": o.height}
                            for o in self.obstacles]
        out["samples"] = self.samples.to_dict()
        out["segments"] = [s.to_dict() for s in self.segments]
        out["stats"] = self.stats.to_dict()
        out.update(self.extra)
        return out

    def to_json(self) -> str:
        """Deterministic JSON text (``mcdpr-plan/1``; non-finite floats as null)."""
        return json.dumps(_jsonable(self.to_dict()), indent=1, ensure_ascii=False, allow_nan=False) + "\n"

    def write(self, path) -> Path:
        """Write the plan file atomically (temporary file in the same folder, fsync, rename)."""
        return atomic_write_text(path, self.to_json())

    @classmethod
    def read(cls, path) -> "Plan":
        """Read a plan file (:class:`~mcdpr_ompl.errors.PlanFileError` on anything malformed)."""
        return cls.from_json(read_text(path), source=str(path))

    @classmethod
    def from_json(cls, text: str, source: str = "plan") -> "Plan":
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise PlanFileError(f"{source}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
        if not isinstance(d, dict):
            raise PlanFileError(f"{source}: a plan must be a JSON object")
        if d.get("format") != FORMAT:
            raise PlanFileError(f"{source}: format: expected {FORMAT!r}, got {d.get('format')!r}")
        missing = [k for k in _REQUIRED if k not in d]
        if missing:
            raise PlanFileError(f"{source}: missing key(s) {', '.join(missing)}")
        if not isinstance(d["samples"], dict):
            raise PlanFileError(f"{source}: samples: must be an object")
        missing = [k for k in ("t", "segment", "bases", "platform", "mu") if k not in d["samples"]]
        if missing:
            raise PlanFileError(f"{source}: samples: missing key(s) {', '.join(missing)}")
        try:
            return cls.from_dict(d)
        except PlanFileError:
            raise
        except InputError as exc:
            raise PlanFileError(f"{source}: {exc}") from None

    @classmethod
    def from_dict(cls, d: Any) -> "Plan":
        """A checked Plan from the plan-format structure (JSON-loaded lists or numpy arrays).

        Lenient about what a file must hold (a missing robot is MoPICK's, missing samples are
        none); strict about what is there: wrong shapes, non-finite values, bad obstacles, floor
        or robot raise :class:`~mcdpr_ompl.errors.InputError` naming the key.
        """
        if not isinstance(d, Mapping):
            raise InputError(f"plan: expected a dict, got {type(d).__name__}")
        try:
            robot = Robot.from_dict(d["robot"]) if d.get("robot") is not None else Robot()
        except TypeError as exc:
            raise InputError(f"plan.robot: {exc}") from None
        samples = Samples.from_dict(d.get("samples"), "plan.samples")
        wps = _array(d.get("waypoints", []), "plan.waypoints", (None, 3))
        tasks = d.get("tasks")
        if tasks is None:
            tasks = [None] * wps.shape[0]
        if not isinstance(tasks, (list, tuple)) or len(tasks) != wps.shape[0]:
            raise InputError(f"plan.tasks: expected {wps.shape[0]} entries (one per way-point), got {tasks!r}")
        tasks = tuple(None if tk is None else str(tk) for tk in tasks)
        obstacles = d.get("obstacles") or []
        if not isinstance(obstacles, (list, tuple)):
            raise InputError("plan.obstacles must be a list")
        obs, names = [], set()
        for i, ob in enumerate(obstacles):
            if not isinstance(ob, Mapping) or "center" not in ob or "radius" not in ob:
                raise InputError(f"plan.obstacles[{i}]: expected a mapping with center and radius")
            c = _array(ob["center"], f"plan.obstacles[{i}].center", (2,))
            r = float(_array(ob["radius"], f"plan.obstacles[{i}].radius", ()))
            h = float(_array(ob.get("height", 2.0), f"plan.obstacles[{i}].height", ()))
            if r <= 0.0 or h <= 0.0:
                raise InputError(f"plan.obstacles[{i}]: radius and height must be > 0")
            name = str(ob.get("name") or f"obstacle-{i}")
            if name in names:
                name = f"{name}-{i}"
            names.add(name)
            obs.append(Obstacle(name, (float(c[0]), float(c[1])), r, h))
        floor = _mapping(d.get("floor"), "plan.floor")
        bounds = None
        if "bounds" in floor:
            bounds = _array(floor["bounds"], "plan.floor.bounds", (4,))
            if not (bounds[0] < bounds[2] and bounds[1] < bounds[3]):
                raise InputError("plan.floor.bounds: expected xmin < xmax and ymin < ymax")
        planner = str(d.get("planner", "") or "")
        segs = d.get("segments") or []
        if not isinstance(segs, (list, tuple)):
            raise InputError("plan.segments must be a list of mappings")
        segments = tuple(SegmentRecord.from_dict(s, planner, f"plan.segments[{i}]", i) for i, s in enumerate(segs))
        stats = PlanStats.from_dict(d.get("stats"))
        extra = {k: v for k, v in d.items() if k not in _TOP_KEYS}
        return cls(scene=str(d.get("scene", "") or ""), planner=planner, robot=robot, waypoints=wps, tasks=tasks,
                   bounds=bounds, obstacles=tuple(obs), samples=samples, segments=segments, stats=stats,
                   extra=extra)


def as_plan(plan: Any) -> Plan:
    """``plan`` itself, or a checked :class:`Plan` read from a plan-format mapping."""
    if isinstance(plan, (str, PurePath)):
        raise InputError(f"plan: expected a Plan or a plan-format mapping, got the path {str(plan)!r} (read_plan(path) "
                         f"reads a plan file; write_plan(path, plan): the path comes first)")
    return plan if isinstance(plan, Plan) else Plan.from_dict(plan)


def read_plan(path) -> Plan:
    """:meth:`Plan.read`: a checked plan file (PlanFileError, exit status 2, on anything malformed)."""
    return Plan.read(path)


def write_plan(path, plan) -> Path:
    """Write ``plan`` (a :class:`Plan`, or a plan-format mapping) atomically; returns the path."""
    return as_plan(plan).write(path)


def plan_to_json(plan) -> str:
    """:meth:`Plan.to_json` of ``plan`` (a :class:`Plan`, or a plan-format mapping)."""
    return as_plan(plan).to_json()
