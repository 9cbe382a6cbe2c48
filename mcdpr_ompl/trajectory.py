"""From path to trajectory: time parameterisation, tensions along the path, export.

A plan (``docs/formats.md``) holds dense samples of a geometric path: bases
``(T, 4, 3)``, platform ``(T, 3)``, µ ``(T,)``, ``segment (T,)`` and ``t (T,)`` as a path
parameter. :func:`time_parameterise` gives every sample a time such that the motion limits of the
:class:`~mcdpr_ompl.robot.Robot` hold (base linear speed and acceleration, base yaw rate, winch
speed = rate of cable length, platform speed and acceleration) and the motion is as fast as this
discretisation allows, stopping at the start, at the end and at every pick/place way-point (with an
optional dwell there). :func:`check_trajectory` verifies a trajectory from its rows alone (finite
differences, recomputed cable lengths, force balance); :func:`export_trajectory` writes one row per
time step (CSV or JSON, atomically); :func:`timed_plan` returns the plan with ``samples.t`` in
seconds; :func:`export_plan_file` is the one-call entry point for the command line.

Conventions: SI units (m, rad, N, s); batch (time) axis first; base ``j`` of the columns is
``j + 1`` (``base1_x_m`` is ``bases[:, 0, 0]``).
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .errors import InputError
from .motion import signed_steps, wrap_angle
from .plan import Plan, as_plan
from .robot import GRAVITY, N_BASES, Robot
from .statics import (
    cable_vectors,
    capacity_margin,
    capacity_margin_wrench,
    tension_caps_from_tipping,
    tension_distribution,
)
from .timing import STILL_S, _full_speed_time, _interval_motion, _rest_to_rest_time, _time_law

__all__ = [
    "Trajectory",
    "time_parameterise",
    "timed_plan",
    "trajectory_table",
    "export_trajectory",
    "check_trajectory",
    "export_plan_file",
    "write_trajectory",
    "TRAJECTORY_COLUMNS",
    "TRAJECTORY_FORMAT",
    "WAYPOINT_TOL",
    "STOP_TASKS",
    "DYNAMIC_FLOOR_SHARE",
    "row_accelerations",
    "base_row_accelerations",
    "tipping_scale",
    "level_up",
    "BASE_LEVELS",
    "PLATFORM_SLACK_SHARES",
]

#: Format tag of the JSON export.
TRAJECTORY_FORMAT = "mcdpr-trajectory/1"
#: A sample is "at" a way-point when the platform is within this distance of it [m].
WAYPOINT_TOL = 1e-6
#: Way-point tasks at which the robot comes to rest (and dwells).
STOP_TASKS = ("pick", "place")
#: Relative tolerance between a plan's samples.mu and the capacity margin of the given robot.
_MU_RTOL = 1e-6
#: Default floor of the dynamic capacity margin, as a share of the plan's smallest µ at rest.
DYNAMIC_FLOOR_SHARE = 0.5


def _columns() -> tuple[str, ...]:
    cols = ["t_s"]
    for j in range(1, N_BASES + 1):
        cols += [f"base{j}_x_m", f"base{j}_y_m", f"base{j}_yaw_rad", f"base{j}_v_mps", f"base{j}_omega_radps"]
    for j in range(1, N_BASES + 1):
        cols += [f"cable{j}_length_m", f"cable{j}_length_rate_mps", f"cable{j}_tension_N"]
    cols += ["platform_x_m", "platform_y_m", "platform_z_m", "mu_N",
             "platform_vx_mps", "platform_vy_mps", "platform_vz_mps", "tension_margin_N",
             "platform_ax_mps2", "platform_ay_mps2", "platform_az_mps2", "mu_dyn_N", "platform_mass_kg",
             "sample", "stop"]
    return tuple(cols)


#: Column names of the exported rows, with units: t [s]; per base x, y [m], yaw [rad], signed
#: linear speed v along the heading [m/s], yaw rate omega [rad/s]; per cable length [m], length
#: rate [m/s], tension [N]; platform x, y, z [m]; µ [N]; then platform velocity [m/s], tension margin
#: [N], the plan sample index of the row and 1 where the robot is at rest (start, end, pick/place).
TRAJECTORY_COLUMNS = _columns()


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A timed MCDPR motion: one row per time step (read-only arrays, N rows).

    Rows are the plan's samples in order, except that consecutive identical samples are one row
    and a pick/place stop with a dwell has two rows (arrival and departure, same configuration).

    Attributes
    ----------
    t : ndarray, shape (N,) [s]
        Strictly increasing times, ``t[0] = 0``.
    bases : ndarray, shape (N, 4, 3)
        x [m], y [m], yaw [rad] of each base.
    platform : ndarray, shape (N, 3) [m]
    base_speed : ndarray, shape (N, 4) [m/s]
        Signed linear speed along the heading (negative: moving backwards).
    yaw_rate : ndarray, shape (N, 4) [rad/s]
    cable_length : ndarray, shape (N, 4) [m]
    cable_length_rate : ndarray, shape (N, 4) [m/s]
        Winch speed (rate of change of cable length, > 0 paying out).
    tension : ndarray, shape (N, 4) [N]
        Tensions balancing the dynamic wrench m_p (a + g z) of the row (its weight and inertial
        force), closest to the middle of the feasible box.
    tension_margin : ndarray, shape (N,) [N]
        min_j min(t_j - t_min, c_j - t_j) with c_j the tipping-capped upper bound; < 0 infeasible.
    mu : ndarray, shape (N,) [N]
        Capacity margin of each row.
    platform_velocity : ndarray, shape (N, 3) [m/s]
    platform_acceleration : ndarray, shape (N, 3) [m/s²]
        By finite differences of the rows, (V_i - V_{i-1}) / ((Δt_{i-1} + Δt_i) / 2) with V the
        interval mean velocities (V = 0 before the first and after the last row).
    mu_dyn : ndarray, shape (N,) [N]
        Dynamic capacity margin of each row: ``capacity_margin_dynamic`` at that platform
        acceleration, with the tipping caps of bases accelerating at up to the row's largest base
        acceleration (finite differences, :func:`base_row_accelerations`, rounded up to
        :data:`BASE_LEVELS`) in the worst direction: a lower bound of the margin while moving.
    mu_dyn_min : float [N]
        The floor the timing kept mu_dyn above (-inf: none).
    platform_mass : ndarray, shape (N, 2) [kg]
        The platform mass each row holds: its segment's (with a payload carried) and, at the last
        row of a segment, the next segment's (a pick or a place); both columns equal elsewhere.
        ``mu`` uses the first, ``mu_dyn`` the smaller margin of the two, the tensions the first.
    sample : ndarray of int, shape (N,)
        Index of the plan sample of each row (non-decreasing).
    stop : ndarray of bool, shape (N,)
        True where the robot is at rest (start, end, pick/place way-points).
    sample_times : ndarray, shape (T,) [s]
        Time at which each plan sample is reached (for :func:`timed_plan`); at a stop with a
        dwell the plan sample gets its arrival time (a duplicated plan sample its departure).
    dwell : float [s]
        Dwell time used at each pick/place stop.
    """

    t: np.ndarray
    bases: np.ndarray
    platform: np.ndarray
    base_speed: np.ndarray
    yaw_rate: np.ndarray
    cable_length: np.ndarray
    cable_length_rate: np.ndarray
    tension: np.ndarray
    tension_margin: np.ndarray
    mu: np.ndarray
    platform_velocity: np.ndarray
    sample: np.ndarray
    stop: np.ndarray
    sample_times: np.ndarray
    dwell: float = 0.0
    platform_acceleration: np.ndarray | None = None
    mu_dyn: np.ndarray | None = None
    mu_dyn_min: float = -math.inf
    platform_mass: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = int(np.shape(self.t)[0])
        if self.platform_acceleration is None:
            object.__setattr__(self, "platform_acceleration", row_accelerations(self.t, self.platform))
        if self.mu_dyn is None:
            object.__setattr__(self, "mu_dyn", np.full(n, np.nan))
        if self.platform_mass is None:
            object.__setattr__(self, "platform_mass", np.full((n, 2), np.nan))
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                a = np.array(v, copy=True)
                a.setflags(write=False)
                object.__setattr__(self, f.name, a)

    @property
    def duration(self) -> float:
        """Total time t[-1] - t[0] [s]."""
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0

    def __len__(self) -> int:
        return int(self.t.shape[0])


