"""The validation gate shared by every planner: the rules of the plan format, checked on every sample.

Rules (``docs/formats.md``):

* the platform passes exactly through every way-point, in order (segment i runs from way-point i
  to way-point i+1; its last sample is way-point i+1; the first sample of the plan is way-point 0);
* between consecutive samples no base moves more than :data:`BASE_SPACING` and the platform no
  more than :data:`PLATFORM_SPACING`;
* every sample is collision-free (all rules of :class:`~mcdpr_ompl.geometry.CollisionChecker`),
  and so is every base's straight move between consecutive samples (swept check);
* every sample has µ > 0, and the stored µ equals the recomputed one;
* each base moves along its heading: between two samples the direction of motion lies within
  :data:`HEADING_TOLERANCE_DEG` of the line of the base's mean heading over those samples, or the
  base turns in place (no translation).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .geometry import CollisionChecker, describe
from .motion import BASE_SPACING, HEADING_TOLERANCE_DEG, PLATFORM_SPACING, base_steps, heading_errors
from .statics import capacity_margin, capacity_margin_wrench

__all__ = ["Violation", "ValidationReport", "validate_samples", "validate_plan"]

_SPACING_TOL = 1e-9
_WAYPOINT_TOL = 1e-9
_MU_TOL = 1e-6


@dataclass(frozen=True)
class Violation:
    """One broken rule: ``rule`` (short id), ``sample`` index (or -1), ``segment`` and a message."""

    rule: str
    sample: int
    segment: int
    message: str

    def __str__(self) -> str:
        where = f"sample {self.sample}" if self.sample >= 0 else "plan"
        return f"[{self.rule}] segment {self.segment}, {where}: {self.message}"


@dataclass
class ValidationReport:
    """Result of :func:`validate_samples`: ``ok``, the violations, first ones first (capped per rule),
    and ``counts``, every violation's rule counted (also those past the cap). Violations come in
    through :meth:`add` (per sample) and :meth:`append` (plan-wide), which keep the counts."""

    violations: list[Violation] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.violations

    def add(self, rule: str, idx: np.ndarray, segment: np.ndarray, fmt, limit: int = 5) -> None:
        idx = np.asarray(idx).ravel()
        if idx.size == 0:
            return
        self.counts[rule] = self.counts.get(rule, 0) + int(idx.size)
        for i in idx[:limit]:
            i = int(i)
            seg = int(segment[i]) if 0 <= i < len(segment) else -1
            self.violations.append(Violation(rule, i, seg, fmt(i)))

    def append(self, v: Violation) -> None:
        """One violation found on its own (a plan-wide rule, e.g. the format's), counted too."""
        self.counts[v.rule] = self.counts.get(v.rule, 0) + 1
        self.violations.append(v)

    def first(self, n: int = 10) -> list[Violation]:
        return sorted(self.violations, key=lambda v: (v.sample, v.rule))[:n]

    def summary(self) -> str:
        if self.ok:
            return "plan valid"
        parts = ", ".join(f"{k}: {v}" for k, v in sorted(self.counts.items()))
        return f"plan INVALID ({parts})"


def segment_margins(bases, platform, segment, robots) -> np.ndarray:
    """µ [N] of every sample with the robot of its segment (a payload changes the platform mass).

    bases (T, 4, 3), platform (T, 3), segment (T,) ints in [0, len(robots)); robots: one Robot per
    segment, differing in ``platform_mass`` only (:meth:`Scene.segment_robots`). Returns (T,)."""
    seg = np.asarray(segment)
    robots = tuple(robots)
    if len(set(robots)) == 1:
        return np.asarray(capacity_margin(bases, platform, robots[0]), dtype=np.float64).reshape(-1)
    weight = np.zeros((seg.shape[0], 3))
    weight[:, 2] = np.array([r.platform_weight for r in robots])[seg]
    return np.asarray(capacity_margin_wrench(bases, platform, weight, robots[0]), dtype=np.float64).reshape(-1)


def scene_segment_robots(scene, waypoints) -> tuple:
    """The robot of each segment of a path through ``waypoints`` (L, 3) for ``scene``'s payloads.

    The path's way-points hold the scene's, in order, and maybe extra via points between them; a
    payload is picked up at the path way-point that is the scene's ``"pick"`` way-point and put
    down at its ``"place"`` way-point (:meth:`Scene.segment_masses` when the way-points are the
    scene's own)."""
    from dataclasses import replace
    wps = np.asarray(waypoints, dtype=np.float64)
    swps = scene.waypoint_array
    k, carried, out = 0, 0.0, []
    for j in range(wps.shape[0] - 1):
        if k < len(scene.waypoints) and np.array_equal(wps[j], swps[k]):
            w = scene.waypoints[k]
            k += 1
            if w.task == "place":
                carried = 0.0
            if w.task == "pick" and w.payload is not None:
                carried = float(w.payload)
        m = scene.robot.platform_mass + carried
        out.append(scene.robot if m == scene.robot.platform_mass else replace(scene.robot, platform_mass=m))
    return tuple(out)


def validate_samples(samples: dict, waypoints: np.ndarray, checker: CollisionChecker, *,
                     swept: bool = True, robots=None) -> ValidationReport:
    """Check dense samples against every rule of the plan format.

    Parameters
    ----------
    samples : Samples (:class:`~mcdpr_ompl.plan.Samples`), or a mapping with ``bases`` (T, 4, 3),
        ``platform`` (T, 3), ``mu`` (T,), ``segment`` (T,), ``t`` (T,) — array-likes.
    waypoints : array-like, shape (L, 3)
    checker : CollisionChecker of the scene (its robot is used for µ unless ``robots`` is given).
    swept : also check every base's straight move between consecutive samples.
    robots : one Robot per segment (:meth:`Scene.segment_robots`: the platform mass with its
        payload), optional. µ of each sample is then taken with its segment's robot, and the last
        sample of a segment (the way-point where a payload is picked up or released) must also
        keep µ > 0 with the next segment's robot.

    Returns
    -------
    ValidationReport
    """
    rep = ValidationReport()
    get = samples.__getitem__ if isinstance(samples, Mapping) else lambda k: getattr(samples, k)
    try:
        bases = np.asarray(get("bases"), dtype=np.float64)
        plat = np.asarray(get("platform"), dtype=np.float64)
        mu = np.asarray(get("mu"), dtype=np.float64)
        seg = np.asarray(get("segment"))
        t = np.asarray(get("t"), dtype=np.float64)
    except (AttributeError, KeyError, TypeError, ValueError) as exc:
        rep.append(Violation("format", -1, -1, f"samples unreadable: {exc}"))
        return rep
    wps = np.asarray(waypoints, dtype=np.float64)
    T = plat.shape[0] if plat.ndim == 2 else 0
    shapes_ok = (bases.shape == (T, 4, 3) and plat.shape == (T, 3) and mu.shape == (T,) and seg.shape == (T,)
                 and t.shape == (T,) and T >= 2 and wps.ndim == 2 and wps.shape[1] == 3 and wps.shape[0] >= 2)
    if not shapes_ok:
        rep.append(Violation("format", -1, -1,
                             f"inconsistent shapes: bases {bases.shape}, platform {plat.shape}, mu {mu.shape}, "
                             f"segment {seg.shape}, t {t.shape}, waypoints {wps.shape}"))
        return rep
    finite = np.isfinite(bases).all(axis=(1, 2)) & np.isfinite(plat).all(axis=1) & np.isfinite(mu) & np.isfinite(t)
    if not finite.all():
        rep.add("finite", np.flatnonzero(~finite), seg, lambda i: "non-finite value")
        return rep
    if not np.issubdtype(seg.dtype, np.integer):
        if not np.all(np.mod(seg, 1) == 0):
            rep.append(Violation("format", -1, -1, "segment indices must be integers"))
            return rep
        seg = seg.astype(np.int64)

    n_seg = wps.shape[0] - 1
    # --- order of segments and way-points passed exactly
    dseg = np.diff(seg)
    bad = np.flatnonzero((dseg < 0) | (dseg > 1))
    rep.add("order", bad + 1, seg, lambda i: f"segment index jumps from {seg[i - 1]} to {seg[i]}")
    if seg[0] != 0 or seg[-1] != n_seg - 1 or np.any(seg < 0) or np.any(seg >= n_seg):
        rep.append(Violation("order", -1, int(seg[-1]),
                             f"segments must run 0..{n_seg - 1}, got {int(seg.min())}..{int(seg.max())}"))
    bad_t = np.flatnonzero(np.diff(t) <= 0.0)
    rep.add("time", bad_t + 1, seg, lambda i: f"t does not increase ({t[i - 1]} -> {t[i]})")
    if np.linalg.norm(plat[0] - wps[0]) > _WAYPOINT_TOL:
        rep.append(Violation("waypoint", 0, 0, f"first sample {plat[0].tolist()} is not way-point 0 {wps[0].tolist()}"))
    for i in range(n_seg):
        idx = np.flatnonzero(seg == i)
        if idx.size == 0:
            rep.append(Violation("waypoint", -1, i, f"segment {i} has no samples: way-point {i + 1} skipped"))
            continue
        last = idx[-1]
        if np.linalg.norm(plat[last] - wps[i + 1]) > _WAYPOINT_TOL:
            rep.append(Violation(
                "waypoint", int(last), i,
                f"segment {i} ends at {np.round(plat[last], 6).tolist()}, not at way-point {i + 1} {wps[i + 1].tolist()}"))

    # --- spacing
    db = base_steps(bases)                                                     # (T-1, 4)
    dp = np.linalg.norm(np.diff(plat, axis=0), axis=1)
    bad = np.flatnonzero(db.max(axis=1) > BASE_SPACING + _SPACING_TOL)
    rep.add("spacing", bad + 1, seg,
            lambda i: f"base {int(db[i - 1].argmax())} moves {db[i - 1].max():.4f} m > {BASE_SPACING} m")
    bad = np.flatnonzero(dp > PLATFORM_SPACING + _SPACING_TOL)
    rep.add("spacing", bad + 1, seg, lambda i: f"the platform moves {dp[i - 1]:.4f} m > {PLATFORM_SPACING} m")

    # --- differential drive
    err, _ = heading_errors(bases)
    bad = np.flatnonzero(err.max(axis=1) > HEADING_TOLERANCE_DEG)
    rep.add("heading", bad + 1, seg,
            lambda i: f"base {int(err[i - 1].argmax())} moves {err[i - 1].max():.1f} deg off its heading line")

    # --- collisions
    mask = checker.violations(bases, plat)
    bad = np.flatnonzero(mask)
    rep.add("collision", bad, seg, lambda i: "collision: " + ", ".join(describe(int(mask[i]))))
    if swept:
        smask = checker.swept_violations(bases[:-1, :, :2], bases[1:, :, :2])
        bad = np.flatnonzero(smask)
        rep.add("collision", bad + 1, seg, lambda i: "swept move collides: " + ", ".join(describe(int(smask[i - 1]))))

    # --- capacity margin
    if robots is None:
        mu_true = capacity_margin(bases, plat, checker.robot)
    else:
        robots = tuple(robots)
        if len(robots) != n_seg:
            rep.append(Violation("format", -1, -1, f"{len(robots)} robots for {n_seg} segments"))
            return rep
        mu_true = segment_margins(bases, plat, np.clip(seg, 0, n_seg - 1), robots)
        for i in range(n_seg - 1):
            if robots[i + 1] == robots[i]:
                continue
            idx = np.flatnonzero(seg == i)
            if idx.size:
                k = int(idx[-1])
                m = float(capacity_margin(bases[k], plat[k], robots[i + 1]))
                if m <= 0.0:
                    rep.append(Violation(
                        "mu", k, i + 1, f"µ = {m:.4f} N <= 0 at way-point {i + 1} with the platform mass "
                                        f"{robots[i + 1].platform_mass:g} kg of segment {i + 1}"))
    bad = np.flatnonzero(mu_true <= 0.0)
    rep.add("mu", bad, seg, lambda i: f"µ = {mu_true[i]:.4f} N <= 0")
    bad = np.flatnonzero(np.abs(mu_true - mu) > _MU_TOL * np.maximum(1.0, np.abs(mu_true)))
    rep.add("mu-stored", bad, seg, lambda i: f"stored µ {mu[i]:.6f} N differs from recomputed {mu_true[i]:.6f} N")
    return rep



def validate_plan(plan, checker: CollisionChecker, *, swept: bool = True, robots=None) -> ValidationReport:
    """:func:`validate_samples` of a :class:`~mcdpr_ompl.plan.Plan` against its own way-points
    (``robots``: one per segment, default the plan's :meth:`~mcdpr_ompl.plan.Plan.segment_robots`:
    µ is recomputed with the plan's own robot and payloads; the collision rules are ``checker``'s).
    ``mcdpr verify`` builds ``checker`` from the scene and the plan's robot, with the clearance the
    plan records (``CollisionChecker.from_scene(scene, base_margin=c, cable_margin=c)`` with
    ``c = plan.stats.clearance``), and checks the plan's scene name and way-points too."""
    if robots is None and hasattr(plan, "segment_robots"):
        robots = plan.segment_robots()
    return validate_samples(plan.samples, plan.waypoints, checker, swept=swept, robots=robots)
