"""Scene files: validation of broken input, values and defaults of valid input, the scene library."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from mcdpr_ompl.errors import InputError, SceneError
from mcdpr_ompl.robot import Robot
from mcdpr_ompl.scene import Obstacle, Scene, Waypoint, load_scene, parse_scene
from mcdpr_ompl.statics import capacity_margin

ROOT = Path(__file__).resolve().parent.parent
BROKEN = ROOT / "tests" / "fixtures" / "broken"
INFEASIBLE = ROOT / "tests" / "fixtures" / "infeasible"
SCENES = ROOT / "scenes"

# fixture file stem -> the key the error message must name first (right after "<file>: ").
# A key may be refined by an index, e.g. "waypoints[0].position" matches "waypoints[0].position[2]: ...".
BROKEN_KEYS = {
    "missing_name": "name",
    "name_not_string": "name",
    "description_not_string": "description",
    "unknown_top_key": "colour",
    "missing_floor": "floor",
    "missing_bounds": "floor.bounds",
    "unknown_floor_key": "floor.size",
    "bounds_wrong_length": "floor.bounds",
    "bounds_reversed": "floor.bounds",
    "bounds_degenerate": "floor.bounds",
    "bounds_inf": "floor.bounds[2]",
    "bounds_bool": "floor.bounds[1]",
    "unknown_robot_key": "robot.wheel_radius",
    "robot_tension_max_string": "robot.tension_max",
    "robot_bool": "robot.exit_height",
    "robot_base_radius_zero": "robot.base_radius",
    "robot_tension_order": "robot.tension_min",
    "robot_wheel_contacts_clockwise": "robot.wheel_contacts",
    "robot_wheel_contact_length": "robot.wheel_contacts[1]",
    "robot_rws_length": "robot.rws_half_width",
    "obstacles_not_array": "obstacles",
    "unknown_obstacle_key": "obstacles[1].colour",
    "obstacle_missing_radius": "obstacles[0].radius",
    "obstacle_radius_negative": "obstacles[2].radius",
    "obstacle_radius_zero": "obstacles[0].radius",
    "obstacle_radius_bool": "obstacles[0].radius",
    "obstacle_height_zero": "obstacles[1].height",
    "obstacle_center_length": "obstacles[0].center",
    "obstacle_name_not_string": "obstacles[0].name",
    "duplicate_obstacle_names": "obstacles[1].name",
    "duplicate_default_name": "obstacles[1].name",
    "missing_waypoints": "waypoints",
    "one_waypoint": "waypoints",
    "waypoints_not_tables": "waypoints[0]",
    "waypoint_missing_position": "waypoints[1].position",
    "unknown_waypoint_key": "waypoints[0].speed",
    "waypoint_position_length": "waypoints[1].position",
    "waypoint_nan": "waypoints[0].position[2]",
    "waypoint_position_string": "waypoints[0].position[1]",
    "waypoint_outside_floor": "waypoints[1].position",
    "waypoint_z_zero": "waypoints[0].position",
    "waypoint_at_exit_height": "waypoints[2].position",
    "waypoint_above_custom_exit": "waypoints[1].position",
    "unknown_task": "waypoints[1].task",
    "task_not_string": "waypoints[0].task",
    "unknown_start_key": "start.platform",
    "start_missing_bases": "start.bases",
    "start_three_bases": "start.bases",
    "start_yaw_nan": "start.bases[3][2]",
    "start_outside_floor": "start.bases[0]",
    "start_in_obstacle": "start.bases[2]",
    "start_bases_too_close": "start.bases[1]",
    "unknown_planner_table": "planner.astar",
    "planner_not_table": "planner.ompl",
}
# fixture file stem -> a phrase the message must contain (file-level faults, no key)
BROKEN_FILES = {
    "not_toml": "not valid TOML",
    "not_utf8": "not UTF-8",
}


def test_every_broken_fixture_is_in_a_table():
    stems = {p.stem for p in BROKEN.glob("*.toml")}
    assert stems == set(BROKEN_KEYS) | set(BROKEN_FILES)
    assert len(stems) >= 22


@pytest.mark.parametrize("stem", sorted(BROKEN_KEYS))
def test_broken_scene_names_file_and_key(stem):
    path = BROKEN / f"{stem}.toml"
    with pytest.raises(SceneError) as info:
        load_scene(path)
    msg = str(info.value)
    prefix = f"{path}: "
    assert msg.startswith(prefix), msg
    rest = msg[len(prefix):]
    key = BROKEN_KEYS[stem]
    assert re.match(re.escape(key) + r"(?=[:\s\[(])", rest), f"expected key {key!r} first in {rest!r}"
    assert "\n" not in msg
    # a rule follows the key
    assert len(rest) > len(key) + 10


@pytest.mark.parametrize("stem", sorted(BROKEN_FILES))
def test_broken_file_names_file_and_fault(stem):
    path = BROKEN / f"{stem}.toml"
    with pytest.raises(SceneError) as info:
        load_scene(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: ")
    assert BROKEN_FILES[stem] in msg


def test_scene_error_is_an_input_error():
    with pytest.raises(InputError):
        load_scene(BROKEN / "obstacle_radius_negative.toml")


def test_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(SceneError, match=re.escape(f"{path}: ") + ".*not found"):
        load_scene(path)


def test_directory_is_not_a_scene(tmp_path):
    with pytest.raises(SceneError, match=re.escape(str(tmp_path))):
        load_scene(tmp_path)


def test_parse_scene_names_its_source():
    with pytest.raises(SceneError, match=r"^my-scene\.toml: name: "):
        parse_scene("name = 3\nwaypoints = []\n[floor]\nbounds = [0, 0, 1, 1]\n", source="my-scene.toml")
    with pytest.raises(SceneError, match=r"^<string>: "):
        parse_scene("name = = 3")


# ------------------------------------------------------------------------------ valid input
MINIMAL = """
name = "mini"
[floor]
bounds = [0, 0, 6, 5]
[[obstacles]]
center = [3, 2]
radius = 1
[[obstacles]]
name = "table"
center = [1.0, 4.0]
radius = 0.4
height = 0.75
[[waypoints]]
position = [1, 1, 1]
[[waypoints]]
position = [5.5, 4.5, 0.75]
task = "via"
"""


def test_minimal_scene_values_and_defaults():
    s = parse_scene(MINIMAL)
    assert s.name == "mini"
    assert s.description == ""
    assert s.bounds == (0.0, 0.0, 6.0, 5.0)
    assert all(type(v) is float for v in s.bounds)            # TOML integers become floats
    assert s.robot == Robot()
    assert s.obstacles == (Obstacle("obstacle-0", (3.0, 2.0), 1.0, 2.0), Obstacle("table", (1.0, 4.0), 0.4, 0.75))
    assert type(s.obstacles[0].radius) is float
    assert s.waypoints == (Waypoint((1.0, 1.0, 1.0), None), Waypoint((5.5, 4.5, 0.75), "via"))
    assert s.start is None and s.start_array is None
    assert s.planner == {}
    assert s.source == "<string>"
    np.testing.assert_array_equal(s.waypoint_array, [[1, 1, 1], [5.5, 4.5, 0.75]])
    np.testing.assert_array_equal(s.obstacle_centers, [[3, 2], [1, 4]])
    np.testing.assert_array_equal(s.obstacle_radii, [1.0, 0.4])
    np.testing.assert_array_equal(s.obstacle_heights, [2.0, 0.75])
    assert s.tasks == (None, "via")


def test_no_obstacles_gives_empty_arrays():
    s = parse_scene('name = "e"\n[floor]\nbounds = [0, 0, 2, 2]\n'
                    '[[waypoints]]\nposition = [1, 1, 0.5]\n[[waypoints]]\nposition = [1.5, 1, 0.5]\n')
    assert s.obstacles == ()
    assert s.obstacle_centers.shape == (0, 2)
    assert s.obstacle_radii.shape == (0,)
    assert s.obstacle_heights.shape == (0,)
    assert s.waypoint_array.shape == (2, 3)


def test_start_and_planner_tables_are_kept():
    text = MINIMAL + """
