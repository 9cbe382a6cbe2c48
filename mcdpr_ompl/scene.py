"""Scene files: floor, robot, obstacles, way-points, start placement (``docs/formats.md``).

A scene is a TOML file read with the standard library's :mod:`tomllib`. :func:`load_scene` and
:func:`parse_scene` check every rule of the format and return a frozen :class:`Scene`; a scene
that breaks a rule raises :class:`~mcdpr_ompl.errors.SceneError` with one message of the form
``"<file>: <key>: <rule>"``, e.g. ``"scenes/a.toml: obstacles[2].radius: must be > 0, got -0.3"``.

Checked here (input validity only; whether a scene is *plannable* is the planners' business):

- exactly the documented keys at every level (unknown keys are rejected, required ones must be
  present); ``[planner]`` may hold only the tables ``greedy`` and ``ompl``, kept raw, and
  ``clearance`` (a number of metres >= 0);
- types (a TOML bool is not a number; integers are fine where floats are expected), lengths and
  finiteness of every number;
- floor bounds ``xmin < xmax``, ``ymin < ymax``; obstacle ``radius > 0``, ``height > 0``, unique
  names (an unnamed obstacle ``i`` is called ``obstacle-<i>``, 0-based);
- at least two way-points, each with (x, y) on the floor and ``0 < z < robot.exit_height``, and a
  ``task`` in ``{"pick", "place", "via"}`` when given;
- the ``[robot]`` table accepts exactly :meth:`Robot.parameter_names`, checked by :class:`Robot`;
- a ``[start]`` placement whose base footprints (disks of radius ``base_radius``) lie inside the
  floor, off every obstacle footprint and off each other.

Conventions: SI units (m, rad); points are rows; base poses are ``(x, y, yaw)``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError, SceneError
from .robot import Robot

__all__ = ["Obstacle", "Waypoint", "Scene", "load_scene", "parse_scene", "check_scene", "TASKS",
           "DEFAULT_OBSTACLE_HEIGHT"]

#: Allowed values of a way-point's ``task``.
TASKS = ("pick", "place", "via")
#: Height of an obstacle whose ``height`` is not given [m].
DEFAULT_OBSTACLE_HEIGHT = 2.0

_TOP_KEYS = ("name", "description", "floor", "robot", "obstacles", "waypoints", "start", "planner")
_FLOOR_KEYS = ("bounds",)
_OBSTACLE_KEYS = ("name", "center", "radius", "height")
_WAYPOINT_KEYS = ("position", "task", "payload")
_START_KEYS = ("bases",)
_PLANNER_KEYS = ("greedy", "ompl", "clearance")
#: Contact tolerance of the start-placement check [m]: touching (within rounding) is not a collision.
_TOUCH_TOL = 1e-9


@dataclass(frozen=True)
class Obstacle:
    """A vertical cylinder standing on the floor.

    Attributes
    ----------
    name : str
        Unique label within the scene.
    center : tuple of 2 float
        (x, y) of the axis [m].
    radius : float
        Cylinder radius [m], > 0.
    height : float
        Cylinder height [m], > 0. Cables and the platform must stay out of the volume, bases out
        of the footprint inflated by ``base_radius``.
    """

    name: str
    center: tuple[float, float]
    radius: float
    height: float = DEFAULT_OBSTACLE_HEIGHT


@dataclass(frozen=True)
class Waypoint:
    """A platform way-point.

    Attributes
    ----------
    position : tuple of 3 float
        Platform position (x, y, z) [m].
    task : {"pick", "place", "via"} or None
        Action at the way-point, None when not given.
    payload : float or None
        Mass [kg] picked up at a ``"pick"`` way-point: the platform carries it from there to the
        next ``"place"`` way-point (None: nothing picked up).
    """

    position: tuple[float, float, float]
    task: str | None = None
    payload: float | None = None


@dataclass(frozen=True)
class Scene:
    """A validated planning scene (see :func:`parse_scene` for the rules).

    Attributes
    ----------
    name : str
        Short id of the scene.
    description : str
        Free text ("" when absent).
    bounds : tuple of 4 float
        Floor rectangle (xmin, ymin, xmax, ymax) [m].
    robot : Robot
        The robot, MoPICK defaults overridden by the ``[robot]`` table.
    obstacles : tuple of Obstacle
    waypoints : tuple of Waypoint
        Two or more, visited in order.
    start : tuple of 4 (x, y, yaw) triples, or None
        Initial base placement [m, m, rad]; None lets the planner choose.
    planner : dict
        Raw ``{"greedy": {...}, "ompl": {...}}`` tables of ``[planner.*]`` ({} when absent), and
        ``"clearance"`` [m] when ``[planner]`` sets it.
        Not part of the hash.
    source : str
        File path, or ``"<string>"``.
    """

    name: str
    description: str
    bounds: tuple[float, float, float, float]
    robot: Robot
    obstacles: tuple[Obstacle, ...]
    waypoints: tuple[Waypoint, ...]
    start: tuple[tuple[float, float, float], ...] | None
    planner: dict = field(default_factory=dict, hash=False)
    source: str = "<string>"

    def segment_masses(self) -> tuple[float, ...]:
        """Platform mass [kg] during each segment (L - 1): ``robot.platform_mass`` plus the payload
        picked up at the last ``"pick"`` way-point with a ``payload`` before the segment, until a
        ``"place"`` way-point releases it (the segment leaving the place is empty)."""
        carried, out = 0.0, []
        for w in self.waypoints[:-1]:
            if w.task == "place":
                carried = 0.0
            if w.task == "pick" and w.payload is not None:
                carried = float(w.payload)
            out.append(self.robot.platform_mass + carried)
        return tuple(out)

    def segment_robots(self) -> tuple[Robot, ...]:
        """The robot of each segment: :attr:`robot` with the segment's platform mass."""
        from dataclasses import replace
        return tuple(self.robot if m == self.robot.platform_mass else replace(self.robot, platform_mass=m)
                     for m in self.segment_masses())

    @property
    def has_payload(self) -> bool:
        """True when some segment carries a payload of non-zero mass."""
        return any(m != self.robot.platform_mass for m in self.segment_masses())

    @property
    def waypoint_array(self) -> np.ndarray:
        """Way-point positions, read-only array of shape (L, 3) [m]."""
        return _readonly(np.array([w.position for w in self.waypoints], dtype=np.float64).reshape(-1, 3))

    @property
    def tasks(self) -> tuple[str | None, ...]:
        """Task of each way-point (None where not given), length L."""
        return tuple(w.task for w in self.waypoints)

    @property
    def obstacle_centers(self) -> np.ndarray:
        """Obstacle axis positions, read-only array of shape (M, 2) [m]; (0, 2) without obstacles."""
        return _readonly(np.array([o.center for o in self.obstacles], dtype=np.float64).reshape(-1, 2))

    @property
    def obstacle_radii(self) -> np.ndarray:
        """Obstacle radii, read-only array of shape (M,) [m]."""
        return _readonly(np.array([o.radius for o in self.obstacles], dtype=np.float64).reshape(-1))

    @property
    def obstacle_heights(self) -> np.ndarray:
        """Obstacle heights, read-only array of shape (M,) [m]."""
        return _readonly(np.array([o.height for o in self.obstacles], dtype=np.float64).reshape(-1))

    @property
    def start_array(self) -> np.ndarray | None:
        """Start placement as a read-only array of shape (4, 3) (x [m], y [m], yaw [rad]), or None."""
        if self.start is None:
            return None
        return _readonly(np.array(self.start, dtype=np.float64).reshape(4, 3))


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


