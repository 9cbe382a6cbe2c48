"""Compiled kernels (numba) for small batches, where numpy's per-call overhead dominates.

The batched numpy path of :mod:`~mcdpr_ompl.statics` runs about 150 array operations per call
whatever the batch size: about 0.19 ms for 10 poses (measured, ``tools/bench_statics.py``), while the
planners' inner loops (Algorithm 2's candidates, the greedy grid, shortcut checks) ask for a few
poses at a time, tens of thousands of times per plan. :func:`mu_small` computes the same µ pose by
pose in compiled code (about 2 µs + 0.2 µs per pose). It is the plain-Python single-pose formula of
:func:`~mcdpr_ompl.statics.capacity_margin_one`, so it agrees with the numpy path to rounding.

The same holds for the collision rules of small batches (:func:`obstacle_hits`, the loop of
``geometry.CollisionChecker._dense_kernel``, and :func:`config_mask`, the floor, base-base and platform
rules of ``CollisionChecker.violations``) and the widest-path dynamic programme of the platform
coordination (:func:`widest_path`, a plain-Python double loop otherwise), and for the backward and
forward passes of the time law (:func:`reachability`, one numpy call per row otherwise) and the
two-point constraints of the fast duration estimate (:func:`duration_constraints`, about 60 array
operations per call otherwise), with the drive reversals (:func:`drive_reversals`, about 15 array
operations per call otherwise): together the cost of every shortcut the post-optimisation weighs.

numba is imported on the first call only (about 0.4 s, plus about 1 s per kernel to compile the first
time; the machine code is cached next to this file when the folder is writable). Where numba cannot be
imported or compile, or with the environment variable ``MCDPR_NUMBA=0`` (or :data:`ENABLED` set to
False), the getters return None and the numpy (or plain-Python) paths serve every call: the same
booleans and move tables, and µ equal to rounding (about 1e-14 N; enough, rarely, to break a tie
between two greedy candidates the other way).
"""

from __future__ import annotations

import math
import os
import threading

import numpy as np

__all__ = ["mu_small", "obstacle_hits", "config_mask", "widest_path", "reachability", "duration_constraints", "drive_reversals", "PAIRS", "SMALL_BATCH", "ENABLED"]

#: generator pairs (j, k) and the two other cables (l, m) of each pair (as in ``statics``)
PAIRS = np.array([(0, 1, 2, 3), (0, 2, 1, 3), (0, 3, 1, 2), (1, 2, 0, 3), (1, 3, 0, 2), (2, 3, 0, 1)],
                 dtype=np.int64)
#: batches of at most this many poses go to the compiled kernels, larger ones to the numpy paths;
#: both agree (tests/test_statics.py, tests/test_geometry.py). Measured (tools/bench_statics.py): the
#: kernel is faster at every size up to a few thousand poses, the numpy path as fast above.
SMALL_BATCH = 2048
#: False: every getter returns None (the numpy paths); from ``MCDPR_NUMBA=0`` in the environment.
ENABLED = os.environ.get("MCDPR_NUMBA", "1").strip() != "0"
_LOCK = threading.Lock()
_STATE: dict = {}