# ---------------------------------------------------------------------------------------- input
def _plan_samples(plan):
    """(bases (T, 4, 3), platform (T, 3), segment (T,), way-points (L, 3), tasks, µ (T,), masses (T, 2))
    of a plan; masses: the platform mass [kg] of each sample's segment and of the next segment at a
    segment's last sample (where a payload is picked up or put down), else the same."""
    p = as_plan(plan)
    if len(p.samples) < 1:
        raise InputError("plan.samples: no samples")
    s = p.samples
    seg = s.segment.astype(np.int64)
    seg_mass = np.array([r.platform_mass for r in p.segment_robots()] or [p.robot.platform_mass])
    own = seg_mass[np.clip(seg, 0, seg_mass.size - 1)]
    nxt = own.copy()
    ends = np.flatnonzero(np.diff(seg) != 0)
    nxt[ends] = own[ends + 1]
    return (np.array(s.bases), np.array(s.platform), seg, p.waypoints, list(p.tasks), s.mu,
            np.column_stack([own, nxt]))


def _margins(bases, platform, masses, robot: Robot, accel=None) -> np.ndarray:
    """µ [N] (dynamic with ``accel`` (N, 3)) of N rows, each with its platform mass ``masses`` (N,)."""
    if accel is None and (masses == robot.platform_mass).all():
        return np.asarray(capacity_margin(bases, platform, robot), dtype=np.float64).reshape(-1)
    acc = np.zeros((masses.shape[0], 3)) if accel is None else accel
    return np.asarray(capacity_margin_wrench(bases, platform, _force(acc, masses), robot),
                      dtype=np.float64).reshape(-1)


def _force(accel, masses) -> np.ndarray:
    """The force m (a + g z) the cables must apply, per row [N], (N, 3)."""
    f = np.asarray(accel, dtype=np.float64) * masses[:, None]
    f[:, 2] += masses * GRAVITY
    return f


def _stop_samples(platform, seg, wp, tasks):
    """Plan sample indices where the robot must rest, and those where it dwells (arrivals)."""
    n = platform.shape[0]
    stops = {0, n - 1}
    dwells = []
    for w, task in enumerate(tasks):
        if task not in STOP_TASKS:
            continue
        near = np.linalg.norm(platform - wp[w], axis=1) <= WAYPOINT_TOL
        cand = np.flatnonzero(near & ((seg == w - 1) | (seg == w)))
        if cand.size == 0:
            raise InputError(
                f"plan: way-point {w} ({task}) at {wp[w].tolist()} is not on the platform path "
                f"(no sample of segment {w - 1} or {w} within {WAYPOINT_TOL} m of it)")
        stops.update((int(cand[0]), int(cand[-1])))
        dwells.append(int(cand[0]))
    return stops, sorted(set(dwells))


def row_accelerations(t, platform) -> np.ndarray:
    """Platform acceleration at every row by finite differences [m/s²], shape (N, 3).

    A_i = (V_i - V_{i-1}) / ((Δt_{i-1} + Δt_i) / 2), V_k = (p_{k+1} - p_k) / Δt_k the interval mean
    velocities, with the robot at rest before the first and after the last row (V = 0, Δt = 0
    there): the acceleration the time law bounds.
    """
    t = np.asarray(t, dtype=np.float64)
    p = np.asarray(platform, dtype=np.float64)
    n = t.shape[0]
    if n < 2:
        return np.zeros((n, 3))
    dt = np.diff(t)
    v = np.diff(p, axis=0) / dt[:, None]
    vz = np.concatenate([np.zeros((1, 3)), v, np.zeros((1, 3))])
    dz = np.concatenate([[0.0], dt, [0.0]])
    return np.diff(vz, axis=0) / (0.5 * (dz[:-1] + dz[1:]))[:, None]


#: The base acceleration budgets a row may get, as shares of ``base_accel_max`` (largest first). They
#: go down to 2^-47 so that a row whose µ at rest lies barely above the dynamic floor (a plan that
#: grazes µ = 0, whose default floor is a share of that) still gets a budget: its tipping caps fall
#: about in proportion to the budget (with 2^-11 as the smallest, 1 mN of slack was too little).
BASE_LEVELS = tuple(2.0 ** -k for k in range(48))

