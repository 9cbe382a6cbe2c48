"""Motion maths and the plan format's motion limits: the bottom layer every stage imports.

The plan format (``docs/formats.md``) bounds what happens between two consecutive samples:
no base moves more than :data:`BASE_SPACING`, the platform no more than
:data:`PLATFORM_SPACING`, and every base moves along its heading line (within
:data:`HEADING_TOLERANCE_DEG`) or turns in place. They are defined here once. The planners keep
deliberate margins inside them, each a named constant derived from its limit, so that rounding
and re-sampling cannot push a planned path over the line the gate draws.

Angles are in radians unless a name ends in ``_DEG``; arrays have the batch axis first, bases
``(T, 4, 3)`` = x [m], y [m], yaw [rad].
"""

from __future__ import annotations

import numpy as np

from . import _kernels

__all__ = [
    "MOVE_TOL",
    "forward_steps",
    "signed_steps",
    "drive_reversals",
    "true_runs",
    "BASE_SPACING",
    "PLATFORM_SPACING",
    "HEADING_TOLERANCE_DEG",
    "IN_PLACE_TOL",
    "SPACING_MARGIN",
    "SMOOTH_BASE_STEP",
    "SMOOTH_PLATFORM_STEP",
    "ARC_HEADING_LIMIT_DEG",
    "SMOOTH_HEADING_LIMIT_DEG",
    "wrap_angle",
    "base_steps",
    "heading_errors",
    "path_lengths",
]

# ---------------------------------------------------------------------------------- format limits
#: Largest base displacement between consecutive samples [m].
BASE_SPACING = 0.05
#: Largest platform displacement between consecutive samples [m].
PLATFORM_SPACING = 0.02
#: Largest angle between a base's motion and the line of its mean heading [deg].
HEADING_TOLERANCE_DEG = 10.0
#: Translation below which a base counts as turning in place [m].
IN_PLACE_TOL = 1e-9

# ------------------------------------------------------------------- margins inside those limits
#: Share of a spacing limit that the smoothing stage and Algorithm 2 use by default.
SPACING_MARGIN = 0.8
#: Base translation per smoothed sample [m]: 0.04, inside :data:`BASE_SPACING`.
SMOOTH_BASE_STEP = round(BASE_SPACING * SPACING_MARGIN, 12)
#: Platform displacement per smoothed sample and Algorithm 2's default d_MP [m]: 0.016, inside
#: :data:`PLATFORM_SPACING`.
SMOOTH_PLATFORM_STEP = round(PLATFORM_SPACING * SPACING_MARGIN, 12)
#: A translating step at most this far off the line of its mean heading is kept as it is (an
#: arc) [deg]: 8, two degrees inside :data:`HEADING_TOLERANCE_DEG`.
ARC_HEADING_LIMIT_DEG = HEADING_TOLERANCE_DEG - 2.0
#: A smoothed step further than this off its heading line is repaired [deg]: 5, half the
#: tolerance.
SMOOTH_HEADING_LIMIT_DEG = HEADING_TOLERANCE_DEG / 2.0


# ------------------------------------------------------------------------------------------ maths
def wrap_angle(a):
    """Wrap angles to [-pi, pi) [rad]: array-like (any shape) -> same shape (a float for a float)."""
    if isinstance(a, float):
        return (a + np.pi) % (2.0 * np.pi) - np.pi
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def base_steps(bases: np.ndarray) -> np.ndarray:
    """Planar displacement of every base between consecutive samples: (T, 4, 3) -> (T-1, 4) [m]."""
    d = np.diff(bases[:, :, :2], axis=0)
    return np.hypot(d[..., 0], d[..., 1])