def _mu_loop(b, p, f, h, w, tmax, tmin, edges, rws, pairs, parallel_tol, beta_tol, out):
    """µ of each pose: b (N, 4, 3), p (N, 3), f (N, 3) [N] the force the cables apply -> out (N,).

    A pose whose six generator pairs are all (near) parallel gets NaN: the caller computes it
    with the numpy path (a degenerate case that formula handles)."""
    n = b.shape[0]
    u = np.empty((4, 3))
    half = np.empty(4)
    for i in range(n):
        px = p[i, 0]
        py = p[i, 1]
        dz = h - p[i, 2]
        worst = math.inf
        cx = 0.0
        cy = 0.0
        cz = 0.0
        for j in range(4):
            dx = b[i, j, 0] - px
            dy = b[i, j, 1] - py
            length = math.sqrt(dx * dx + dy * dy + dz * dz)
            if length > 0.0:
                ux = dx / length
                uy = dy / length
                uz = dz / length
            else:
                ux = 0.0
                uy = 0.0
                uz = 0.0
            c = math.cos(b[i, j, 2])
            s = math.sin(b[i, j, 2])
            ubx = c * ux + s * uy
            uby = c * uy - s * ux
            cap = tmax
            for o in range(edges.shape[0]):
                d = edges[o, 2]
                beta = h * (edges[o, 0] * uby - edges[o, 1] * ubx) - d * uz
                if beta > beta_tol:
                    v = w * d / beta
                    if v < cap:
                        cap = v
            span = cap - tmin
            if span < worst:
                worst = span
            hf = 0.5 * span if span > 0.0 else 0.0
            mid = tmin + hf
            cx += ux * mid
            cy += uy * mid
            cz += uz * mid
            u[j, 0] = ux
            u[j, 1] = uy
            u[j, 2] = uz
            half[j] = hf
        rx = f[i, 0] - cx
        ry = f[i, 1] - cy
        rz = f[i, 2] - cz
        mu = math.inf
        for q in range(6):
            j = pairs[q, 0]
            k = pairs[q, 1]
            l = pairs[q, 2]
            m = pairs[q, 3]
            nx = u[j, 1] * u[k, 2] - u[j, 2] * u[k, 1]
            ny = u[j, 2] * u[k, 0] - u[j, 0] * u[k, 2]
            nz = u[j, 0] * u[k, 1] - u[j, 1] * u[k, 0]
            norm = math.sqrt(nx * nx + ny * ny + nz * nz)
            if norm <= parallel_tol:
                continue
            nx /= norm
            ny /= norm
            nz /= norm
            v = (abs(nx * u[l, 0] + ny * u[l, 1] + nz * u[l, 2]) * half[l]
                 + abs(nx * u[m, 0] + ny * u[m, 1] + nz * u[m, 2]) * half[m]
                 - abs(nx) * rws[0] - abs(ny) * rws[1] - abs(nz) * rws[2]
                 - abs(nx * rx + ny * ry + nz * rz))
            if v < mu:
                mu = v
        if mu == math.inf:
            out[i] = math.nan
            continue
        if worst < 0.0 and worst < mu:
            mu = worst
        out[i] = mu
    return out


def mu_small():
    """The compiled :func:`_mu_loop`, compiled on first use; None without numba."""
    return _compiled(_mu_loop, "float64[:](float64[:, :, ::1], float64[:, ::1], float64[:, ::1], float64, float64, "
                     "float64, float64, float64[:, ::1], float64[::1], int64[:, ::1], float64, float64, float64[::1])")


def _obstacle_loop(x, y, p, cx, cy, infl2, chgt, crad2, h, want_base, base_hit, cable_hit):
    """Base-vs-obstacle and cable-vs-obstacle hits of every pose against every cylinder.

    x, y (N, 4) base centres [m]; p (N, 3) platform [m]; per obstacle m: centre (cx, cy), the base
    centre's squared exclusion radius ``infl2``, the cable test's height ``chgt`` and squared
    radius ``crad2``; h the cable exit height. Fills base_hit (N,) (when ``want_base``) and
    cable_hit (N, 4), in the operation order of ``geometry.CollisionChecker._dense_kernel``."""
    n = x.shape[0]
    n_obs = cx.shape[0]
    for i in range(n):
        px = p[i, 0]
        py = p[i, 1]
        dz = p[i, 2] - h
        for j in range(4):
            xj = x[i, j]
            yj = y[i, j]
            ddx = px - xj
            ddy = py - yj
            dd = ddx * ddx + ddy * ddy
            ninv = -1.0 / dd if dd > 0.0 else 0.0
            for m in range(n_obs):
                ax = xj - cx[m]
                ay = yj - cy[m]
                a2 = ax * ax
                a2 += ay * ay
                if want_base and a2 < infl2[m]:
                    base_hit[i] = True
                if cable_hit[i, j]:
                    continue
                if dz < 0.0:
                    inv = 1.0 / dz
                    lo = (chgt[m] - h) * inv
                    hi = (-h) * inv
                elif dz > 0.0:
                    inv = 1.0 / dz
                    lo = (-h) * inv
                    hi = (chgt[m] - h) * inv
                elif h <= chgt[m]:
                    lo = 0.0
                    hi = 1.0
                else:
                    lo = 1.0
                    hi = 0.0
                lo = max(lo, 0.0)
                hi = min(hi, 1.0)
                if lo > hi:
                    continue
                ad = ax * ddx
                ad += ay * ddy
                t = ad * ninv
                t = max(t, lo)
                t = min(t, hi)
                q = t * dd
                q += ad
                q += ad
                q *= t
                q += a2
                if q < crad2[m]:
                    cable_hit[i, j] = True
    return cable_hit