[start]
bases = [[0.25, 0.25, 0], [1.5, 0.5, 1.5], [0.5, 1.5, -3], [0.5, 2.5, 0.25]]
[planner.greedy]
step_size = 0.1
max_iterations = 40
[planner.ompl]
planner = "RRTstar"
time_limit = 2.5
[planner.ompl.extra]
range = [1, 2]
"""
    s = parse_scene(text, source="x.toml")
    assert s.start == ((0.25, 0.25, 0.0), (1.5, 0.5, 1.5), (0.5, 1.5, -3.0), (0.5, 2.5, 0.25))
    assert s.start_array.shape == (4, 3)
    assert s.planner == {"greedy": {"step_size": 0.1, "max_iterations": 40},
                         "ompl": {"planner": "RRTstar", "time_limit": 2.5, "extra": {"range": [1, 2]}}}
    assert s.source == "x.toml"


def test_robot_table_overrides_defaults():
    s = parse_scene(MINIMAL.replace("[floor]", "[robot]\ntension_max = 20\nwheel_contacts = "
                                               "[[0.3, 0], [0, 0.3], [-0.3, 0], [0, -0.3]]\n[floor]"))
    assert s.robot.tension_max == 20.0
    assert s.robot.wheel_contacts == ((0.3, 0.0), (0.0, 0.3), (-0.3, 0.0), (0.0, -0.3))
    assert s.robot.base_radius == 0.25          # untouched default


def test_robot_table_accepts_every_parameter_name():
    r = Robot()
    lines = []
    for name in Robot.parameter_names():
        v = getattr(r, name)
        if isinstance(v, tuple) and isinstance(v[0], tuple):
            lines.append(f"{name} = [{', '.join(f'[{a}, {b}]' for a, b in v)}]")
        elif isinstance(v, tuple):
            lines.append(f"{name} = [{', '.join(str(x) for x in v)}]")
        else:
            lines.append(f"{name} = {v!r}")
    s = parse_scene(MINIMAL.replace("[floor]", "[robot]\n" + "\n".join(lines) + "\n[floor]"))
    assert s.robot == r


def test_waypoint_z_limit_follows_robot_exit_height():
    # z = 1.3 is above the default exit height but below a custom one
    text = MINIMAL.replace("[5.5, 4.5, 0.75]", "[5.5, 4.5, 1.3]")
    with pytest.raises(SceneError, match=r"waypoints\[1\]\.position"):
        parse_scene(text)
    s = parse_scene(text.replace("[floor]", "[robot]\nexit_height = 1.5\n[floor]"))
    assert s.waypoints[1].position[2] == 1.3


def test_start_footprint_boundaries_touching_is_allowed():
    # table at (1, 4), r 0.4; big obstacle at (3, 2), r 1; base_radius 0.25
    ok = [[0.25, 0.25, 0], [4.25, 2.0, 0], [1.0, 3.35, 0], [0.75, 0.25, 0]]
    #      floor corner     touches obstacle-0 (d = 1.25)   touches table (d = 0.65)   0.5 m from base 0
    s = parse_scene(MINIMAL + f"[start]\nbases = {ok}\n")
    assert s.start[1] == (4.25, 2.0, 0.0)
    # move base j 1 mm into trouble; the message names the first offending base (base 0 for the pair 0-3)
    for j, moved, named in [(0, [0.249, 0.25, 0], 0), (1, [4.249, 2.0, 0], 1), (2, [1.0, 3.351, 0], 2),
                            (3, [0.749, 0.25, 0], 0)]:
        bad = [list(b) for b in ok]
        bad[j] = moved
        with pytest.raises(SceneError, match=re.escape(f"start.bases[{named}]: ")):
            parse_scene(MINIMAL + f"[start]\nbases = {bad}\n")


def test_duplicate_name_check_counts_default_names_from_zero():
    # obstacles[0] is named explicitly "obstacle-1"; obstacles[1] unnamed gets "obstacle-1" too
    text = ('name = "d"\n[floor]\nbounds = [0, 0, 6, 5]\n'
            '[[obstacles]]\nname = "obstacle-1"\ncenter = [3, 2]\nradius = 1\n'
            '[[obstacles]]\ncenter = [1, 4]\nradius = 0.4\n'
            '[[waypoints]]\nposition = [1, 1, 1]\n[[waypoints]]\nposition = [5.5, 4.5, 0.75]\n')
    with pytest.raises(SceneError, match=r"obstacles\[1\]\.name: duplicate"):
        parse_scene(text)


def test_utf8_bom_and_path_types(tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + MINIMAL.encode())
    assert load_scene(p).name == "mini"
    assert load_scene(str(p)).source == str(p)


def test_scene_objects_are_immutable():
    s = parse_scene(MINIMAL)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.name = "other"
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.obstacles[0].radius = 3.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.waypoints[0].task = "pick"
    assert isinstance(s.obstacles, tuple) and isinstance(s.waypoints, tuple)
    for arr in (s.waypoint_array, s.obstacle_centers, s.obstacle_radii, s.obstacle_heights):
        assert not arr.flags.writeable
        with pytest.raises(ValueError):
            arr[0] = 0.0
    assert isinstance(hash(s), int)


# ------------------------------------------------------------------------------ scene library
LIBRARY = sorted(SCENES.glob("*.toml"))


def test_library_has_the_required_scenes():
    assert {p.stem for p in LIBRARY} >= {"paper_fig4", "open_floor", "warehouse_posts", "narrow_gap", "custom_robot"}


def _in_volume(points, scene: Scene) -> np.ndarray:
    """(N, 3) points -> (N,) bool: inside some obstacle cylinder (brute force)."""
    c, r, h = scene.obstacle_centers, scene.obstacle_radii, scene.obstacle_heights
    if len(c) == 0:
        return np.zeros(len(points), dtype=bool)
    d = np.linalg.norm(points[:, None, :2] - c[None], axis=-1)
    return np.any((d < r) & (points[:, None, 2] < h), axis=1)


@pytest.mark.parametrize("path", LIBRARY, ids=lambda p: p.stem)
def test_library_scene_is_modest_and_described(path):
    s = load_scene(path)
    assert s.description.strip()
    xmin, ymin, xmax, ymax = s.bounds
    assert xmax - xmin <= 10.0 and ymax - ymin <= 10.0
    assert len(s.obstacles) <= 20
    assert 2 <= len(s.waypoints) <= 10
    # the platform way-points are outside every obstacle volume
    assert not _in_volume(s.waypoint_array, s).any()


def test_paper_fig4_start_is_feasible_for_the_first_waypoint():
    s = load_scene(SCENES / "paper_fig4.toml")
    assert s.start is not None
    assert 6 <= len(s.waypoints) <= 8
    assert s.waypoints[0].task == "pick" and "place" in s.tasks
    p = s.waypoint_array[0]
    assert capacity_margin(s.start_array, p, s.robot) > 0.0
    # cables sampled densely stay out of every obstacle volume (brute force)
    a = np.column_stack([s.start_array[:, :2], np.full(4, s.robot.exit_height)])    # (4, 3)
    t = np.linspace(0.0, 1.0, 401)[:, None, None]
    pts = (a[None] + t * (p - a)[None]).reshape(-1, 3)
    assert not _in_volume(pts, s).any()
    tables = [o for o in s.obstacles if o.height < 1.0]
    pillars = [o for o in s.obstacles if o.height >= s.robot.exit_height]
    assert len(tables) >= 2 and len(pillars) >= 2


def test_narrow_gap_leaves_one_passage_of_about_0_3_m():
    s = load_scene(SCENES / "narrow_gap.toml")
    r = s.robot.base_radius
    wall_x = float(np.mean(s.obstacle_centers[:, 0]))
    ys = np.arange(s.bounds[1] + r, s.bounds[3] - r + 1e-9, 0.001)
    pts = np.column_stack([np.full_like(ys, wall_x), ys])
    free = np.all(np.linalg.norm(pts[:, None] - s.obstacle_centers[None], axis=-1) >= s.obstacle_radii + r, axis=1)
    runs = np.flatnonzero(np.diff(np.concatenate([[0], free.astype(int), [0]])))
    assert len(runs) == 2                                     # exactly one free interval along the wall line
    width = (runs[1] - runs[0] - 1) * 0.001
    assert 0.25 <= width <= 0.35
    # cables and the platform pass over the wall; way-points on both sides
    assert s.obstacle_heights.max() < s.waypoint_array[:, 2].min()
    assert s.waypoint_array[0, 0] < wall_x - 1.0 and s.waypoint_array[-1, 0] > wall_x + 1.0


def test_warehouse_posts_are_taller_than_the_cable_exits():
    s = load_scene(SCENES / "warehouse_posts.toml")
    posts = [o for o in s.obstacles if o.name.startswith("post")]
    assert len(posts) >= 8
    assert all(o.height >= 2.5 > s.robot.exit_height and o.radius <= 0.1 for o in posts)


def test_custom_robot_departs_from_the_defaults():
    s = load_scene(SCENES / "custom_robot.toml")
    r = s.robot
    assert (r.exit_height, r.tension_max, r.platform_mass, r.base_radius) == (1.5, 30.0, 3.0, 0.3)
    assert r.wheel_contacts == ((0.22, 0.18), (-0.22, 0.18), (-0.22, -0.18), (0.22, -0.18))
    default = Robot()
    assert all(getattr(r, n) != getattr(default, n) for n in Robot.parameter_names())


# ------------------------------------------------------------------------------ infeasible fixtures
def test_waypoint_in_pillar_loads_and_is_inside_the_pillar():
    s = load_scene(INFEASIBLE / "waypoint_in_pillar.toml")
    inside = _in_volume(s.waypoint_array, s)
    assert inside.tolist() == [False, True]


def test_boxed_in_ring_is_closed_and_too_tight_for_two_bases():
    s = load_scene(INFEASIBLE / "boxed_in.toml")
    c, rad = s.obstacle_centers, s.obstacle_radii
    target = s.waypoint_array[1]
    # a closed ring: every pillar overlaps its neighbour (ordered by angle), and is taller than the exits
    ang = np.arctan2(c[:, 1] - target[1], c[:, 0] - target[0])
    order = np.argsort(ang)
    cc, rr = c[order], rad[order]
    gaps = np.linalg.norm(cc - np.roll(cc, -1, axis=0), axis=1) - (rr + np.roll(rr, -1))
    assert (gaps < 0).all()
    assert (s.obstacle_heights > s.robot.exit_height).all()
    # base centres allowed inside the ring (brute-force grid) span less than 2 * base_radius
    r = s.robot.base_radius
    g = np.arange(-0.6, 0.6001, 0.005)
    xy = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2) + target[:2]
    ring_r = np.linalg.norm(c - target[:2], axis=1).min()
    inside = np.linalg.norm(xy - target[:2], axis=1) < ring_r
    free = inside & np.all(np.linalg.norm(xy[:, None] - c[None], axis=-1) >= rad + r, axis=1)
    pts = xy[free]
    assert len(pts) > 0
    span = np.linalg.norm(pts[:, None] - pts[None], axis=-1).max()
    assert span < 2 * r
    assert math.isclose(float(np.linalg.norm(c.mean(axis=0) - target[:2])), 0.0, abs_tol=1e-3)


def test_a_scene_built_in_code_is_checked_with_the_files_rules():
    from dataclasses import replace
    from mcdpr_ompl import plan_scene
    from mcdpr_ompl.scene import check_scene
    scene = load_scene(SCENES / "open_floor.toml")
    assert check_scene(scene) is scene
    w0 = scene.waypoints[0]
    bad = {
        "obstacles[0].radius": replace(scene, obstacles=(Obstacle("t", (1.0, 1.0), -0.4, 0.7),)),
        "outside the floor": replace(scene, waypoints=(Waypoint((99.0, 0.5, 0.8)),) + scene.waypoints[1:]),
        "at least two": replace(scene, waypoints=(w0,)),
        "only a way-point with task": replace(scene, waypoints=(Waypoint(w0.position, "via", 1.0),) + scene.waypoints[1:]),
        "not a scene of": replace(scene, obstacles=((1.0, 2.0),)),
    }
    for rule, s in bad.items():
        with pytest.raises(SceneError, match=re.escape(rule)):
            check_scene(s)
        with pytest.raises(InputError, match=re.escape(rule)):   # plan_scene refuses it before planning
            plan_scene(s)
