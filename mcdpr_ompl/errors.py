"""Typed errors of mcdpr_ompl: one base class, one subclass per kind of failure.

The command line maps them onto exit codes: :class:`InputError` (and its subclasses) → 2,
:class:`PlanningFailed` → 1.
"""

from __future__ import annotations

import math

__all__ = ["McdprError", "InputError", "SceneError", "PlanFileError", "PlanningFailed",
           "is_number", "is_integer", "check_rules"]


class McdprError(Exception):
    """Base class of every error this package raises on purpose."""


class InputError(McdprError, ValueError):
    """Invalid input: a bad parameter, array shape or value (exit status 2)."""


class SceneError(InputError):
    """A scene file breaks a rule of the scene format; the message names file, key and rule."""


class PlanFileError(InputError):
    """A plan file cannot be read: not JSON, wrong format tag, missing or malformed keys."""


class PlanningFailed(McdprError):
    """No feasible plan was found (exit status 1).

    Attributes
    ----------
    segment : int or None
        Index i of the way-point pair (i, i+1) that failed.
    reason : str
        Human-readable reason, e.g. "µ stayed at -3.2 N after 40 iterations".
    partial : Plan or None
        When a segment failed after search: the run so far, ``stats.success`` False (the solved
        segments' samples and a ``stats.extra["failure"]`` record of where the failing one stopped),
        for ``mcdpr plan --plan-out`` and ``--rrd`` to save. Never a plan to execute.
    """

    def __init__(self, message: str, *, segment: int | None = None, reason: str = "", partial=None):
        super().__init__(message)
        self.segment = segment
        self.reason = reason or message
        self.partial = partial


# ------------------------------------------------------------------ option checks shared by the parameter tables
def is_number(v) -> bool:
    """A finite int or float, not a bool."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def is_integer(v) -> bool:
    """A Python int, not a bool."""
    return isinstance(v, int) and not isinstance(v, bool)


def check_rules(prefix: str, value, rules) -> None:
    """Raise :class:`InputError` ``"{prefix}.{name}: must be {what}, got {v!r}"`` for the first rule
    ``(name, ok, what)`` of ``rules`` whose value ``value(name)`` fails ``ok``."""
    for name, ok, what in rules:
        v = value(name)
        if not ok(v):
            raise InputError(f"{prefix}.{name}: must be {what}, got {v!r}")