def _mask_loop(x, y, p, lim, cx, cy, rad2, hgt, codes, out):
    """The rules of ``geometry.CollisionChecker.violations`` that need no cable test, per pose.

    x, y (N, 4) base centres [m]; p (N, 3) platform [m]; lim = (floor inset x0, y0, x1, y1, squared
    base-base distance, floor bounds b0, b1, b2, b3, exit height); per obstacle centre (cx, cy),
    squared radius ``rad2`` and height ``hgt``; codes = the bits of BASE_FLOOR, BASE_BASE,
    PLATFORM_BOUNDS, PLATFORM_OBSTACLE. Fills out (N,) with their OR, in the comparisons of the
    numpy path (a NaN fails every rule there as here)."""
    n = x.shape[0]
    n_obs = cx.shape[0]
    x0, y0, x1, y1, pair2 = lim[0], lim[1], lim[2], lim[3], lim[4]
    b0, b1, b2, b3, h = lim[5], lim[6], lim[7], lim[8], lim[9]
    for i in range(n):
        m = 0
        for j in range(4):
            if not (x[i, j] >= x0 and x[i, j] <= x1 and y[i, j] >= y0 and y[i, j] <= y1):
                m |= codes[0]
                break
        for a in range(3):
            for c in range(a + 1, 4):
                dx = x[i, a] - x[i, c]
                dy = y[i, a] - y[i, c]
                if not (dx * dx + dy * dy >= pair2):
                    m |= codes[1]
        px = p[i, 0]
        py = p[i, 1]
        pz = p[i, 2]
        if px < b0 or px > b2 or py < b1 or py > b3 or pz <= 0.0 or pz >= h:
            m |= codes[2]
        for k in range(n_obs):
            dx = px - cx[k]
            dy = py - cy[k]
            if dx * dx + dy * dy < rad2[k] and pz >= 0.0 and pz <= hgt[k]:
                m |= codes[3]
                break
        out[i] = m
    return out


def config_mask():
    """The compiled :func:`_mask_loop`, compiled on first use; None without numba."""
    return _compiled(_mask_loop, "uint8[::1](float64[:, ::1], float64[:, ::1], float64[:, ::1], float64[::1], "
                     "float64[::1], float64[::1], float64[::1], float64[::1], int64[::1], uint8[::1])")


def obstacle_hits():
    """The compiled :func:`_obstacle_loop`, compiled on first use; None without numba."""
    return _compiled(_obstacle_loop, "boolean[:, ::1](float64[:, ::1], float64[:, ::1], float64[:, ::1], "
                     "float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], float64, boolean, "
                     "boolean[::1], boolean[:, ::1])")


