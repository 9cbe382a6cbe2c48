"""Tests of the Robot model: defaults of statics.md, validation of every override, round trip."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from mcdpr_ompl.errors import InputError
from mcdpr_ompl.robot import GRAVITY, Robot

SCALARS = ["base_radius", "exit_height", "tension_min", "tension_max", "base_mass", "base_com_height",
           "platform_mass", "base_speed_max", "base_accel_max", "base_yaw_rate_max", "winch_speed_max",
           "platform_speed_max", "platform_accel_max"]
STRICTLY_POSITIVE = ["base_radius", "exit_height", "base_mass", "base_speed_max", "base_accel_max",
                     "base_yaw_rate_max", "winch_speed_max", "platform_speed_max", "platform_accel_max"]


def test_defaults_are_those_of_statics_md():
    r = Robot()
    assert r.base_radius == 0.25
    assert r.exit_height == 1.2
    assert (r.tension_min, r.tension_max) == (0.0, 15.0)
    assert r.base_mass == 8.0
    assert r.base_com_height == 0.30
    assert r.wheel_contacts == ((0.2, 0.0), (0.0, 0.2), (-0.2, 0.0), (0.0, -0.2))
    assert r.platform_mass == 1.0
    assert r.rws_half_width == (1.0, 1.0, 1.0)
    assert GRAVITY == 9.81
    assert r.base_weight == pytest.approx(8.0 * 9.81)
    assert r.platform_weight == pytest.approx(9.81)
    # Dynamixel MX-64AT, 63 rpm on a 0.2 m drum
    assert r.winch_speed_max == pytest.approx(63 / 60 * math.pi * 0.2)
    assert set(Robot.parameter_names()) == set(SCALARS) | {"wheel_contacts", "rws_half_width"}


def test_edges_by_hand():
    # default diamond: every edge is 0.2 / sqrt(2) from the centre, directions anticlockwise
    edges = Robot().edges
    s = 1 / math.sqrt(2)
    want = [(-s, s), (-s, -s), (s, -s), (s, s)]
    assert len(edges) == 4
    for (ex, ey, d), (wx, wy) in zip(edges, want):
        assert (ex, ey) == (pytest.approx(wx), pytest.approx(wy))
        assert d == pytest.approx(0.2 * s)
    # a 0.4 x 0.2 rectangle centred off the origin: distances 0.05, 0.3, 0.15, 0.1
    r = Robot(wheel_contacts=((-0.1, -0.05), (0.3, -0.05), (0.3, 0.15), (-0.1, 0.15)))
    assert [e[2] for e in r.edges] == [pytest.approx(v) for v in (0.05, 0.3, 0.15, 0.1)]
    assert [(e[0], e[1]) for e in r.edges] == [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)]


def test_valid_overrides_are_kept_as_floats():
    r = Robot(base_mass=12, tension_min=2, tension_max=30.5, rws_half_width=[0, 2, 3],
              wheel_contacts=[[0.3, 0], [-0.1, 0.2], [-0.1, -0.2]], platform_mass=0)
    assert r.base_mass == 12.0 and isinstance(r.base_mass, float)
    assert r.tension_min == 2.0 and r.tension_max == 30.5
    assert r.rws_half_width == (0.0, 2.0, 3.0)
    assert r.wheel_contacts == ((0.3, 0.0), (-0.1, 0.2), (-0.1, -0.2))
    assert r.platform_mass == 0.0 and r.platform_weight == 0.0


@pytest.mark.parametrize("name", SCALARS)
@pytest.mark.parametrize("value, rule", [(math.nan, "finite"), (math.inf, "finite"), (-math.inf, "finite"),
                                         ("1.0", "number"), (None, "number"), (True, "number")])
def test_scalar_overrides_rejected(name, value, rule):
    with pytest.raises(InputError, match=rf"robot\.{name}.*{rule}"):
        Robot(**{name: value})


@pytest.mark.parametrize("name", STRICTLY_POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_strictly_positive_parameters(name, value):
    with pytest.raises(InputError, match=rf"robot\.{name}: must be > 0"):
        Robot(**{name: value})


@pytest.mark.parametrize("name", ["platform_mass", "base_com_height", "tension_min"])
def test_non_negative_parameters(name):
    with pytest.raises(InputError, match=rf"robot\.{name}: must be >= 0"):
        Robot(**{name: -0.5})
    assert getattr(Robot(**{name: 0.0}), name) == 0.0


def test_negative_masses():
    with pytest.raises(InputError, match="robot.base_mass"):
        Robot(base_mass=-8.0)
    with pytest.raises(InputError, match="robot.platform_mass"):
        Robot(platform_mass=-1.0)


@pytest.mark.parametrize("tmin, tmax", [(20.0, 15.0), (15.0, 15.0), (5.0, 1.0)])
def test_tension_bounds_order(tmin, tmax):
    with pytest.raises(InputError, match=r"tension_min .* must be < robot\.tension_max"):
        Robot(tension_min=tmin, tension_max=tmax)


@pytest.mark.parametrize("value", [(1.0, 1.0), (1.0, 1.0, 1.0, 1.0), (1.0, -1.0, 1.0), (1.0, math.nan, 1.0),
                                   (1.0, math.inf, 1.0), ("a", 1.0, 1.0), 3.0, (True, 1.0, 1.0)])
def test_rws_half_width_rejected(value):
    with pytest.raises(InputError, match=r"robot\.rws_half_width"):
        Robot(rws_half_width=value)


STAR = tuple((0.3 * math.cos(k * math.pi / 5) if k % 2 == 0 else 0.12 * math.cos(k * math.pi / 5),
              0.3 * math.sin(k * math.pi / 5) if k % 2 == 0 else 0.12 * math.sin(k * math.pi / 5))
             for k in range(10))


@pytest.mark.parametrize("contacts, rule", [
    (((0.2, 0.0), (0.0, -0.2), (-0.2, 0.0), (0.0, 0.2)), "anticlockwise"),                 # clockwise
    (((0.3, 0.1), (0.5, 0.1), (0.5, 0.3), (0.3, 0.3)), "enclose the base centre"),        # centre outside
    (((0.2, 0.0), (0.0, 0.2), (-0.2, 0.2), (-0.2, 0.0)), "enclose the base centre"),      # centre on an edge
    (((0.2, 0.0), (0.0, 0.2)), "at least 3"),                                               # fewer than 3
    (STAR, "convex"),                                                                      # star-shaped, non-convex
    (((0.2, 0.0), (0.2, 0.0), (0.0, 0.2), (-0.2, 0.0)), "coincide"),
    (((0.2, 0.0), (0.0, 0.2, 1.0), (-0.2, 0.0)), r"\[x, y\] pairs"),
    (((0.2, 0.0), (0.0, "a"), (-0.2, 0.0)), r"\[x, y\] pairs"),
    (((0.2, 0.0), (0.0, math.nan), (-0.2, 0.0)), "finite"),
    (((0.2, 0.0), (0.0, math.inf), (-0.2, 0.0)), "finite"),
    (5.0, r"\[x, y\] pairs"),
])
def test_wheel_contacts_rejected(contacts, rule):
    with pytest.raises(InputError, match=rf"robot\.wheel_contacts.*{rule}"):
        Robot(wheel_contacts=contacts)


def test_star_is_really_star_shaped_and_non_convex():
    # guards the STAR case above: it fails the convexity rule, not the enclosing rule
    n = len(STAR)
    area2 = sum(STAR[i][0] * STAR[(i + 1) % n][1] - STAR[(i + 1) % n][0] * STAR[i][1] for i in range(n))
    assert area2 > 0
    for i in range(n):
        (ax, ay), (bx, by) = STAR[i], STAR[(i + 1) % n]
        assert (bx - ax) * (0 - ay) - (by - ay) * (0 - ax) > 0     # centre on the left of every edge


def test_to_dict_from_dict_round_trip():
    r = Robot(base_mass=9.5, tension_min=0.5, tension_max=20.0, rws_half_width=(0.5, 1.5, 2.0),
              wheel_contacts=((0.3, 0.0), (-0.1, 0.2), (-0.1, -0.2)), winch_speed_max=0.4)
    d = r.to_dict()
    assert set(d) == set(Robot.parameter_names()) | {"gravity"}
    assert d["gravity"] == 9.81
    assert d["wheel_contacts"] == [[0.3, 0.0], [-0.1, 0.2], [-0.1, -0.2]]
    back = Robot.from_dict(json.loads(json.dumps(d)))
    assert back == r
    assert back.edges == r.edges
    assert Robot.from_dict(Robot().to_dict()) == Robot()
    assert Robot.from_dict({}) == Robot()


def test_from_dict_rejects_unknown_and_bad_values():
    with pytest.raises(InputError, match="unknown parameter.*cable_count"):
        Robot.from_dict({"cable_count": 4})
    with pytest.raises(InputError, match="robot.base_mass"):
        Robot.from_dict({"base_mass": -2.0})


def test_frozen_and_hashable():
    r = Robot()
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.base_mass = 3.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.wheel_contacts = ((1.0, 0.0),)
    assert r.base_mass == 8.0
    assert hash(Robot()) == hash(r) and Robot() == r
    assert Robot(base_mass=9.0) != r
