"""The MoPICK robot model: every parameter of ``docs/statics.md``, validated.

Conventions (used throughout the package): SI units (m, rad, N, kg, s); points are rows; batch
axes come first; a base pose is ``(x, y, yaw)`` with the base's x axis along its heading and the
cable exit point A_j on the base's vertical axis at ``exit_height``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from .errors import InputError

__all__ = ["Robot", "GRAVITY", "N_BASES"]

#: Gravitational acceleration [m/s²] (statics.md).
GRAVITY = 9.81
#: Number of mobile bases (= number of cables) of MoPICK.
N_BASES = 4

# Dynamixel MX-64AT no-load speed: 63 rpm at 12 V; winch drum diameter 0.2 m (paper, section 6):
# v = 63 / 60 rev/s * pi * 0.2 m = 0.66 m/s of cable.
_MX64_NO_LOAD_RPM = 63.0
_DRUM_DIAMETER = 0.2
DEFAULT_WINCH_SPEED = _MX64_NO_LOAD_RPM / 60.0 * math.pi * _DRUM_DIAMETER


def _pairs(value: Any, name: str) -> tuple[tuple[float, float], ...]:
    try:
        pts = tuple((float(p[0]), float(p[1])) for p in value)
        bad = any(len(p) != 2 for p in value)
    except (TypeError, ValueError, IndexError, KeyError):
        raise InputError(f"{name}: expected a list of [x, y] pairs, got {value!r}") from None
    if bad:
        raise InputError(f"{name}: expected a list of [x, y] pairs, got {value!r}")
    return pts


@dataclass(frozen=True, kw_only=True)
class Robot:
    """Parameters of a MoPICK-like MCDPR: four bases, one cable each, a point-mass platform.

    Every field is keyword-only, has the MoPICK default of ``statics.md`` and is validated on
    construction (:class:`~mcdpr_ompl.errors.InputError` with the field name and the rule).

    Geometry and statics
        base_radius [m] : footprint cylinder radius, also the obstacle inflation.
        exit_height [m] : height of the cable exit point A_j on the base axis.
        tension_min, tension_max [N] : cable tension bounds, ``0 <= min < max``.
        base_mass [kg], base_com_height [m] : mass of one base and its centre of gravity height
            (on the base axis; with a horizontal footprint the height does not enter the tipping
            moments, it is kept for completeness).
        wheel_contacts [m] : contact points C_oj in the base frame, anticlockwise, enclosing the
            base centre (front caster, left wheel, rear caster, right wheel by default).
        platform_mass [kg] : point-mass platform with its load.
        rws_half_width [N] : half-widths (dx, dy, dz) of the Required Wrench Set box centred on
            the weight compensation ``(0, 0, platform_mass * g)``.

    Motion limits (trajectory time parameterisation; defaults are assumptions)
        base_speed_max [m/s], base_accel_max [m/s²], base_yaw_rate_max [rad/s],
        winch_speed_max [m/s] (rate of change of cable length; default from the Dynamixel
        MX-64AT no-load speed 63 rpm on a 0.2 m drum: 0.66 m/s),
        platform_speed_max [m/s], platform_accel_max [m/s²].
    """

    base_radius: float = 0.25
    exit_height: float = 1.2
    tension_min: float = 0.0
    tension_max: float = 15.0
    base_mass: float = 8.0
    base_com_height: float = 0.30
    wheel_contacts: tuple[tuple[float, float], ...] = ((0.2, 0.0), (0.0, 0.2), (-0.2, 0.0), (0.0, -0.2))
    platform_mass: float = 1.0
    rws_half_width: tuple[float, float, float] = (1.0, 1.0, 1.0)
    base_speed_max: float = 0.5
    base_accel_max: float = 0.5
    base_yaw_rate_max: float = 1.0
    winch_speed_max: float = DEFAULT_WINCH_SPEED
    platform_speed_max: float = 0.5
    platform_accel_max: float = 1.0

    # derived, not part of the constructor
    _edge_data: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        scalars = [f.name for f in fields(self) if f.init and f.name not in ("wheel_contacts", "rws_half_width")]
        for name in scalars:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise InputError(f"robot.{name}: expected a number, got {v!r}")
            if not math.isfinite(v):
                raise InputError(f"robot.{name}: must be finite, got {v!r}")
            object.__setattr__(self, name, float(v))
        positive = ["base_radius", "exit_height", "base_mass", "base_speed_max", "base_accel_max",
                    "base_yaw_rate_max", "winch_speed_max", "platform_speed_max", "platform_accel_max"]
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise InputError(f"robot.{name}: must be > 0, got {getattr(self, name)!r}")
        for name in ("platform_mass", "base_com_height", "tension_min"):
            if getattr(self, name) < 0.0:
                raise InputError(f"robot.{name}: must be >= 0, got {getattr(self, name)!r}")
        if self.tension_min >= self.tension_max:
            raise InputError(f"robot.tension_min ({self.tension_min}) must be < robot.tension_max ({self.tension_max})")

        rws = self.rws_half_width
        try:
            rws_t = tuple(float(v) for v in rws)
        except (TypeError, ValueError):
            raise InputError(f"robot.rws_half_width: expected 3 numbers, got {rws!r}") from None
        if len(rws_t) != 3 or any(isinstance(v, bool) for v in rws):
            raise InputError(f"robot.rws_half_width: expected 3 numbers, got {rws!r}")
        if not all(math.isfinite(v) and v >= 0.0 for v in rws_t):
            raise InputError(f"robot.rws_half_width: every half-width must be finite and >= 0, got {rws!r}")
        object.__setattr__(self, "rws_half_width", rws_t)

        pts = _pairs(self.wheel_contacts, "robot.wheel_contacts")
        if len(pts) < 3:
            raise InputError(f"robot.wheel_contacts: need at least 3 contact points, got {len(pts)}")
        if not all(math.isfinite(c) for p in pts for c in p):
            raise InputError("robot.wheel_contacts: coordinates must be finite")
        object.__setattr__(self, "wheel_contacts", pts)
        object.__setattr__(self, "_edge_data", self._edges(pts))

    @staticmethod
    def _edges(pts):
        """Unit edge vectors e_o (base frame) and distances d_o > 0 from the base centre to each edge line."""
        n = len(pts)
        area2 = sum(pts[i][0] * pts[(i + 1) % n][1] - pts[(i + 1) % n][0] * pts[i][1] for i in range(n))
        if area2 <= 0.0:
            raise InputError("robot.wheel_contacts: contact points must be listed anticlockwise (positive area)")
        out = []
        for i in range(n):
            (ax, ay), (bx, by) = pts[i], pts[(i + 1) % n]
            ex, ey = bx - ax, by - ay
            norm = math.hypot(ex, ey)
            if norm < 1e-9:
                raise InputError(f"robot.wheel_contacts: contact points {i} and {(i + 1) % n} coincide")
            ex, ey = ex / norm, ey / norm
            # distance of the centre (origin) to the left of the directed edge
            d = ex * (0.0 - ay) - ey * (0.0 - ax)
            if d <= 1e-9:
                raise InputError(
                    "robot.wheel_contacts: the footprint must enclose the base centre (centre of gravity) "
                    f"strictly, anticlockwise; edge {i}->{(i + 1) % n} does not have it on its left")
            out.append((ex, ey, d))
        # convexity: every contact point on the left of (or on) every edge line
        for i, (ex, ey, _) in enumerate(out):
            ax, ay = pts[i]
            for px, py in pts:
                if ex * (py - ay) - ey * (px - ax) < -1e-9:
                    raise InputError("robot.wheel_contacts: the footprint polygon must be convex and anticlockwise")
        return tuple(out)

    # ------------------------------------------------------------------ derived quantities
    @property
    def base_weight(self) -> float:
        """Weight of one base m_b g [N]."""
        return self.base_mass * GRAVITY

    @property
    def platform_weight(self) -> float:
        """Weight of the platform m_p g [N]; the cables must supply +m_p g upwards."""
        return self.platform_mass * GRAVITY

    @property
    def edges(self) -> tuple[tuple[float, float, float], ...]:
        """Footprint edges in the base frame as (e_x, e_y, d): unit direction and centre distance [m]."""
        return self._edge_data

    def to_dict(self) -> dict[str, Any]:
        """Every parameter, resolved, as plain JSON-able values (the plan file's ``robot``)."""
        d = asdict(self)
        d.pop("_edge_data", None)
        d["wheel_contacts"] = [list(p) for p in self.wheel_contacts]
        d["rws_half_width"] = list(self.rws_half_width)
        d["gravity"] = GRAVITY
        return d

    @classmethod
    def parameter_names(cls) -> tuple[str, ...]:
        """Names accepted by the constructor (and by a scene's ``[robot]`` table)."""
        return tuple(f.name for f in fields(cls) if f.init)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Robot":
        """Build from a mapping such as a plan file's ``robot`` (the derived ``gravity`` is ignored)."""
        names = set(cls.parameter_names())
        unknown = sorted(set(d) - names - {"gravity"})
        if unknown:
            raise InputError(f"robot: unknown parameter(s) {', '.join(unknown)}")
        return cls(**{k: v for k, v in d.items() if k in names})