#: Shares of a row's slack µ - floor that the bases' acceleration budget leaves to the platform, where
#: both move beside the row; the time law is solved with each and the faster profile kept (both keep
#: the floor). The bases' tipping caps are what slows most plans (their linear accelerations bind; the
#: platform's 1 kg at 1 m/s² asks for at most 1 N): with half of the slack kept for the platform, the
#: default sampling plans of the case study took 90-99 s against 79-85 s without a floor, with 0.15
#: 82-87 s (measured on the shipped scenes, 2026-12-24). Plans with little margin (first solutions,
#: a floor close to µ) are the other way round: the platform's budget binds, and 0.15 alone made some
#: up to 4 % slower than 0.5.
PLATFORM_SLACK_SHARES = (0.15, 0.5)


def tipping_scale(robot: Robot, accel) -> np.ndarray:
    """Factor k <= 1 on the tipping caps of a base whose linear acceleration is at most ``accel``.

    The inertial force m_b a at the centre of mass height h_g tilts the base about an edge o with
    the moment m_b h_g a_⊥ against gravity's m_b g d_o, so that edge's cap is at least
    k m_b g d_o / β with k = 1 - h_g a / (g d_min) (d_min the nearest edge): the caps of a robot with
    ``base_mass`` × k bound the caps under any such acceleration from below. accel [m/s²] -> k.
    """
    d = min(e[2] for e in robot.edges)
    return np.maximum(1.0 - robot.base_com_height * np.asarray(accel, dtype=np.float64) / (GRAVITY * d), 1e-9)


def _inertia_robot(robot: Robot, accel: float) -> Robot:
    """``robot`` with the tipping caps of a base accelerating at up to ``accel`` (:func:`tipping_scale`)."""
    if accel <= 0.0 or robot.base_com_height == 0.0:
        return robot
    return replace(robot, base_mass=robot.base_mass * float(tipping_scale(robot, accel)))


def level_up(accel, robot: Robot) -> np.ndarray:
    """The smallest budget of :data:`BASE_LEVELS` × ``base_accel_max`` at or above ``accel`` (0 for 0;
    the value itself above the largest), shape of ``accel`` [m/s²]."""
    a = np.asarray(accel, dtype=np.float64)
    grid = np.array(BASE_LEVELS[::-1]) * robot.base_accel_max                 # ascending
    idx = np.searchsorted(grid, a * (1.0 - 1e-9), side="left")
    out = np.where(idx < grid.size, grid[np.minimum(idx, grid.size - 1)], a)
    return np.where(a <= 0.0, 0.0, out)


def base_row_accelerations(t, bases) -> np.ndarray:
    """Linear acceleration of every base at every row by finite differences [m/s²], shape (N, 4).

    The signed speed along the heading on each interval (as :func:`check_trajectory` measures it),
    differenced like :func:`row_accelerations`, at rest before the first and after the last row.
    """
    t = np.asarray(t, dtype=np.float64)
    b = np.asarray(bases, dtype=np.float64)
    n = t.shape[0]
    if n < 2:
        return np.zeros((n, N_BASES))
    dt = np.diff(t)
    v = signed_steps(b) / dt[:, None]
    vz = np.concatenate([np.zeros((1, N_BASES)), v, np.zeros((1, N_BASES))])
    dz = np.concatenate([[0.0], dt, [0.0]])
    return np.diff(vz, axis=0) / (0.5 * (dz[:-1] + dz[1:]))[:, None]


def _dyn_margins(bases, platform, masses, levels, accel, robot: Robot) -> np.ndarray:
    """Dynamic µ of N rows: platform acceleration ``accel`` (N, 3), both masses of ``masses`` (N, 2)
    (the smaller margin), tipping caps for base accelerations up to ``levels`` (N,) [m/s²]."""
    out = np.empty(masses.shape[0])
    for lv in np.unique(levels):
        idx = np.flatnonzero(levels == lv)
        r = _inertia_robot(robot, float(lv))
        out[idx] = np.minimum(_margins(bases[idx], platform[idx], masses[idx, 0], r, accel[idx]),
                              _margins(bases[idx], platform[idx], masses[idx, 1], r, accel[idx]))
    return out


def _beside(moves: np.ndarray) -> np.ndarray:
    """Rows (K + 1,) with a True interval (K,) on either side."""
    return np.concatenate([[False], moves]) | np.concatenate([moves, [False]])


def _budgets(rb, rp, rm, mu_rows, floor: float, robot: Robot, base_still=None, platform_still=None,
             share: float = PLATFORM_SLACK_SHARES[0]):
    """Per-row acceleration budgets keeping the dynamic µ above ``floor``: (base (R,), platform (R,)) [m/s²].

    Each row gets the largest base budget of :data:`BASE_LEVELS` whose worst-case caps
    (:func:`tipping_scale`) leave at least ``share`` of its slack µ - floor, and the platform the
    rest: (µ_caps - floor) / m, m the larger mass the row holds (µ is 1-Lipschitz in the required
    force). A row whose platform holds on both intervals beside it
    (``platform_still`` (R,) bool: its acceleration there is zero) gives the bases all of its slack
    (the largest budget whose caps keep µ above the floor); a row where no base translates on either
    interval (``base_still``: their linear accelerations there are zero) gives it all to the
    platform. What does not accelerate at a row gets its largest limit there, which binds nothing:
    each interval's limit is the smaller of its two rows', so the row beside it where the motion
    starts or stops sets it.
    """
    slack = mu_rows - floor
    R = rb.shape[0]
    base_still = np.zeros(R, dtype=bool) if base_still is None else np.asarray(base_still, dtype=bool)
    platform_still = np.zeros(R, dtype=bool) if platform_still is None else np.asarray(platform_still, dtype=bool)
    need = np.where(platform_still, 0.0, share)        # share of the slack the caps must leave
    base = np.zeros(R)
    plat = np.zeros(R)
    done = base_still.copy()
    m = rm.max(axis=1)
    base[done] = robot.base_accel_max
    plat[done] = slack[done] / m[done]
    for level in BASE_LEVELS:
        if done.all():
            break
        a = level * robot.base_accel_max
        r = _inertia_robot(robot, a)
        todo = np.flatnonzero(~done)
        mu_a = np.minimum(_margins(rb[todo], rp[todo], rm[todo, 0], r), _margins(rb[todo], rp[todo], rm[todo, 1], r))
        ok = (mu_a - floor >= need[todo] * slack[todo]) & (mu_a > floor)
        base[todo[ok]] = a
        plat[todo[ok]] = np.where(platform_still[todo[ok]], robot.platform_accel_max, (mu_a[ok] - floor) / m[todo[ok]])
        done[todo[ok]] = True
    if not done.all():
        i = int(np.flatnonzero(~done)[0])
        raise InputError(f"mu_dyn_min = {floor:.6g} N leaves row {i} no room to accelerate (µ {mu_rows[i]:.6g} N at "
                         "rest): choose a lower floor")
    return base, plat