# ---------------------------------------------------------------------------------- loading
def load_scene(path: str | PathLike[str]) -> Scene:
    """Read and validate a scene TOML file.

    Parameters
    ----------
    path : str or path-like
        The scene file (UTF-8 TOML).

    Returns
    -------
    Scene
        With ``source`` set to ``str(path)``.

    Raises
    ------
    SceneError
        If the file is missing or unreadable, not UTF-8, not TOML, or breaks a rule of the format;
        the message names the file, the key and the rule.
    """
    source = str(path)
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise SceneError(f"{source}: scene file not found") from None
    except IsADirectoryError:
        raise SceneError(f"{source}: is a directory, not a scene file") from None
    except OSError as exc:
        raise SceneError(f"{source}: cannot read scene file ({exc.strerror or exc})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise SceneError(f"{source}: not UTF-8 text (invalid byte at offset {exc.start})") from None
    return parse_scene(text, source)


def parse_scene(text: str, source: str = "<string>") -> Scene:
    """Parse and validate scene TOML text.

    Parameters
    ----------
    text : str
        TOML document in the scene format of ``formats.md``.
    source : str
        Name used in error messages and stored as ``Scene.source``.

    Returns
    -------
    Scene

    Raises
    ------
    SceneError
        On invalid TOML or any broken rule, with one message ``"<source>: <key>: <rule>"``.
    """
    if not isinstance(text, str):
        raise SceneError(f"{source}: expected the scene as text (str), got {type(text).__name__}")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{source}: not valid TOML: {exc}") from None
    return _Parser(source).scene(doc)


def check_scene(scene: Scene) -> Scene:
    """A :class:`Scene` built in code, checked with the rules :func:`parse_scene` applies to a file.

    Returns ``scene`` itself. Raises :class:`SceneError` naming the key and the rule (as for a file:
    ``"<source>: waypoints[0].position: ..."``), also for parts that are not :class:`Obstacle`,
    :class:`Waypoint` and :class:`~mcdpr_ompl.robot.Robot` objects. :func:`~mcdpr_ompl.pipeline.plan_scene`
    calls it on every scene it is given."""
    if not isinstance(scene, Scene):
        raise SceneError(f"expected a Scene, got {type(scene).__name__}")
    source = scene.source if isinstance(scene.source, str) else "<Scene>"

    def plain(v):
        if hasattr(v, "tolist"):                       # numpy arrays and scalars
            v = v.tolist()
        if isinstance(v, (tuple, list)):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v

    try:
        if not isinstance(scene.robot, Robot):
            raise TypeError(f"robot is a {type(scene.robot).__name__}, not a Robot")
        rd = scene.robot.to_dict()
        doc = {"name": scene.name, "description": scene.description, "floor": {"bounds": plain(scene.bounds)},
               "robot": {k: plain(rd[k]) for k in Robot.parameter_names()},
               "obstacles": [{"name": o.name, "center": plain(o.center), "radius": plain(o.radius),
                              "height": plain(o.height)} for o in scene.obstacles],
               "waypoints": [{"position": plain(w.position), **({} if w.task is None else {"task": w.task}),
                              **({} if w.payload is None else {"payload": plain(w.payload)})} for w in scene.waypoints],
               "planner": plain(dict(scene.planner or {}))}
        if scene.start is not None:
            doc["start"] = {"bases": plain(scene.start)}
    except (AttributeError, TypeError) as exc:
        raise SceneError(f"{source}: not a scene of Obstacle, Waypoint and Robot objects ({exc})") from None
    _Parser(source).scene(doc)
    return scene


# ---------------------------------------------------------------------------------- parser
def _type_name(v: Any) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, (int, float)):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "an array"
    return f"a {type(v).__name__}"