def _widest_loop(val, move):
    """The bottleneck DP of ``platform_path._widest_path`` (same moves, same tie-breaking) on
    val (S, L); fills move (S, L) int8 and returns the widest value at (S-1, L-1)."""
    n_s, n_l = val.shape
    ninf = -math.inf
    prev = np.full(n_l, ninf)
    row = np.empty(n_l)
    for s in range(n_s):
        for l in range(n_l):
            row[l] = ninf
            move[s, l] = 0
        if s == 0:
            row[0] = val[0, 0]
        else:
            for l in range(n_l):
                best = prev[l]
                m = 2
                if l > 0 and prev[l - 1] > best:
                    best = prev[l - 1]
                    m = 1
                if l < n_l - 1 and prev[l + 1] > best:
                    best = prev[l + 1]
                    m = 3
                v = val[s, l]
                row[l] = v if v < best else best
                move[s, l] = m
        for l in range(1, n_l):                    # slide right while the bases wait
            v = val[s, l]
            c = row[l - 1] if row[l - 1] < v else v
            if c > row[l]:
                row[l] = c
                move[s, l] = 4
        for l in range(n_l - 2, -1, -1):           # slide left
            v = val[s, l]
            c = row[l + 1] if row[l + 1] < v else v
            if c > row[l]:
                row[l] = c
                move[s, l] = 5
        for l in range(n_l):
            prev[l] = row[l]
    return prev[n_l - 1]


def widest_path():
    """The compiled :func:`_widest_loop`, compiled on first use; None without numba."""
    return _compiled(_widest_loop, "float64(float64[:, ::1], int8[:, ::1])")


def _reach_loop(a, b, cap, x):
    """The greedy profile of ``timing._reachability`` (same lines, same order of operations) for
    a, b (K, M), cap (K + 1,); fills x (K + 1,)."""
    n_k, n_m = a.shape
    hi = np.empty(n_k + 1)
    n_up = np.empty(n_k, dtype=np.int64)          # each row's upper lines: index, slope, 1 / b
    up = np.empty((n_k, n_m), dtype=np.int64)
    su = np.empty((n_k, n_m))
    iu = np.empty((n_k, n_m))
    su_min = np.empty(n_k)                        # and the least of those slopes and of 1 / b
    iu_min = np.empty(n_k)
    for k in range(n_k):
        n = 0
        s_lo = np.inf
        i_lo = np.inf
        for u in range(n_m):
            bu = b[k, u]
            if bu > 0.0:
                up[k, n] = u
                su[k, n] = -a[k, u] / bu
                iu[k, n] = 1.0 / bu
                s_lo = min(s_lo, su[k, n])
                i_lo = min(i_lo, iu[k, n])
                n += 1
        n_up[k] = n
        su_min[k] = s_lo
        iu_min[k] = i_lo
    hi[n_k] = cap[n_k]
    for k in range(n_k - 1, -1, -1):
        h = cap[k]
        nxt = hi[k + 1]
        for m in range(n_m):
            am = a[k, m]
            bm = b[k, m]
            if am > 0.0 and bm >= 0.0:             # b = 0: x <= 1/a; upper line at y = 0: x <= 1/a
                v = 1.0 / am
                if v < h:
                    h = v
            if bm < 0.0:
                if am > 0.0:                       # the lower line under y = hi_{k+1}
                    v = (nxt * -bm + 1.0) * (1.0 / am)
                    if v < h:
                        h = v
                sl = am / -bm
                il = 1.0 / bm
                # no crossing of this lower line comes below h: each is (iu - il) / (sl - su) with
                # iu >= iu_min and 0 < sl - su <= sl - su_min, and rounding is monotone, so none is
                # below this bound as computed (the same h, fewer divisions)
                cb = sl - su_min[k]
                if n_up[k] > 0 and cb > 0.0 and (iu_min[k] - il) / cb >= h:
                    continue
                for q in range(n_up[k]):           # the lower line crossing an upper one
                    c = sl - su[k, q]
                    if c > 0.0:
                        v = (iu[k, q] - il) / c
                        if v < h:
                            h = v
        hi[k] = h
    x[0] = hi[0]
    for k in range(n_k):
        y = hi[k + 1]
        xk = x[k]
        for q in range(n_up[k]):
            v = (1.0 - a[k, up[k, q]] * xk) * iu[k, q]
            if v < y:
                y = v
        x[k + 1] = y if y > 0.0 else 0.0
    return x


def reachability():
    """The compiled :func:`_reach_loop`, compiled on first use; None without numba."""
    return _compiled(_reach_loop, "float64[::1](float64[:, ::1], float64[:, ::1], float64[::1], float64[::1])")


