"""The time law of a dense path: how fast the robot can follow it within its motion limits.

Pure array functions, shared by the time parameterisation of plans
(:func:`mcdpr_ompl.trajectory.time_parameterise`, which documents the discretisation and the
solution method) and by the post-optimisation (:mod:`mcdpr_ompl.optimise`, whose cost is the
duration of :func:`path_duration`). Rows are distinct configurations; ``ds`` (K,) is each
interval's full-speed time [s], ``x`` (K + 1,) = ṡ² at the rows.
"""

from __future__ import annotations

import numpy as np

from . import _kernels
from .motion import signed_steps, wrap_angle
from .robot import N_BASES, Robot
from .statics import cable_vectors

__all__ = ["path_duration", "STILL_S"]

#: Consecutive samples whose full-speed travel time is below this are one configuration [s].
STILL_S = 1e-9


def _interval_motion(bases, platform, lengths):
    """Per-interval increments: signed base travel (K,4), yaw (K,4), length (K,4), platform (K,3)."""
    lin = signed_steps(bases)
    dyaw = wrap_angle(np.diff(bases[:, :, 2], axis=0))
    return lin, dyaw, np.diff(lengths, axis=0), np.diff(platform, axis=0)


def _full_speed_time(lin, dyaw, dl, dp, robot: Robot):
    """Duration of each interval at the tightest speed limit: the path parameter step Δs [s]."""
    return np.maximum.reduce([
        np.abs(lin).max(axis=1) / robot.base_speed_max,
        np.abs(dyaw).max(axis=1) / robot.base_yaw_rate_max,
        np.abs(dl).max(axis=1) / robot.winch_speed_max,
        np.linalg.norm(dp, axis=1) / robot.platform_speed_max,
    ])


# ------------------------------------------------------------------------------ the time law
def _acceleration_constraints(ds, qlin, qp, rest, robot: Robot, lam=None, platform_accel=None, base_accel=None):
    """Two-point constraints a x_k + b x_{k+1} <= 1 of every interval k, arrays of shape (K, M).

    For each accelerated quantity (signed linear speed of each base, platform velocity vector)
    and each kind (departure w: tangents p = q'_k -> r = q'_{k+1}; arrival z: p = q'_{k-1} ->
    r = q'_k), the exact condition (ṡ_k + ṡ_{k+1}) |r ṡ_{k+1} - p ṡ_k| <= 2 a Δs_k reads
    |q̄ (x_{k+1} - x_k) + (Δ / 2) S| <= 2 a Δs_k with q̄ = (p + r) / 2, Δ = r - p and
    S = (ṡ_k + ṡ_{k+1})². Splitting Δ into its parts along q̄ (Δ∥, signed) and across it (|Δ⊥|,
    zero for the scalar base speeds) and bounding the norm by the sum of the two parts gives, for
    each sign ±, ±|q̄| (x_{k+1} - x_k) + c S <= 2 a Δs_k with c = (±Δ∥ + |Δ⊥|) / 2. S is then replaced
    by a linear bound on the safe side: S >= x_k + x_{k+1} where c < 0, and where c > 0 the
    tangent bound S <= (1 + λ_k) x_k + (1 + 1/λ_k) x_{k+1} (AM-GM, exact for λ_k = ṡ_{k+1} / ṡ_k).
    Every choice of λ_k > 0 gives sufficient constraints. Δ (the tangent jump at a row) is zero at
    the first and last row and at rest rows, where ṡ = 0 cancels it.

    Parameters
    ----------
    lam : ndarray, shape (K,), optional
        λ_k of the tangent bounds; default 1 (S <= 2 (x_k + x_{k+1})).
    platform_accel, base_accel : ndarray, shape (K,) [m/s²], optional
        Platform and base linear acceleration limits per interval (default ``robot.platform_accel_max``
        and ``robot.base_accel_max`` on all): the finite-difference acceleration at a row is then
        bounded by the larger limit of the two intervals beside it.
    """
    n_rows = ds.shape[0] + 1
    lam = np.ones(n_rows - 1) if lam is None else lam
    corner = np.zeros(n_rows, dtype=bool)
    corner[1:-1] = ~rest[1:-1]
    jl = np.zeros((n_rows, N_BASES, 1))
    jp = np.zeros((n_rows, 1, 3))
    jl[1:-1, :, 0] = qlin[1:] - qlin[:-1]
    jp[1:-1, 0] = qp[1:] - qp[:-1]
    jl[~corner] = 0.0
    jp[~corner] = 0.0
    hi_a = (1.0 + lam)[:, None]
    hi_b = (1.0 + 1.0 / lam)[:, None]
    a_parts, b_parts = [], []
    pa = robot.platform_accel_max if platform_accel is None else platform_accel
    ba = robot.base_accel_max if base_accel is None else base_accel
    for q, jump, amax in ((qlin[:, :, None], jl, ba), (qp[:, None, :], jp, pa)):
        g = (2.0 * amax * ds)[:, None]
        for delta, qbar in ((jump[1:], q + 0.5 * jump[1:]), (jump[:-1], q - 0.5 * jump[:-1])):
            Q = np.linalg.norm(qbar, axis=2)                                   # (K, C)
            d_norm = np.linalg.norm(delta, axis=2)
            # component of Δ along the unit direction of q̄ (along Δ itself where q̄ = 0)
            along = np.where(Q > 0.0, (qbar * delta).sum(axis=2) / np.where(Q > 0.0, Q, 1.0), d_norm)
            across = np.sqrt(np.maximum(d_norm ** 2 - along ** 2, 0.0))
            for sign in (1.0, -1.0):
                c = 0.5 * (sign * along + across)
                up = c > 0.0
                a_parts.append((-sign * Q + c * np.where(up, hi_a, 1.0)) / g)
                b_parts.append((sign * Q + c * np.where(up, hi_b, 1.0)) / g)
    return np.concatenate(a_parts, axis=1), np.concatenate(b_parts, axis=1)