def time_parameterise(plan: Plan | dict, robot: Robot, *, dwell: float = 0.0,
                      mu_dyn_min: float | None = None) -> Trajectory:
    """Fastest timing of a plan's samples within the robot's motion limits.

    Discretisation. The path is piecewise linear between samples in every coordinate (base x, y,
    yaw, cable length, platform position). The path parameter s has, on interval k, the length
    Δs_k = the interval's duration at the tightest speed limit (max over bases of travel /
    base_speed_max, yaw change / base_yaw_rate_max, length change / winch_speed_max, and platform
    travel / platform_speed_max) [s], so every coordinate q moves at q'_k = Δq_k / Δs_k and the speed
    limits read ṡ <= 1. The time law is x = ṡ² at the samples, linear in s on each interval
    (constant s̈ there, the classic time-optimal parameterisation of a piecewise-linear path), so
    Δt_k = 2 Δs_k / (ṡ_k + ṡ_{k+1}), and the interval mean velocity Δq_k / Δt_k never exceeds the
    speed limits.

    Acceleration (signed base linear speed along the heading, limit base_accel_max, and platform
    velocity vector, limit platform_accel_max) is bounded in the finite-difference sense of the
    rows: at each interior sample i, A_i = (V_i - V_{i-1}) / ((Δt_{i-1} + Δt_i) / 2) with V_k the
    interval mean velocities. Writing w_i = q'_i ṡ_i (velocity leaving sample i) and z_i =
    q'_{i-1} ṡ_i (arriving), exactly 2 (V_i - V_{i-1}) = (w_i - w_{i-1}) + (z_{i+1} - z_i), so
    requiring |w_{k+1} - w_k| <= a Δt_k and |z_{k+1} - z_k| <= a Δt_k on every interval bounds
    |A_i| <= a: the velocity jump at a corner (a base switching between driving and turning in
    place, a change of direction) is absorbed by the two intervals beside it. These conditions
    are replaced by sufficient ones linear in (x_k, x_{k+1}) (see ``_acceleration_constraints``);
    on straight stretches they are exactly the classic |q'| |s̈| <= a.

    Solution: a backward pass (largest x_k from which the end is still reachable) and a greedy
    forward pass (largest next x) give a feasible profile; without corners it is the classic
    forward-backward pass and already time-optimal. Since the duration sum_k 2 Δs_k / (ṡ_k +
    ṡ_{k+1}) is convex in x, a log-barrier Newton method (tridiagonal systems) then refines it to
    the optimum of the linear constraints (relative duality gap 1e-6), and a few rounds of
    re-tightening the corner bounds at the current profile (``_time_law``) refine it further,
    every round feasible (how much this shortens real plans: ``docs/benchmarks.md``). Yaw rate and
    winch speed have no acceleration
    limit. An interval that both starts and ends at rest is covered bang-bang in s (constant
    maximal s̈ then -s̈, capped at ṡ = 1).

    Rest (ṡ = 0): the first and last sample and, for every way-point whose task is "pick" or
    "place", the first and the last sample of segments i-1 / i where the platform is within
    :data:`WAYPOINT_TOL` of it. A dwell adds a second row there (same configuration,
    ``dwell`` seconds later). Consecutive identical samples (full-speed time below 1e-9 s) are one
    row. Row velocities are ṡ_i times the mean of the tangents of the two intervals beside row i
    (zero at rest).

    Dynamic margin. The platform's acceleration a needs the cables to apply m_p (a + g z), and a
    base's own acceleration lowers its tipping caps (:func:`tipping_scale`); the platform and base
    acceleration limits of every interval are lowered so that the dynamic capacity margin
    (:func:`~mcdpr_ompl.statics.capacity_margin_dynamic` with those caps) stays above
    ``mu_dyn_min`` at every row (see :func:`_budgets`; the slack of a row is split between the bases
    and the platform in each of the ways of :data:`PLATFORM_SLACK_SHARES`, the faster profile kept,
    and all of it goes to one where the other does not move): a plan with a larger µ may move faster.

    Tensions at every row: :func:`mcdpr_ompl.statics.tension_distribution` for the dynamic wrench
    of the row (its finite-difference acceleration, :func:`row_accelerations`); µ (at rest) is
    recomputed with ``robot`` and must match the plan's ``samples.mu`` (else the plan was made for
    another robot).

    Parameters
    ----------
    plan : Plan
        Its samples (bases, platform, segment, µ), way-points and tasks (a plan-format mapping is
        read with :meth:`Plan.from_dict <mcdpr_ompl.plan.Plan.from_dict>`).
    robot : Robot
        Motion limits and statics parameters.
    dwell : float, optional
        Rest time at each pick/place way-point [s], >= 0.
    mu_dyn_min : float [N], optional
        Floor of the dynamic µ; default :data:`DYNAMIC_FLOOR_SHARE` × the smallest µ of the plan's
        rows; ``-inf`` times the motion with the acceleration limits alone.

    Returns
    -------
    Trajectory

    Raises
    ------
    InputError
        Malformed plan, a pick/place way-point not on the path, a negative or non-finite dwell,
        samples.mu that does not match ``robot``, or a floor not below µ at rest of some row (the
        platform could not even hold still there).
    """
    if not isinstance(robot, Robot):
        raise InputError(f"robot: expected a Robot, got {type(robot).__name__}")
    if isinstance(dwell, bool) or not isinstance(dwell, (int, float)) or not math.isfinite(dwell) or dwell < 0.0:
        raise InputError(f"dwell: expected a finite number of seconds >= 0, got {dwell!r}")
    dwell = float(dwell)
    if mu_dyn_min is not None and (isinstance(mu_dyn_min, bool) or not isinstance(mu_dyn_min, (int, float))
                                   or math.isnan(mu_dyn_min) or mu_dyn_min == math.inf):
        raise InputError(f"mu_dyn_min: expected a number of newtons (or -inf for none), got {mu_dyn_min!r}")
    bases, platform, seg, wp, tasks, plan_mu, masses = _plan_samples(plan)
    n = bases.shape[0]
    stop_samples, dwell_samples = _stop_samples(platform, seg, wp, tasks)
    _, lengths = cable_vectors(bases, platform, robot)

    # one row per distinct configuration
    lin, dyaw, dl, dp = _interval_motion(bases, platform, lengths)
    moving = _full_speed_time(lin, dyaw, dl, dp, robot) > STILL_S
    keep = np.concatenate([[True], moving])
    row_of = np.cumsum(keep) - 1                        # (T,) row of each plan sample
    first = np.flatnonzero(keep)                        # first plan sample of each row
    last = np.concatenate([first[1:] - 1, [n - 1]])     # last plan sample of each row
    R = first.size
    rest = np.zeros(R, dtype=bool)
    rest[row_of[sorted(stop_samples)]] = True
    dwell_row = np.zeros(R, dtype=bool)
    if dwell > 0.0:
        dwell_row[row_of[dwell_samples]] = True

    rb, rp, rl = bases[first], platform[first], lengths[first]
    # a row holds its segment's platform mass, and at a segment's end the next one's too (a pick, a place)
    rm = np.column_stack([masses[first, 0], masses[last, 1]])
    mu_own = _margins(rb, rp, rm[:, 0], robot)
    mu_rows = np.minimum(mu_own, _margins(rb, rp, rm[:, 1], robot)) if (rm[:, 1] != rm[:, 0]).any() else mu_own
    if mu_dyn_min is None:
        floor = DYNAMIC_FLOOR_SHARE * float(mu_rows.min()) if mu_rows.min() > 0.0 else -math.inf
    else:
        floor = float(mu_dyn_min)
        if floor > -math.inf and (mu_rows <= floor).any():
            i = int(np.argmin(mu_rows))
            raise InputError(f"mu_dyn_min = {floor:.6g} N is not below µ = {mu_rows[i]:.6g} N of plan sample "
                             f"{int(first[i])} at rest: the platform could not even hold still there")
    sigma = np.zeros(R)
    ql = np.zeros((0, N_BASES))
    qy = np.zeros((0, N_BASES))
    qw = np.zeros((0, N_BASES))
    qp = np.zeros((0, 3))
    dt = np.zeros(0)
    if R > 1:
        lin, dyaw, dl, dp = _interval_motion(rb, rp, rl)
        ds = _full_speed_time(lin, dyaw, dl, dp, robot)
        inv = 1.0 / np.where(ds > 0.0, ds, 1.0)
        ql, qy, qw, qp = lin * inv[:, None], dyaw * inv[:, None], dl * inv[:, None], dp * inv[:, None]

        def law(amax, bmax):
            """ṡ at the rows and the interval durations of the time law with these acceleration limits."""
            x = _time_law(ds, ql, qp, rest, robot, platform_accel=amax, base_accel=bmax)
            sig = np.sqrt(np.clip(x, 0.0, 1.0))
            ssum = sig[:-1] + sig[1:]
            with np.errstate(divide="ignore"):
                return sig, np.where(ssum > 0.0, 2.0 * ds / np.where(ssum > 0.0, ssum, 1.0),
                                     _rest_to_rest_time(ds, ql, qp, robot, platform_accel=amax, base_accel=bmax))

        if floor > -math.inf:
            # the platform (a base) accelerates at a row only if it moves (translates) beside it
            p_beside = _beside((dp != 0.0).any(axis=1))
            b_beside = _beside((lin != 0.0).any(axis=1))
            best = None
            for share in PLATFORM_SLACK_SHARES:          # each split keeps the floor: the faster one
                b_rows, p_rows = _budgets(rb, rp, rm, mu_rows, floor, robot, base_still=~b_beside,
                                          platform_still=~p_beside, share=share)
                amax = np.minimum(robot.platform_accel_max, np.minimum(p_rows[:-1], p_rows[1:]))
                bmax = np.minimum(b_rows[:-1], b_rows[1:])
                sig, d = law(amax, bmax)
                if best is None or d.sum() < best[1].sum():
                    best = (sig, d)
            sigma, dt = best
        else:
            sigma, dt = law(None, None)

    def at_rows(q):
        """Row velocities: ṡ_i times the mean tangent of the intervals beside row i."""
        out = np.zeros((R,) + q.shape[1:])
        if R > 1:
            cnt = np.zeros(R)
            out[:-1] += q
            out[1:] += q
            cnt[:-1] += 1
            cnt[1:] += 1
            out /= cnt.reshape((R,) + (1,) * (q.ndim - 1))
            out *= sigma.reshape((R,) + (1,) * (q.ndim - 1))
        return out

    v_lin, v_yaw, v_len, v_p = at_rows(ql), at_rows(qy), at_rows(qw), at_rows(qp)

    # final rows: a duplicate after every dwell row
    e = np.repeat(np.arange(R), np.where(dwell_row, 2, 1))
    dup = np.zeros(e.size, dtype=bool)
    dup[1:] = e[1:] == e[:-1]
    dt_pad = np.concatenate([dt, [0.0]])
    steps = np.where(dup[1:], dwell, dt_pad[e[:-1]])
    t = np.concatenate([[0.0], np.cumsum(steps)])
    sample = np.where(dup, last[e], first[e])

    # time of every plan sample: arrival for the first sample of a row, departure for the others
    t_arrive = t[np.flatnonzero(~dup)]
    t_depart = t_arrive.copy()
    t_depart[dwell_row] = t[np.flatnonzero(dup)]
    sample_times = np.where(np.arange(n) == first[row_of], t_arrive[row_of], t_depart[row_of])

    fb, fp = rb[e], rp[e]
    acc = row_accelerations(t, fp)
    fm = rm[e]
    td = tension_distribution(fb, fp, robot, wrench=_force(acc, fm[:, 0]))
    mu = mu_own[e]
    levels = level_up(np.abs(base_row_accelerations(t, fb)).max(axis=1), robot)
    mu_dyn = _dyn_margins(fb, fp, fm, levels, acc, robot)
    if plan_mu is not None:
        ref = plan_mu[sample]
        bad = np.abs(mu - ref) > _MU_RTOL * (1.0 + np.abs(ref))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            own = as_plan(plan).robot if isinstance(plan, (Plan, dict)) else None
            why = ("its samples were changed after planning (with the plan's own robot; `mcdpr verify` or "
                   "validate_plan lists the rules the plan breaks)" if own is not None and own == robot else
                   "the plan was made for another robot (use Robot.from_dict(plan['robot'])) or its samples were "
                   "changed after planning")
            raise InputError(
                f"plan.samples.mu[{int(sample[i])}] = {ref[i]:.6g} N but the capacity margin with the given robot is "
                f"{mu[i]:.6g} N: {why}")
    return Trajectory(
        t=t, bases=fb, platform=fp,
        base_speed=v_lin[e], yaw_rate=v_yaw[e], cable_length=rl[e], cable_length_rate=v_len[e],
        tension=td.tensions, tension_margin=td.margin, mu=mu, platform_velocity=v_p[e],
        sample=sample.astype(np.int64), stop=rest[e], sample_times=sample_times, dwell=dwell,
        platform_acceleration=acc, mu_dyn=mu_dyn, mu_dyn_min=floor, platform_mass=fm,
    )