def _duration_loop(bases, plat, lim, ds, a, b):
    """The constraints of ``timing.path_duration`` (rest at both ends, tangent bounds with λ = 1).

    bases (T, 4, 3), plat (T, 3); lim = (exit height, base speed, yaw rate, winch speed, platform
    speed, base acceleration, platform acceleration, still time); fills ds (K,) and the first K rows
    of a, b (T - 1, 20) over the K intervals between the rows that move (a row whose full-speed time
    from the previous input row is at most the still time is dropped, as in ``path_duration``);
    returns K (0 when fewer than two rows are left)."""
    n_t = bases.shape[0]
    h = lim[0]
    two_pi = 2.0 * math.pi
    keep = np.empty(n_t, dtype=np.int64)
    keep[0] = 0
    n_keep = 1
    ql = np.empty((n_t, 4))
    qp = np.empty((n_t, 3))
    lin = np.empty(4)
    f_step = np.empty(n_t)                 # step 0's figures of each input interval, for step 1
    lin_step = np.empty((n_t, 4))
    p_step = np.empty((n_t, 3))
    for step in range(2):                  # 0: the rows that move; 1: the intervals between them
        n_pairs = n_t - 1 if step == 0 else n_keep - 1
        for k in range(n_pairs):
            i = k if step == 0 else keep[k]
            t = k + 1 if step == 0 else keep[k + 1]
            if step == 1 and t == i + 1:   # an input interval: as step 0 found it
                f = f_step[i]
                inv = 1.0 / f
                ds[k] = f
                for j in range(4):
                    ql[k, j] = lin_step[i, j] * inv
                for c in range(3):
                    qp[k, c] = p_step[i, c] * inv
                continue
            f = 0.0
            for j in range(4):
                dx = bases[t, j, 0] - bases[i, j, 0]
                dy = bases[t, j, 1] - bases[i, j, 1]
                dist = math.sqrt(dx * dx + dy * dy)
                dyaw = (bases[t, j, 2] - bases[i, j, 2] + math.pi) % two_pi - math.pi
                hd = bases[i, j, 2] + 0.5 * dyaw
                along = dx * math.cos(hd) + dy * math.sin(hd)
                lin[j] = -dist if along < 0.0 else dist
                f = max(f, dist / lim[1], abs(dyaw) / lim[2])
                ex = bases[t, j, 0] - plat[t, 0]
                ey = bases[t, j, 1] - plat[t, 1]
                ez = h - plat[t, 2]
                l1 = math.sqrt(ex * ex + ey * ey + ez * ez)
                ex = bases[i, j, 0] - plat[i, 0]
                ey = bases[i, j, 1] - plat[i, 1]
                ez = h - plat[i, 2]
                f = max(f, abs(l1 - math.sqrt(ex * ex + ey * ey + ez * ez)) / lim[3])
            px = plat[t, 0] - plat[i, 0]
            py = plat[t, 1] - plat[i, 1]
            pz = plat[t, 2] - plat[i, 2]
            f = max(f, math.sqrt(px * px + py * py + pz * pz) / lim[4])
            if step == 0:
                f_step[k] = f
                for j in range(4):
                    lin_step[k, j] = lin[j]
                p_step[k, 0] = px
                p_step[k, 1] = py
                p_step[k, 2] = pz
                if f > lim[7]:
                    keep[n_keep] = t
                    n_keep += 1
            else:
                ds[k] = f
                inv = 1.0 / f
                for j in range(4):
                    ql[k, j] = lin[j] * inv
                qp[k, 0] = px * inv
                qp[k, 1] = py * inv
                qp[k, 2] = pz * inv
        if n_keep < 2:
            return 0
    n_k = n_keep - 1
    jl = np.zeros((n_k + 1, 4))
    jp = np.zeros((n_k + 1, 3))
    for r in range(1, n_k):                # the tangent jumps at the inner rows
        for j in range(4):
            jl[r, j] = ql[r, j] - ql[r - 1, j]
        for c in range(3):
            jp[r, c] = qp[r, c] - qp[r - 1, c]
    qbar = np.empty(3)
    delta = np.empty(3)
    for k in range(n_k):
        m = 0
        for ch in range(5):                # the signed speed of each base, then the platform velocity
            dims = 1 if ch < 4 else 3
            g = 2.0 * (lim[5] if ch < 4 else lim[6]) * ds[k]
            for kind in range(2):          # 0: departure (the jump at row k + 1), 1: arrival (at row k)
                row = k + 1 if kind == 0 else k
                half = 0.5 if kind == 0 else -0.5
                for c in range(dims):
                    dc = jl[row, ch] if ch < 4 else jp[row, c]
                    delta[c] = dc
                    qbar[c] = (ql[k, ch] if ch < 4 else qp[k, c]) + half * dc
                q2 = 0.0
                d2 = 0.0
                qd = 0.0
                for c in range(dims):
                    q2 += qbar[c] * qbar[c]
                    d2 += delta[c] * delta[c]
                    qd += qbar[c] * delta[c]
                if dims == 1:              # sqrt(x * x) is |x| to the bit (unless x * x underflows: |x| < 1e-154)
                    Q = abs(qbar[0])
                    dn = abs(delta[0])
                else:
                    Q = math.sqrt(q2)
                    dn = math.sqrt(d2)
                along = qd / Q if Q > 0.0 else dn
                across = math.sqrt(max(dn * dn - along * along, 0.0))
                for sg in (1.0, -1.0):
                    cs = 0.5 * (sg * along + across)
                    w = 2.0 if cs > 0.0 else 1.0
                    a[k, m] = (-sg * Q + cs * w) / g
                    b[k, m] = (sg * Q + cs * w) / g
                    m += 1
    return n_k