def _time_law(ds, qlin, qp, rest, robot: Robot, *, max_rounds=8, rtol=1e-6, platform_accel=None,
              base_accel=None):
    """x = ṡ² at every row: greedy passes, then convex refinement with adaptive tangent bounds.

    Round 0 uses λ = 1; each later round sets λ_k = sqrt(x_{k+1} / x_k) (clipped to
    [1e-4, 1e4]) at the current profile, which keeps it feasible and makes the bound exact there,
    and refines again, until the duration improves by less than ``rtol`` (relative).
    ``platform_accel``, ``base_accel`` (K,): per-interval acceleration limits (see
    :func:`_acceleration_constraints`).
    """
    cap = np.where(rest, 0.0, 1.0)
    a, b = _acceleration_constraints(ds, qlin, qp, rest, robot, platform_accel=platform_accel, base_accel=base_accel)
    x = _refine(ds, a, b, cap, _reachability(a, b, cap))
    best = _path_time(ds, x)
    for _ in range(max_rounds):
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.sqrt(x[1:] / x[:-1])
        lam = np.where(np.isfinite(lam), lam, np.where(x[1:] > 0.0, 1e4, 1.0))
        lam = np.clip(np.where(lam > 0.0, lam, 1e-4), 1e-4, 1e4)
        a, b = _acceleration_constraints(ds, qlin, qp, rest, robot, lam, platform_accel, base_accel)
        x_new = _refine(ds, a, b, cap, x, start_gap=1e-3)
        t_new = _path_time(ds, x_new)
        if t_new >= best * (1.0 - rtol):
            if t_new < best:
                x = x_new
            break
        x, best = x_new, t_new
    return x


def _reachability(a, b, cap):
    """Greedy maximal profile x = ṡ² under a_k x_k + b_k x_{k+1} <= 1 (row-wise) and 0 <= x <= cap.

    Each constraint with b > 0 is an upper line y <= (1 - a x) / b for y = x_{k+1}, with b < 0 a
    lower line y >= (a x - 1) / |b|, with b = 0 a bound x <= 1 / a. Since every constraint holds at
    (0, 0), the x_k from which some admissible x_{k+1} in [0, hi_{k+1}] exists form an interval
    [0, hi_k]: the smallest crossing of a lower line (or y = 0) with an upper line (or y = hi_{k+1}).
    Backward pass: hi_k; forward pass: x_0 = hi_0, then the largest admissible x_{k+1} <= hi_{k+1}.

    Parameters
    ----------
    a, b : ndarray, shape (K, M)
    cap : ndarray, shape (K + 1,)

    Returns
    -------
    x : ndarray, shape (K + 1,)
    """
    K = a.shape[0]
    kernel = _kernels.reachability()
    if kernel is not None:
        return kernel(np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64),
                      np.ascontiguousarray(cap, dtype=np.float64), np.empty(K + 1))
    return _reachability_numpy(a, b, cap)