# ---------------------------------------------------------------------------------- outputs
def timed_plan(plan: Plan | dict, traj: Trajectory) -> Plan:
    """A copy of ``plan`` (a :class:`~mcdpr_ompl.plan.Plan`) whose ``samples.t`` are the seconds of ``traj``.

    ``stats`` gains ``timed = True``, ``duration_s`` [s], ``dwell_s`` [s] and ``stop_samples``
    (plan sample indices where the robot is at rest; at a pick/place stop it arrives at
    ``samples.t[i]`` and leaves ``dwell_s`` later), all in ``stats.extra``. The input plan is not
    modified.

    Raises
    ------
    InputError
        When ``traj`` was not made from ``plan`` (sample count or configurations differ).
    """
    if not isinstance(traj, Trajectory):
        raise InputError(f"traj: expected a Trajectory, got {type(traj).__name__}")
    bases, platform, *_ = _plan_samples(plan)
    n = bases.shape[0]
    if traj.sample_times.shape != (n,) or traj.sample.size == 0 or int(traj.sample.max()) >= n:
        raise InputError(f"traj: made for a plan of {traj.sample_times.shape[0]} samples, this plan has {n}")
    if (np.abs(bases[traj.sample] - traj.bases).max() > WAYPOINT_TOL
            or np.abs(platform[traj.sample] - traj.platform).max() > WAYPOINT_TOL):
        raise InputError("traj: its configurations are not this plan's samples")
    p = as_plan(plan)
    st = np.asarray(traj.sample_times, dtype=np.float64).copy()
    return p.with_samples(replace(p.samples, t=st), timed=True, duration_s=traj.duration, dwell_s=float(traj.dwell),
                          stop_samples=sorted({int(s) for s in traj.sample[traj.stop]}))