def duration_constraints():
    """The compiled :func:`_duration_loop`, compiled on first use; None without numba."""
    return _compiled(_duration_loop, "int64(float64[:, :, ::1], float64[:, ::1], float64[::1], float64[::1], "
                     "float64[:, ::1], float64[:, ::1])")


def _reversal_loop(bases, tol, out):
    """The drive reversals of ``motion.drive_reversals`` (the same step figures, in the same order of
    operations) for bases (T, N, 3) and ``tol`` [m]; fills out (N,) with each base's sign changes."""
    n_t, n_b = bases.shape[0], bases.shape[1]
    two_pi = 2.0 * math.pi
    for j in range(n_b):
        prev = 0.0
        count = 0
        for t in range(n_t - 1):
            dx = bases[t + 1, j, 0] - bases[t, j, 0]
            dy = bases[t + 1, j, 1] - bases[t, j, 1]
            if not math.sqrt(dx * dx + dy * dy) > tol:
                continue
            yaw = bases[t, j, 2] + 0.5 * ((bases[t + 1, j, 2] - bases[t, j, 2] + math.pi) % two_pi - math.pi)
            fwd = dx * math.cos(yaw) + dy * math.sin(yaw)
            sign = 1.0 if fwd > 0.0 else (-1.0 if fwd < 0.0 else 0.0)
            if sign == 0.0:
                continue
            if prev != 0.0 and sign != prev:
                count += 1
            prev = sign
        out[j] = count
    return out


def drive_reversals():
    """The compiled :func:`_reversal_loop`, compiled on first use; None without numba."""
    return _compiled(_reversal_loop, "int64[::1](float64[:, :, ::1], float64, int64[::1])")


def _compiled(func, sig: str):
    """``func`` compiled for ``sig`` on the first call (then kept); None when disabled or without numba."""
    if not ENABLED:
        return None
    name = func.__name__
    if name not in _STATE:
        with _LOCK:
            if name not in _STATE:
                _STATE[name] = _compile_sig(func, sig)
    return _STATE[name]


def _compile_sig(func, sig: str):
    """``func`` compiled by numba for ``sig`` (cached on disk where it can be), or None."""
    try:
        import numba
    except Exception:                       # noqa: BLE001 - any import failure: numpy serves
        return None
    for cache in (True, False):
        try:
            return numba.njit(sig, cache=cache, nogil=True)(func)
        except Exception:                   # noqa: BLE001 - e.g. a read-only cache folder
            continue
    return None