class _Parser:
    """Validation helpers that raise :class:`SceneError` prefixed with the source name."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, key: str, rule: str) -> SceneError:
        return SceneError(f"{self.source}: {key}: {rule}")

    # -- primitives
    def table(self, value: Any, key: str) -> dict:
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a table, got {_type_name(value)} ({value!r})")
        return value

    def keys(self, tbl: dict, key: str, allowed: tuple[str, ...], required: tuple[str, ...] = ()) -> None:
        prefix = f"{key}." if key else ""
        for k in tbl:
            if k not in allowed:
                raise self.fail(f"{prefix}{k}", f"unknown key; allowed keys here: {', '.join(allowed)}")
        for k in required:
            if k not in tbl:
                raise self.fail(f"{prefix}{k}", "required key is missing")

    def number(self, value: Any, key: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(key, f"expected a number, got {_type_name(value)} ({value!r})")
        v = float(value)
        if not math.isfinite(v):
            raise self.fail(key, f"must be finite, got {value!r}")
        return v

    def positive(self, value: Any, key: str) -> float:
        v = self.number(value, key)
        if v <= 0.0:
            raise self.fail(key, f"must be > 0, got {value!r}")
        return v

    def numbers(self, value: Any, key: str, n: int) -> tuple[float, ...]:
        if not isinstance(value, list):
            raise self.fail(key, f"expected an array of {n} numbers, got {_type_name(value)} ({value!r})")
        if len(value) != n:
            raise self.fail(key, f"expected an array of {n} numbers, got {len(value)} element(s)")
        return tuple(self.number(v, f"{key}[{i}]") for i, v in enumerate(value))

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str):
            raise self.fail(key, f"expected a string, got {_type_name(value)} ({value!r})")
        return value

    def array_of_tables(self, value: Any, key: str) -> list[dict]:
        if not isinstance(value, list):
            raise self.fail(key, f"expected an array of tables ([[{key}]]), got {_type_name(value)}")
        for i, item in enumerate(value):
            if not isinstance(item, dict):
                raise self.fail(f"{key}[{i}]", f"expected a table ([[{key}]]), got {_type_name(item)} ({item!r})")
        return value

    # -- sections
    def scene(self, doc: dict) -> Scene:
        self.keys(doc, "", _TOP_KEYS, required=("name", "floor", "waypoints"))
        name = self.string(doc["name"], "name")
        if not name.strip():
            raise self.fail("name", "must not be empty")
        description = self.string(doc.get("description", ""), "description")
        bounds = self.floor(doc["floor"])
        robot = self.robot(doc.get("robot", {}))
        obstacles = self.obstacles(doc.get("obstacles", []))
        waypoints = self.waypoints(doc["waypoints"], bounds, robot)
        start = self.start(doc["start"], bounds, robot, obstacles) if "start" in doc else None
        planner = self.planner(doc.get("planner", {}))
        return Scene(name=name, description=description, bounds=bounds, robot=robot, obstacles=obstacles,
                     waypoints=waypoints, start=start, planner=planner, source=self.source)

    def floor(self, value: Any) -> tuple[float, float, float, float]:
        tbl = self.table(value, "floor")
        self.keys(tbl, "floor", _FLOOR_KEYS, required=_FLOOR_KEYS)
        xmin, ymin, xmax, ymax = self.numbers(tbl["bounds"], "floor.bounds", 4)
        if not (xmin < xmax and ymin < ymax):
            raise self.fail("floor.bounds", f"must be [xmin, ymin, xmax, ymax] with xmin < xmax and ymin < ymax, "
                                            f"got {tbl['bounds']!r}")
        return (xmin, ymin, xmax, ymax)

    def robot(self, value: Any) -> Robot:
        tbl = self.table(value, "robot")
        names = Robot.parameter_names()
        self.keys(tbl, "robot", names)
        defaults = {f.name: f.default for f in fields(Robot) if f.init}
        kwargs: dict[str, Any] = {}
        for k, v in tbl.items():
            key = f"robot.{k}"
            default = defaults[k]
            if isinstance(default, tuple) and default and isinstance(default[0], tuple):
                # list of points, e.g. wheel_contacts
                width = len(default[0])
                if not isinstance(v, list):
                    raise self.fail(key, f"expected an array of [{', '.join('xyz'[:width])}] arrays, "
                                         f"got {_type_name(v)} ({v!r})")
                kwargs[k] = tuple(self.numbers(p, f"{key}[{i}]", width) for i, p in enumerate(v))
            elif isinstance(default, tuple):
                kwargs[k] = self.numbers(v, key, len(default))
            else:
                kwargs[k] = self.number(v, key)
        try:
            return Robot(**kwargs)
        except InputError as exc:
            msg = str(exc)
            if not msg.startswith("robot"):
                msg = f"robot: {msg}"
            raise SceneError(f"{self.source}: {msg}") from None

    def obstacles(self, value: Any) -> tuple[Obstacle, ...]:
        items = self.array_of_tables(value, "obstacles")
        out: list[Obstacle] = []
        seen: dict[str, int] = {}
        for i, tbl in enumerate(items):
            key = f"obstacles[{i}]"
            self.keys(tbl, key, _OBSTACLE_KEYS, required=("center", "radius"))
            name = self.string(tbl["name"], f"{key}.name") if "name" in tbl else f"obstacle-{i}"
            if not name.strip():
                raise self.fail(f"{key}.name", "must not be empty")
            if name in seen:
                raise self.fail(f"{key}.name", f"duplicate obstacle name {name!r} (also obstacles[{seen[name]}]); "
                                               "names must be unique (unnamed obstacle i is called 'obstacle-<i>')")
            seen[name] = i
            cx, cy = self.numbers(tbl["center"], f"{key}.center", 2)
            radius = self.positive(tbl["radius"], f"{key}.radius")
            height = self.positive(tbl.get("height", DEFAULT_OBSTACLE_HEIGHT), f"{key}.height")
            out.append(Obstacle(name=name, center=(cx, cy), radius=radius, height=height))
        return tuple(out)

    def waypoints(self, value: Any, bounds, robot: Robot) -> tuple[Waypoint, ...]:
        items = self.array_of_tables(value, "waypoints")
        if len(items) < 2:
            raise self.fail("waypoints", f"need at least two way-points, got {len(items)}")
        xmin, ymin, xmax, ymax = bounds
        zmax = robot.exit_height
        out: list[Waypoint] = []
        for i, tbl in enumerate(items):
            key = f"waypoints[{i}]"
            self.keys(tbl, key, _WAYPOINT_KEYS, required=("position",))
            x, y, z = self.numbers(tbl["position"], f"{key}.position", 3)
            if not (xmin <= x <= xmax and ymin <= y <= ymax):
                raise self.fail(f"{key}.position", f"(x, y) = ({x}, {y}) lies outside the floor bounds "
                                                   f"[{xmin}, {ymin}, {xmax}, {ymax}]")
            if not (0.0 < z < zmax):
                raise self.fail(f"{key}.position", f"z = {z} must satisfy 0 < z < robot.exit_height ({zmax})")
            task = None
            if "task" in tbl:
                task = self.string(tbl["task"], f"{key}.task")
                if task not in TASKS:
                    raise self.fail(f"{key}.task", f"unknown task {task!r}; allowed: {', '.join(TASKS)}")
            payload = None
            if "payload" in tbl:
                if task != "pick":
                    raise self.fail(f"{key}.payload", "only a way-point with task = \"pick\" picks up a payload")
                payload = self.number(tbl["payload"], f"{key}.payload")
                if payload < 0.0:
                    raise self.fail(f"{key}.payload", f"must be a mass in kg >= 0, got {payload}")
            out.append(Waypoint(position=(x, y, z), task=task, payload=payload))
        return tuple(out)

    def start(self, value: Any, bounds, robot: Robot, obstacles: tuple[Obstacle, ...]):
        tbl = self.table(value, "start")
        self.keys(tbl, "start", _START_KEYS, required=_START_KEYS)
        raw = tbl["bases"]
        if not isinstance(raw, list) or len(raw) != 4:
            got = f"{len(raw)} element(s)" if isinstance(raw, list) else f"{_type_name(raw)} ({raw!r})"
            raise self.fail("start.bases", f"expected 4 [x, y, yaw] arrays (one per base), got {got}")
        bases = tuple(self.numbers(b, f"start.bases[{j}]", 3) for j, b in enumerate(raw))
        problem = _start_collision(np.array(bases)[:, :2], robot.base_radius, bounds, obstacles)
        if problem is not None:
            j, rule = problem
            raise self.fail(f"start.bases[{j}]", rule)
        return bases

    def planner(self, value: Any) -> dict:
        tbl = self.table(value, "planner")
        self.keys(tbl, "planner", _PLANNER_KEYS)
        out = {}
        for k, v in tbl.items():
            if k == "clearance":
                c = self.number(v, "planner.clearance")
                if c < 0.0:
                    raise self.fail("planner.clearance", f"must be >= 0 [m], got {c}")
                out[k] = c
            else:
                out[k] = _plain_copy(self.table(v, f"planner.{k}"))
        return out


def _plain_copy(v: Any) -> Any:
    """Deep copy of TOML data (dicts and lists), so the Scene does not share the parser's objects."""
    if isinstance(v, dict):
        return {k: _plain_copy(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_plain_copy(x) for x in v]
    return v


# TODO(geometry): use CollisionChecker
def _start_collision(xy: np.ndarray, base_radius: float, bounds, obstacles: tuple[Obstacle, ...]):
    """First footprint collision of a start placement, or None.

    Parameters
    ----------
    xy : ndarray, shape (4, 2)
        Base centres [m].
    base_radius : float
        Footprint disk radius r [m].
    bounds : (xmin, ymin, xmax, ymax)
        Floor rectangle [m].
    obstacles : tuple of Obstacle

    Returns
    -------
    None, or (j, rule) for the first offending base j: its disk of radius r is not fully inside
    the floor, overlaps an obstacle footprint (centre distance < r + R), or lies closer than 2 r
    to another base. Touching (within ``_TOUCH_TOL``) is allowed.
    """
    r = base_radius
    xmin, ymin, xmax, ymax = bounds
    lo = np.array([xmin + r, ymin + r]) - _TOUCH_TOL
    hi = np.array([xmax - r, ymax - r]) + _TOUCH_TOL
    outside = np.any((xy < lo) | (xy > hi), axis=1)                                   # (4,)
    if obstacles:
        centers = np.array([o.center for o in obstacles], dtype=np.float64)           # (M, 2)
        radii = np.array([o.radius for o in obstacles], dtype=np.float64)             # (M,)
        dist = np.linalg.norm(xy[:, None, :] - centers[None, :, :], axis=-1)          # (4, M)
        hits = dist < radii[None, :] + r - _TOUCH_TOL
    else:
        hits = np.zeros((len(xy), 0), dtype=bool)
    pair = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)                   # (4, 4)
    np.fill_diagonal(pair, np.inf)
    close = pair < 2.0 * r - _TOUCH_TOL
    for j in range(len(xy)):
        if outside[j]:
            return j, (f"base footprint (disk of radius base_radius = {r} m at ({xy[j, 0]}, {xy[j, 1]})) "
                       f"is not fully inside the floor bounds [{xmin}, {ymin}, {xmax}, {ymax}]")
        if hits[j].any():
            m = int(np.argmax(hits[j]))
            o = obstacles[m]
            return j, (f"base footprint (radius {r} m at ({xy[j, 0]}, {xy[j, 1]})) overlaps obstacle {o.name!r} "
                       f"(centre {list(o.center)}, radius {o.radius} m): centre distance {dist[j, m]:.4g} m "
                       f"< {o.radius + r:.4g} m")
        if close[j].any():
            k = int(np.argmax(close[j]))
            return j, (f"base {j} at ({xy[j, 0]}, {xy[j, 1]}) and base {k} at ({xy[k, 0]}, {xy[k, 1]}) are "
                       f"{pair[j, k]:.4g} m apart, closer than 2 * base_radius = {2 * r} m")
    return None