def trajectory_table(traj: Trajectory) -> np.ndarray:
    """The exported rows: shape (N, len(TRAJECTORY_COLUMNS)), columns :data:`TRAJECTORY_COLUMNS`."""
    n = len(traj)
    cols = [traj.t[:, None]]
    per_base = np.stack([traj.bases[:, :, 0], traj.bases[:, :, 1], traj.bases[:, :, 2],
                         traj.base_speed, traj.yaw_rate], axis=2).reshape(n, -1)
    per_cable = np.stack([traj.cable_length, traj.cable_length_rate, traj.tension], axis=2).reshape(n, -1)
    cols += [per_base, per_cable, traj.platform, traj.mu[:, None], traj.platform_velocity,
             traj.tension_margin[:, None], traj.platform_acceleration, traj.mu_dyn[:, None],
             traj.platform_mass[:, :1], traj.sample[:, None].astype(np.float64),
             traj.stop[:, None].astype(np.float64)]
    return np.concatenate(cols, axis=1)


def _atomic_write(out_path, write) -> None:
    """Write through ``write(file)`` into memory, then atomically to ``out_path`` (planfile's writer)."""
    from .planfile import atomic_write_text
    buf = io.StringIO(newline="")
    write(buf)
    atomic_write_text(out_path, buf.getvalue())


def export_trajectory(traj: Trajectory, out_path, fmt: str = "csv") -> None:
    """Write one row per time step to ``out_path``, atomically (temporary file + ``os.replace``).

    ``fmt="csv"``: a header of :data:`TRAJECTORY_COLUMNS` then the rows, floats with 17
    significant digits (exact round trip), ``sample`` and ``stop`` as integers.
    ``fmt="json"``: ``{"format": "mcdpr-trajectory/1", "columns": [...], "duration_s": ...,
    "dwell_s": ..., "rows": [[...], ...]}``.

    Raises
    ------
    InputError
        Unknown ``fmt`` or a missing output directory.
    """
    if fmt not in ("csv", "json"):
        raise InputError(f"fmt: expected 'csv' or 'json', got {fmt!r}")
    if not isinstance(traj, Trajectory):
        raise InputError(f"traj: expected a Trajectory, got {type(traj).__name__}")
    table = trajectory_table(traj)
    n_float = len(TRAJECTORY_COLUMNS) - 2

    if fmt == "csv":
        def write(fh):
            fh.write(",".join(TRAJECTORY_COLUMNS) + "\n")
            for row in table:
                fh.write(",".join([repr(float(v)) for v in row[:n_float]] + [str(int(v)) for v in row[n_float:]]) + "\n")
    else:
        def write(fh):
            rows = [[float(v) for v in row[:n_float]] + [int(v) for v in row[n_float:]] for row in table]
            floor = traj.mu_dyn_min if math.isfinite(traj.mu_dyn_min) else None
            json.dump({"format": TRAJECTORY_FORMAT, "columns": list(TRAJECTORY_COLUMNS),
                       "duration_s": traj.duration, "dwell_s": float(traj.dwell), "mu_dyn_min_N": floor,
                       "rows": rows},
                      fh, allow_nan=False)
            fh.write("\n")
    _atomic_write(out_path, write)


# ------------------------------------------------------------------------------------ checks
def _worst(values, limit, tol, what, unit, t, offset=0):
    """One message for the worst excess of |values| over limit (1 + tol), or None."""
    v = np.abs(values)
    excess = v > limit * (1.0 + tol)
    if not excess.any():
        return None
    flat = np.argmax(np.where(excess, v, -np.inf))
    idx = np.unravel_index(flat, v.shape)
    row = int(idx[0]) + offset
    extra = f" (index {int(idx[1]) + 1})" if v.ndim > 1 else ""
    return (f"{what}{extra} {float(v[idx]):.6g} {unit} exceeds {limit:.6g} {unit} at row {row} "
            f"(t = {float(t[min(row, t.size - 1)]):.6g} s); {int(excess.sum())} violation(s)")


