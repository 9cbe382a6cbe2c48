"""Quality figures of a plan: valid is not good.

Every figure is computed from the plan's samples and the scene it embeds, with the definitions
below, so that figures compare across planners and over time:

- **µ**: min, 5th percentile and mean over the samples [N].
- **µ bound**: the smallest, over the way-points of the scene (way-point 0 with the ``[start]``
  placement when the scene gives one), of the best µ the placement search of ``mcdpr check``
  finds there, with the payload too where a loaded segment starts or ends (:func:`mu_bound`,
  the bound the planners raise their thresholds towards); a lower estimate of the best
  achievable margin, blind to bottlenecks between way-points. ``mu_min_fraction`` = µ min / bound.
- **clearances** [m]: the smallest gap between surfaces over all samples: base footprint to
  obstacle, base to base, and cable segment to obstacle cylinder (cables checked at
  :data:`CABLE_POINTS` points along each cable); also base footprint to the floor's edge (the
  walls: :func:`wall_clearance`), which the planners' clearance does not cover.
- **path lengths** [m]: per base (planar) and of the platform (3-D); **detour** = platform path
  length / the sum of the straight 3-D distances between consecutive way-points.
- **drive reversals**: per base, the sign changes of the signed forward displacement (projected
  on the heading) between consecutive samples in which the base moves more than
  :data:`MOVE_TOL`; samples where it only turns in place are skipped; summed over the bases.
- **in-place turning** [rad]: |Δyaw| summed over the steps where a base does not translate.
- **task duration** [s]: the end time of the time parameterisation with the robot's limits and
  no dwell (:func:`~mcdpr_ompl.trajectory.time_parameterise`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .motion import IN_PLACE_TOL, MOVE_TOL, drive_reversals, path_lengths, wrap_angle
from .placement import mu_bound

__all__ = ["PlanQuality", "plan_quality", "mu_bound", "drive_reversals", "clearances", "wall_clearance", "MOVE_TOL",
           "CABLE_POINTS"]

#: Points per cable at which the cable-obstacle clearance is evaluated.
CABLE_POINTS = 33


@dataclass(frozen=True)
class PlanQuality:
    """The quality figures of one plan (see the module docstring for the definitions)."""

    mu_min: float
    mu_p5: float
    mu_mean: float
    mu_bound: float | None
    mu_min_fraction: float | None
    clearance_base_obstacle: float
    clearance_base_base: float
    clearance_cable_obstacle: float
    clearance_base_wall: float
    base_path_length: tuple
    platform_path_length: float
    platform_detour: float
    drive_reversals: int
    drive_reversals_per_base: tuple
    in_place_turning: float
    task_duration: float | None

    def to_dict(self) -> dict:
        return asdict(self)


def _in_place_turning(bases: np.ndarray) -> float:
    d = np.diff(bases[:, :, :2], axis=0)
    still = np.hypot(d[..., 0], d[..., 1]) <= IN_PLACE_TOL
    dyaw = np.abs(wrap_angle(np.diff(bases[:, :, 2], axis=0)))
    return float(dyaw[still].sum())


def clearances(bases: np.ndarray, platform: np.ndarray, centers: np.ndarray, radii: np.ndarray,
               heights: np.ndarray, robot) -> tuple[float, float, float]:
    """(base-obstacle, base-base, cable-obstacle) smallest gaps [m] over the samples (inf if none)."""
    r = robot.base_radius
    xy = bases[:, :, :2]                                                   # (T, 4, 2)
    base_obs = math.inf
    cable_obs = math.inf
    if len(radii):
        dist = np.linalg.norm(xy[:, :, None, :] - centers[None, None], axis=-1)   # (T, 4, M)
        base_obs = float((dist - radii - r).min())
        f = np.linspace(0.0, 1.0, CABLE_POINTS)[:, None]                  # (P, 1)
        for j in range(bases.shape[1]):
            a = np.concatenate([xy[:, j], np.full((xy.shape[0], 1), robot.exit_height)], axis=1)   # (T, 3)
            for lo in range(0, a.shape[0], 512):
                aa, pp = a[lo:lo + 512], platform[lo:lo + 512]
                q = aa[:, None, :] + f[None] * (pp - aa)[:, None, :]        # (t, P, 3)
                dr = np.linalg.norm(q[:, :, None, :2] - centers[None, None], axis=-1) - radii     # (t, P, M)
                dz = np.maximum(q[:, :, None, 2] - heights, -q[:, :, None, 2])
                gap = np.where(dr > 0, np.where(dz > 0, np.hypot(dr, dz), dr), np.where(dz > 0, dz, np.maximum(dr, dz)))
                cable_obs = min(cable_obs, float(gap.min()))
    iu = np.triu_indices(bases.shape[1], 1)
    bb = np.linalg.norm(xy[:, iu[0]] - xy[:, iu[1]], axis=-1) - 2 * r
    return base_obs, float(bb.min()), cable_obs


def wall_clearance(bases: np.ndarray, bounds, robot) -> float:
    """Smallest gap [m] between a base footprint and the floor's edge over the samples: bases (T, N, 3),
    bounds (xmin, ymin, xmax, ymax) [m]; negative where a footprint leaves the floor."""
    xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    x, y = bases[..., 0], bases[..., 1]
    gap = np.minimum(np.minimum(x - xmin, xmax - x), np.minimum(y - ymin, ymax - y)) - robot.base_radius
    return float(gap.min())


def plan_quality(plan, scene=None, *, bound: float | None = None, duration: bool = True) -> PlanQuality:
    """The quality figures of ``plan`` (a :class:`~mcdpr_ompl.plan.Plan`).

    Parameters
    ----------
    plan : Plan
    scene : Scene, optional
        The scene file's way-points (via points inserted by ``--via-spacing`` do not count for the
        detour) and the µ bound (computed when ``bound`` is None); without it the plan's own
        way-points are used and there is no bound.
    bound : float [N], optional — a µ bound computed before (:func:`mu_bound`).
    duration : compute the task duration (a time parameterisation: about as long as planning).
    """
    s = plan.samples
    mu = s.mu
    lb, lp = path_lengths(s.bases, s.platform)
    wps = scene.waypoint_array if scene is not None else plan.waypoints
    straight = float(np.linalg.norm(np.diff(wps, axis=0), axis=1).sum())
    if bound is None and scene is not None:
        bound = mu_bound(scene)
    c = clearances(s.bases, s.platform, plan.obstacle_centers, plan.obstacle_radii, plan.obstacle_heights,
                   plan.robot)
    rev = drive_reversals(s.bases)
    t_end = None
    if duration:
        from .trajectory import time_parameterise
        t_end = float(time_parameterise(plan, plan.robot).duration)
    mu_min = float(mu.min())
    return PlanQuality(
        mu_min=mu_min, mu_p5=float(np.percentile(mu, 5)), mu_mean=float(mu.mean()),
        mu_bound=None if bound is None else float(bound),
        mu_min_fraction=None if not bound or bound <= 0 else mu_min / float(bound),
        clearance_base_obstacle=c[0], clearance_base_base=c[1], clearance_cable_obstacle=c[2],
        clearance_base_wall=wall_clearance(s.bases, plan.bounds, plan.robot),
        base_path_length=tuple(float(x) for x in lb), platform_path_length=lp,
        platform_detour=lp / straight if straight > 0 else math.nan,
        drive_reversals=int(rev.sum()), drive_reversals_per_base=tuple(int(x) for x in rev),
        in_place_turning=_in_place_turning(s.bases), task_duration=t_end)