def heading_errors(bases: np.ndarray, *, moved_tol: float = IN_PLACE_TOL,
                   degrees: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Angle between each base's motion and the line of its mean heading, per consecutive pair.

    Parameters
    ----------
    bases : ndarray, shape (T, 4, 3)
    moved_tol : float [m]
        A base translating by no more than this between two samples turns in place (error 0).
    degrees : bool
        Errors in degrees (default) or radians.

    Returns
    -------
    error : ndarray, shape (T-1, 4)
        In [0, 90] degrees (or [0, pi/2] rad): forward or backward along the heading line both
        count as 0; 0 where the base does not translate.
    moved : ndarray of bool, shape (T-1, 4)
        The base translates between the samples.
    """
    d = np.diff(bases[:, :, :2], axis=0)
    dist = np.hypot(d[..., 0], d[..., 1])
    yaw = bases[:, :, 2]
    mean = yaw[:-1] + 0.5 * wrap_angle(yaw[1:] - yaw[:-1])
    motion = np.arctan2(d[..., 1], d[..., 0])
    diff = np.abs(wrap_angle(motion - mean))               # [0, pi]
    err = np.minimum(diff, np.pi - diff)                   # line, forward or backward
    moved = dist > moved_tol
    return np.where(moved, np.degrees(err) if degrees else err, 0.0), moved


def path_lengths(bases: np.ndarray, platform: np.ndarray) -> tuple[np.ndarray, float]:
    """Per-base planar path lengths (4,) [m] and the platform's 3-D path length [m] of a dense path.

    bases (T, 4, 3), platform (T, 3).
    """
    lb = base_steps(bases).sum(axis=0)
    lp = float(np.linalg.norm(np.diff(platform, axis=0), axis=1).sum())
    return lb, lp


#: A base moving less than this between two samples does not count for drive reversals [m].
MOVE_TOL = 1e-6


def forward_steps(bases: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each base's step between consecutive samples, on its mean heading line.

    Parameters
    ----------
    bases : (T, 4, 3) — x [m], y [m], yaw [rad].

    Returns
    -------
    forward : (T-1, 4) [m] — the translation projected on the step's mean heading (the start yaw
        plus half the wrapped yaw change): positive driving forward, negative in reverse.
    length : (T-1, 4) [m] — the translation's length (the square root of the sum of squares, as the
        compiled loops of :mod:`mcdpr_ompl._kernels` compute it).
    """
    d = np.diff(bases[:, :, :2], axis=0)                                  # (T-1, 4, 2)
    yaw = bases[:-1, :, 2] + 0.5 * wrap_angle(np.diff(bases[:, :, 2], axis=0))
    forward = d[..., 0] * np.cos(yaw) + d[..., 1] * np.sin(yaw)
    return forward, np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])


def signed_steps(bases: np.ndarray) -> np.ndarray:
    """Each base's travel between consecutive samples [m], (T, 4, 3) -> (T-1, 4): the step's length,
    negative where it drives in reverse (its forward displacement, :func:`forward_steps`, < 0)."""
    forward, length = forward_steps(bases)
    return np.where(forward < 0.0, -length, length)


def drive_reversals(bases: np.ndarray, tol: float = MOVE_TOL) -> np.ndarray:
    """Sign changes of each base's forward displacement over the steps in which it moves more than
    ``tol`` [m] (steps of zero forward displacement skipped): bases (T, N, 3) -> int (N,).

    A compiled loop counts them where numba is available
    (:func:`~mcdpr_ompl._kernels.drive_reversals`: the same step figures; its sines and cosines
    are the C library's, so a step whose forward displacement lies within rounding of zero could
    count otherwise), numpy otherwise (:func:`_drive_reversals_numpy`)."""
    kernel = _kernels.drive_reversals()
    if kernel is not None and np.ndim(bases) == 3 and np.shape(bases)[2] == 3 and np.isfinite(tol):
        return kernel(np.ascontiguousarray(bases, dtype=np.float64), float(tol),
                      np.zeros(np.shape(bases)[1], dtype=np.int64))
    return _drive_reversals_numpy(bases, tol)


def _drive_reversals_numpy(bases: np.ndarray, tol: float = MOVE_TOL) -> np.ndarray:
    """:func:`drive_reversals` with numpy alone."""
    fwd, length = forward_steps(bases)                                    # (T-1, N) each
    s = np.where(length > tol, np.sign(fwd), 0.0).T                       # (N, T-1), base-major
    base, step = np.nonzero(s)                                            # base by base, in step order
    sign = s[base, step]
    change = (base[1:] == base[:-1]) & (sign[1:] != sign[:-1])
    return np.bincount(base[1:][change], minlength=bases.shape[1]).astype(np.int64)


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in a 1-D bool array: ``[(a, b), ...]`` with ``mask[a:b]`` all True.

    For a mask over the steps of a path, run (a, b) covers steps a .. b-1, i.e. samples a .. b.
    """
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(mask, dtype=np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))