def check_trajectory(traj: Trajectory, robot: Robot, *, tol: float = 1e-6) -> list[str]:
    """Problems of a trajectory, from its rows alone; an empty list when it is fine.

    Checks, with ``tol`` relative on limits (a limit L holds when |value| <= L (1 + tol)) and
    absolute in m, N or m/s elsewhere:

    - shapes consistent and values finite; times strictly increasing;
    - by finite differences of the rows: interval mean base speed |Δ(x, y)| / Δt, yaw rate
      |wrap(Δyaw)| / Δt, winch speed |Δlength| / Δt and platform speed |Δp| / Δt within their
      limits; base linear acceleration (signed speed along the mean heading) and platform
      acceleration (vector) (V_i - V_{i-1}) / ((Δt_{i-1} + Δt_i) / 2) within theirs;
    - the row velocities (base_speed, yaw_rate, cable_length_rate, platform_velocity) within
      the speed limits and zero (|v| <= tol) at rest rows;
    - cable lengths equal to ||a_j - p|| recomputed from the positions (to tol m);
    - the platform acceleration of every row recomputed by finite differences
      (:func:`row_accelerations`) and equal to ``platform_acceleration`` (to tol (1 + |a|));
    - tensions balance the dynamic wrench, W t = m_p (a + g z), to tol N, lie within
      [t_min - tol, c_j + tol] (c_j the tipping-capped bound) and tension_margin matches them;
    - µ equal to the capacity margin of ``robot`` (to tol (1 + |µ|)), mu_dyn to its dynamic
      margin at the recomputed platform and base accelerations, and mu_dyn >= mu_dyn_min at every row.

    Parameters
    ----------
    traj : Trajectory
    robot : Robot
    tol : float, optional
        Tolerance, > 0.

    Returns
    -------
    list of str
    """
    if not isinstance(traj, Trajectory):
        raise InputError(f"traj: expected a Trajectory, got {type(traj).__name__}")
    if not isinstance(robot, Robot):
        raise InputError(f"robot: expected a Robot, got {type(robot).__name__}")
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not math.isfinite(tol) or tol <= 0.0:
        raise InputError(f"tol: expected a finite number > 0, got {tol!r}")
    n = len(traj)
    shapes = {"t": (n,), "bases": (n, 4, 3), "platform": (n, 3), "base_speed": (n, 4), "yaw_rate": (n, 4),
              "cable_length": (n, 4), "cable_length_rate": (n, 4), "tension": (n, 4), "tension_margin": (n,),
              "mu": (n,), "platform_velocity": (n, 3), "sample": (n,), "stop": (n,),
              "platform_acceleration": (n, 3), "mu_dyn": (n,), "platform_mass": (n, 2)}
    bad = [f"{k}: shape {getattr(traj, k).shape}, expected {s}" for k, s in shapes.items() if getattr(traj, k).shape != s]
    if bad:
        return bad
    if n == 0:
        return ["trajectory has no rows"]
    nonfinite = [k for k in shapes if k not in ("sample", "stop") and not np.isfinite(getattr(traj, k)).all()]
    if nonfinite:
        return [f"{k}: non-finite values" for k in nonfinite]
    problems: list[str] = []
    t = traj.t
    dt = np.diff(t)
    if np.any(dt <= 0.0):
        i = int(np.flatnonzero(dt <= 0.0)[0])
        return problems + [f"times not strictly increasing at rows {i}-{i + 1} ({t[i]:.9g} s, {t[i + 1]:.9g} s)"]
    if np.any(np.diff(traj.sample) < 0):
        problems.append("sample indices decrease")

    b, p, length = traj.bases, traj.platform, traj.cable_length
    msgs = []
    if n > 1:
        lin = signed_steps(b)
        dist = np.abs(lin)
        dyaw = wrap_angle(np.diff(b[:, :, 2], axis=0))
        dpv = np.diff(p, axis=0)
        msgs += [
            _worst(dist / dt[:, None], robot.base_speed_max, tol, "base speed (finite difference)", "m/s", t),
            _worst(dyaw / dt[:, None], robot.base_yaw_rate_max, tol, "base yaw rate (finite difference)", "rad/s", t),
            _worst(np.diff(length, axis=0) / dt[:, None], robot.winch_speed_max, tol,
                   "winch speed (finite difference)", "m/s", t),
            _worst(np.linalg.norm(dpv, axis=1) / dt, robot.platform_speed_max, tol,
                   "platform speed (finite difference)", "m/s", t),
        ]
        if n > 2:
            v = lin / dt[:, None]
            mid = 0.5 * (dt[:-1] + dt[1:])
            msgs.append(_worst(np.diff(v, axis=0) / mid[:, None], robot.base_accel_max, tol,
                               "base linear acceleration (finite difference)", "m/s²", t, offset=1))
            vp = dpv / dt[:, None]
            msgs.append(_worst(np.linalg.norm(np.diff(vp, axis=0), axis=1) / mid, robot.platform_accel_max, tol,
                               "platform acceleration (finite difference)", "m/s²", t, offset=1))
    msgs += [
        _worst(traj.base_speed, robot.base_speed_max, tol, "base_speed", "m/s", t),
        _worst(traj.yaw_rate, robot.base_yaw_rate_max, tol, "yaw_rate", "rad/s", t),
        _worst(traj.cable_length_rate, robot.winch_speed_max, tol, "cable_length_rate", "m/s", t),
        _worst(np.linalg.norm(traj.platform_velocity, axis=1), robot.platform_speed_max, tol,
               "platform_velocity", "m/s", t),
    ]
    problems += [m for m in msgs if m]
    if traj.stop.any():
        vel = np.concatenate([traj.base_speed, traj.yaw_rate, traj.cable_length_rate, traj.platform_velocity], axis=1)
        moving = np.abs(vel[traj.stop]).max(axis=1) > tol
        if moving.any():
            i = int(np.flatnonzero(traj.stop)[np.flatnonzero(moving)[0]])
            problems.append(f"row {i} (t = {t[i]:.6g} s) is a rest row but its velocities are not zero")

    # geometry and statics, recomputed here from the positions
    rel = np.concatenate([b[:, :, :2] - p[:, None, :2],
                          np.broadcast_to(robot.exit_height - p[:, None, 2:3], (n, 4, 1))], axis=2)
    ln = np.sqrt((rel ** 2).sum(axis=2))
    err = np.abs(ln - length)
    if err.max() > tol:
        i, j = np.unravel_index(np.argmax(err), err.shape)
        problems.append(f"cable {j + 1} length {length[i, j]:.9g} m at row {i} differs from ||a_j - p|| = "
                        f"{ln[i, j]:.9g} m by {err[i, j]:.3g} m")
    u = rel / np.where(ln > 0.0, ln, 1.0)[:, :, None]
    acc = row_accelerations(t, p)
    acc_err = np.abs(acc - traj.platform_acceleration) - tol * (1.0 + np.abs(acc))
    if acc_err.max() > 0.0:
        i = int(np.unravel_index(np.argmax(acc_err), acc_err.shape)[0])
        problems.append(f"platform_acceleration at row {i} is not the finite difference of the rows "
                        f"({acc[i].round(6).tolist()} m/s²)")
    pm = traj.platform_mass
    wrench = np.einsum("njk,nj->nk", u, traj.tension) - _force(acc, pm[:, 0])
    res = np.linalg.norm(wrench, axis=1)
    if res.max() > tol:
        i = int(np.argmax(res))
        problems.append(f"tensions do not balance the dynamic wrench at row {i}: |W t - m (a + g z)| = "
                        f"{res[i]:.3g} N ({int((res > tol).sum())} row(s))")
    caps = tension_caps_from_tipping(b, p, robot)
    low = robot.tension_min - traj.tension
    high = traj.tension - caps
    worst = np.maximum(low, high)
    if worst.max() > tol:
        i, j = np.unravel_index(np.argmax(worst), worst.shape)
        problems.append(f"cable {j + 1} tension {traj.tension[i, j]:.6g} N at row {i} is outside "
                        f"[{robot.tension_min:.6g}, {caps[i, j]:.6g}] N by {worst[i, j]:.3g} N")
    margin = np.minimum(traj.tension - robot.tension_min, caps - traj.tension).min(axis=1)
    if np.abs(margin - traj.tension_margin).max() > tol:
        i = int(np.argmax(np.abs(margin - traj.tension_margin)))
        problems.append(f"tension_margin {traj.tension_margin[i]:.6g} N at row {i} does not match the tensions "
                        f"({margin[i]:.6g} N)")
    mu = _margins(b, p, pm[:, 0], robot)
    mu_err = np.abs(mu - traj.mu) - tol * (1.0 + np.abs(mu))
    if mu_err.max() > 0.0:
        i = int(np.argmax(mu_err))
        problems.append(f"mu {traj.mu[i]:.6g} N at row {i} is not the capacity margin {mu[i]:.6g} N of this robot")
    levels = level_up(np.abs(base_row_accelerations(t, b)).max(axis=1), robot)
    mu_dyn = _dyn_margins(b, p, pm, levels, acc, robot)
    dyn_err = np.abs(mu_dyn - traj.mu_dyn) - tol * (1.0 + np.abs(mu_dyn))
    if dyn_err.max() > 0.0:
        i = int(np.argmax(dyn_err))
        problems.append(f"mu_dyn {traj.mu_dyn[i]:.6g} N at row {i} is not the dynamic capacity margin "
                        f"{mu_dyn[i]:.6g} N at the row's acceleration")
    floor = traj.mu_dyn_min
    if math.isfinite(floor):
        low = mu_dyn < floor - tol * (1.0 + abs(floor) + float(pm.max()) * robot.platform_accel_max)
        if low.any():
            i = int(np.flatnonzero(low)[np.argmin(mu_dyn[low])])
            problems.append(f"dynamic capacity margin {mu_dyn[i]:.6g} N at row {i} (t = {t[i]:.6g} s) is below the "
                            f"floor {floor:.6g} N; {int(low.sum())} row(s)")
    return problems