def _reachability_numpy(a, b, cap):
    """:func:`_reachability` with numpy (one call per row), where the compiled kernel is not available."""
    K = a.shape[0]
    upper = b > 0.0
    lower = b < 0.0
    pos_a = a > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        su = np.where(upper, -a / b, 0.0)                    # upper lines y = su x + iu
        iu = np.where(upper, 1.0 / b, np.inf)
        sl = np.where(lower, a / -b, 0.0)                    # lower lines y = sl x + il
        il = np.where(lower, 1.0 / b, -np.inf)
        inv_a = np.where(pos_a, 1.0 / np.where(pos_a, a, 1.0), np.inf)
    # hi-independent bounds on x_k: b = 0 rows, y = 0 under every upper line, lower under upper
    x_fixed = np.where((b == 0.0) | upper, inv_a, np.inf).min(axis=1)
    c = sl[:, :, None] - su[:, None, :]
    ok = (c > 0.0) & lower[:, :, None] & upper[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = np.where(ok, (iu[:, None, :] - il[:, :, None]) / np.where(ok, c, 1.0), np.inf)
    x_fixed = np.minimum(x_fixed, cross.reshape(K, -1).min(axis=1))
    # lower lines under y = hi_{k+1}: x_k <= (hi |b| + 1) / a
    low_sel = lower & pos_a
    low_nb = np.where(low_sel, -b, 0.0)
    low_inva = np.where(low_sel, inv_a, np.inf)
    up_a = np.where(upper, a, 0.0)
    up_invb = np.where(upper, iu, np.inf)

    hi = np.empty(K + 1)
    hi[K] = cap[K]
    for k in range(K - 1, -1, -1):
        hi[k] = min(cap[k], x_fixed[k], float(np.min((hi[k + 1] * low_nb[k] + 1.0) * low_inva[k])))
    x = np.empty(K + 1)
    x[0] = hi[0]
    for k in range(K):
        y = min(hi[k + 1], float(np.min((1.0 - up_a[k] * x[k]) * up_invb[k])))
        x[k + 1] = y if y > 0.0 else 0.0
    return x


def _path_time(ds, x):
    """Duration sum_k 2 Δs_k / (ṡ_k + ṡ_{k+1}) of the intervals not both at rest [s]."""
    s = np.sqrt(x)
    den = s[:-1] + s[1:]
    return float(np.sum(np.where(den > 0.0, 2.0 * ds / np.where(den > 0.0, den, 1.0), 0.0)))


def _refine(ds, a, b, cap, x0, *, rel_gap=1e-6, start_gap=1.0, max_newton=300):
    """Minimise the path time over the same constraints, from the feasible profile ``x0``.

    The time sum_k 2 Δs_k / (√x_k + √x_{k+1}) is convex in x (the reciprocal of a positive concave
    function) and every constraint is linear in two neighbouring x, so a log-barrier method
    with Newton steps on a tridiagonal system (``scipy.linalg.solveh_banded``) reaches the
    optimum of the discretised problem to the relative duality gap ``rel_gap``; every iterate is
    strictly feasible. ``start_gap`` is the relative gap of the first centring (small when
    ``x0`` is already near the optimum). Returns the shorter of the refined profile and ``x0``.
    """
    from scipy.linalg import LinAlgError, solveh_banded

    free = cap > 0.0
    if not free.any():
        return x0
    R = cap.size
    c = 2.0 * ds
    live = free[:-1] | free[1:]
    a = np.where(free[:-1, None], a, 0.0)
    b = np.where(free[1:, None], b, 0.0)
    # rows with a <= 0 and b <= 0 never bind (x >= 0): keep the others, packed to the left
    binding = (a > 0.0) | (b > 0.0)
    order = np.argsort(~binding, axis=1, kind="stable")
    width = max(int(binding.sum(axis=1).max(initial=0)), 1)
    sel = order[:, :width]
    a = np.where(np.take_along_axis(binding, sel, 1), np.take_along_axis(a, sel, 1), 0.0)
    b = np.where(np.take_along_axis(binding, sel, 1), np.take_along_axis(b, sel, 1), 0.0)
    pos = np.maximum(a, 0.0) + np.maximum(b, 0.0)
    delta = 0.5 / max(1.0, float(pos.max(initial=0.0)))
    theta = min(1e-3, start_gap)
    x = np.where(free, (1.0 - theta) * np.clip(x0, 0.0, cap) + theta * delta * cap, 0.0)
    n_con = int(np.count_nonzero(binding)) + 2 * int(free.sum())
    capf = np.where(free, cap, 1.0)

    def slacks(x):
        return 1.0 - a * x[:-1, None] - b * x[1:, None]

    def dphi(x, dx, step, sl, rate, t):
        """phi(x + step dx) - phi(x), computed from differences (no cancellation)."""
        xn = x + step * dx
        s, sn = np.sqrt(x), np.sqrt(np.maximum(xn, 0.0))
        dsq = np.where(free, step * dx / np.where(free, s + sn, 1.0), 0.0)          # √x_new - √x
        den = s[:-1] + s[1:]
        den_n = sn[:-1] + sn[1:]
        dtime = np.where(live, -c * (dsq[:-1] + dsq[1:]) / np.where(live, den * den_n, 1.0), 0.0).sum()
        xf = np.where(free, x, 1.0)
        up = capf - np.where(free, x, 0.0)
        return (t * dtime - np.log1p(-step * rate / sl).sum()
                - np.log1p(np.where(free, step * dx / xf, 0.0)).sum()
                - np.log1p(np.where(free, -step * dx / up, 0.0)).sum())

    if not (np.all(slacks(x) > 0.0) and np.all(x[free] > 0.0) and np.all(x[free] < cap[free])):
        return x0
    t_bar = n_con / (max(start_gap, rel_gap) * max(_path_time(ds, x), 1e-12))
    newton = 0
    while newton < max_newton:
        while newton < max_newton:
            newton += 1
            s = np.sqrt(x)
            den = np.where(live, s[:-1] + s[1:], 1.0)
            inv2s = np.where(free, 0.5 / np.where(free, s, 1.0), 0.0)
            inv4s3 = np.where(free, 0.25 / np.where(free, s * x, 1.0), 0.0)
            cg = np.where(live, c / den ** 2, 0.0)
            ch = np.where(live, 2.0 * c / den ** 3, 0.0)
            grad = np.zeros(R)
            diag = np.zeros(R)
            grad[:-1] -= t_bar * cg * inv2s[:-1]
            grad[1:] -= t_bar * cg * inv2s[1:]
            diag[:-1] += t_bar * (ch * inv2s[:-1] ** 2 + cg * inv4s3[:-1])
            diag[1:] += t_bar * (ch * inv2s[1:] ** 2 + cg * inv4s3[1:])
            off = t_bar * ch * inv2s[:-1] * inv2s[1:]
            w1 = 1.0 / slacks(x)
            w2 = w1 * w1
            grad[:-1] += (a * w1).sum(axis=1)
            grad[1:] += (b * w1).sum(axis=1)
            diag[:-1] += (a * a * w2).sum(axis=1)
            diag[1:] += (b * b * w2).sum(axis=1)
            off += (a * b * w2).sum(axis=1)
            xf = np.where(free, x, 1.0)
            up = capf - np.where(free, x, 0.0)
            grad += np.where(free, -1.0 / xf + 1.0 / up, 0.0)
            diag += np.where(free, 1.0 / xf ** 2 + 1.0 / up ** 2, 0.0)
            grad[~free] = 0.0
            diag[~free] = 1.0
            off[~(free[:-1] & free[1:])] = 0.0
            ab = np.zeros((2, R))
            ab[0, 1:] = off
            ab[1] = diag
            try:
                dx = solveh_banded(ab, -grad)
            except (LinAlgError, ValueError):
                newton = max_newton
                break
            dec = float(-grad @ dx)
            if not np.isfinite(dec) or 0.5 * dec <= 1e-6:
                break
            # largest step keeping every slack and bound positive, then backtracking (Armijo)
            rate = a * dx[:-1, None] + b * dx[1:, None]
            sl = slacks(x)
            with np.errstate(divide="ignore", invalid="ignore"):
                lim = np.where(rate > 0.0, sl / rate, np.inf).min(initial=np.inf)
                lim = min(lim, np.where(free & (dx < 0.0), x / -dx, np.inf).min(initial=np.inf),
                          np.where(free & (dx > 0.0), (capf - x) / dx, np.inf).min(initial=np.inf))
            step = min(1.0, 0.99 * lim)
            while step > 1e-12 and not (dphi(x, dx, step, sl, rate, t_bar) <= -0.25 * step * dec):
                step *= 0.5
            if step <= 1e-12:
                break
            x = x + step * dx
        if n_con / t_bar < rel_gap * _path_time(ds, x):
            break
        t_bar *= 20.0
    x = np.where(free, x, 0.0)
    return x if _path_time(ds, x) < _path_time(ds, x0) else x0


def _rest_to_rest_time(ds, qlin, qp, robot: Robot, platform_accel=None, base_accel=None):
    """Fastest rest-to-rest duration of each interval (bang-bang in the path parameter) [s].

    ``platform_accel``, ``base_accel`` (K,) [m/s²]: per-interval limits (default the robot's)."""
    pa = robot.platform_accel_max if platform_accel is None else platform_accel
    ba = robot.base_accel_max if base_accel is None else np.asarray(base_accel)[:, None]
    with np.errstate(divide="ignore"):
        alpha = np.minimum(
            np.where(np.abs(qlin) > 0.0, ba / np.abs(qlin), np.inf).min(axis=1),
            np.where(np.linalg.norm(qp, axis=1) > 0.0, pa / np.linalg.norm(qp, axis=1), np.inf))
    inv = np.where(np.isfinite(alpha), 1.0 / alpha, 0.0)
    trapezoid = ds + inv
    triangle = 2.0 * np.sqrt(ds * inv)
    return np.where(ds >= inv, trapezoid, triangle)


def path_duration(bases: np.ndarray, platform: np.ndarray, robot: Robot) -> float:
    """Duration [s] of a dense path from rest to rest, within the robot's limits (a fast estimate).

    The feasible profile of the backward/forward passes (:func:`_reachability`) with λ = 1, without
    the convex refinement of :func:`_time_law`: a few per cent above the optimum that
    :func:`~mcdpr_ompl.trajectory.time_parameterise` finds, in milliseconds.

    bases : (T, 4, 3); platform : (T, 3). Returns 0.0 for a path that does not move.
    The constraints of paths up to ``SMALL_BATCH`` samples are built by a compiled loop
    (:func:`~mcdpr_ompl._kernels.duration_constraints`, equal to rounding).
    """
    kernel = _kernels.duration_constraints()
    if (kernel is not None and np.ndim(bases) == 3 and np.shape(bases)[1:] == (4, 3)
            and np.shape(platform) == (np.shape(bases)[0], 3) and 2 <= np.shape(bases)[0] <= _kernels.SMALL_BATCH):
        b = np.ascontiguousarray(bases, dtype=np.float64)
        k = b.shape[0] - 1
        ds, a, bb = np.empty(k), np.empty((k, 20)), np.empty((k, 20))
        lim = np.array([robot.exit_height, robot.base_speed_max, robot.base_yaw_rate_max, robot.winch_speed_max,
                        robot.platform_speed_max, robot.base_accel_max, robot.platform_accel_max, STILL_S])
        n = kernel(b, np.ascontiguousarray(platform, dtype=np.float64), lim, ds, a, bb)
        if n == 0:
            return 0.0
        cap = np.ones(n + 1)
        cap[[0, -1]] = 0.0
        return _path_time(ds[:n], _reachability(a[:n], bb[:n], cap))
    return _path_duration_numpy(bases, platform, robot)


def _path_duration_numpy(bases: np.ndarray, platform: np.ndarray, robot: Robot) -> float:
    """:func:`path_duration` with numpy alone."""
    _, lengths = cable_vectors(bases, platform, robot)
    lin, dyaw, dl, dp = _interval_motion(bases, platform, lengths)
    keep = np.concatenate([[True], _full_speed_time(lin, dyaw, dl, dp, robot) > STILL_S])
    if keep.sum() < 2:
        return 0.0
    lin, dyaw, dl, dp = _interval_motion(bases[keep], platform[keep], lengths[keep])
    ds = _full_speed_time(lin, dyaw, dl, dp, robot)
    inv = 1.0 / ds
    ql, qp = lin * inv[:, None], dp * inv[:, None]
    rest = np.zeros(ds.size + 1, dtype=bool)
    rest[[0, -1]] = True
    a, b = _acceleration_constraints(ds, ql, qp, rest, robot)
    return _path_time(ds, _reachability(a, b, np.where(rest, 0.0, 1.0)))