def export_plan_file(plan: Plan | dict, robot: Robot, out_path, *, fmt: str = "csv", dwell: float = 0.0,
                     mu_dyn_min: float | None = None) -> Trajectory:
    """Time a plan, check the result and write it: the command line's ``--trajectory-out``.

    Runs :func:`time_parameterise`, then :func:`check_trajectory` (default tolerance), then
    :func:`export_trajectory`. Nothing is written when the check fails.

    Raises
    ------
    InputError
        Unknown ``fmt``, a malformed plan, or a trajectory that fails its check (e.g. a sample
        whose tensions cannot be kept within their bounds); the message lists the problems.
    """
    if fmt not in ("csv", "json"):
        raise InputError(f"fmt: expected 'csv' or 'json', got {fmt!r}")
    traj = time_parameterise(plan, robot, dwell=dwell, mu_dyn_min=mu_dyn_min)
    problems = check_trajectory(traj, robot)
    if problems:
        more = f" (and {len(problems) - 3} more)" if len(problems) > 3 else ""
        raise InputError("the timed trajectory fails its check: " + "; ".join(problems[:3]) + more)
    export_trajectory(traj, out_path, fmt)
    return traj


def write_trajectory(plan: Plan | dict, out_path, *, fmt: str | None = None, dwell: float = 0.0,
                     mu_dyn_min: float | None = None) -> Trajectory:
    """From a plan to a trajectory file in one call: time it with its own robot's limits, check it, write it.

    Parameters
    ----------
    plan : Plan (or a plan-format mapping)
    out_path : str or Path — ``.csv`` or ``.json`` (``docs/formats.md``, "Trajectory files").
    fmt : "csv" or "json"; default: from the extension of ``out_path``.
    dwell : float [s] — rest at every pick/place way-point.
    mu_dyn_min : float [N] — floor of the dynamic µ (default half the plan's µ min; -inf: none).

    Returns
    -------
    Trajectory — what was written (its ``duration`` is the task duration [s]).

    Raises
    ------
    InputError
        A name that ends in neither .csv nor .json (without ``fmt``), a malformed plan, or a
        trajectory that fails its check; nothing is written then.
    """
    from pathlib import Path

    p = as_plan(plan)
    if fmt is None:
        fmt = Path(out_path).suffix.lower().lstrip(".")
        if fmt not in ("csv", "json"):
            raise InputError(f"{out_path}: a trajectory file name ends in .csv or .json (or give fmt)")
    return export_plan_file(p, p.robot, out_path, fmt=fmt, dwell=dwell, mu_dyn_min=mu_dyn_min)
