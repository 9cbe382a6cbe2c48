"""One owner for options: PlanOptions.from_scene reads a scene's [planner.*] tables, overrides go on
top, every value is checked once, and `mcdpr check` and `mcdpr plan` accept and reject the same
tables."""

from __future__ import annotations

import math

import pytest

from mcdpr_ompl import GreedyParams, InputError, OmplOptions, PlanOptions, PlatformParams, parse_scene
from mcdpr_ompl.cli import main
from mcdpr_ompl.motion import BASE_SPACING, HEADING_TOLERANCE_DEG, PLATFORM_SPACING
from mcdpr_ompl.options import OMPL_PLANNERS, REFUSED_OMPL_PLANNERS

SCENE = """
name = "tables"
[floor]
bounds = [0.0, 0.0, 6.0, 5.0]
[[waypoints]]
position = [1.5, 1.5, 0.8]
[[waypoints]]
position = [4.5, 3.5, 0.75]
"""


def _scene(tables: str = ""):
    return parse_scene(SCENE + tables, "tables.toml")


def test_defaults_without_tables():
    o = PlanOptions.from_scene(_scene())
    assert o == PlanOptions()
    assert o.greedy == GreedyParams() and o.ompl == OmplOptions() and o.platform == PlatformParams()
    assert o.label == "greedy"


def test_tables_then_overrides():
    sc = _scene("[planner.greedy]\nbase_step = 0.3\nplatform_step = 0.01\n"
                "[planner.ompl]\nsub_length = 0.7\nplanner = \"RRT\"\n")
    o = PlanOptions.from_scene(sc)
    assert (o.greedy.base_step, o.platform.step, o.ompl.sub_length, o.ompl.planner) == (0.3, 0.01, 0.7, "RRT")
    assert o.greedy.sub_length == GreedyParams().sub_length            # untouched keys keep their defaults
    o = PlanOptions.from_scene(sc, planner="ompl", seed=4, ompl={"iterations": 50}, greedy={"max_iterations": 9})
    assert (o.ompl.sub_length, o.ompl.planner, o.ompl.iterations) == (0.7, "RRT", 50)   # merged over the table
    assert (o.greedy.base_step, o.greedy.max_iterations) == (0.3, 9)
    assert (o.planner, o.seed, o.label) == ("ompl", 4, "ompl:RRT")


def test_a_base_step_below_min_step_lowers_it_unless_both_are_given():
    o = PlanOptions.from_scene(_scene(), greedy={"base_step": 0.02})
    assert o.greedy.base_step == o.greedy.min_step == 0.02
    with pytest.raises(InputError, match="min_step"):
        PlanOptions.from_scene(_scene(), greedy={"base_step": 0.02, "min_step": 0.05})


@pytest.mark.parametrize("tables, match", [
    ("[planner.greedy]\nbase_stepp = 0.3\n", "unknown key.*base_stepp; known: .*base_step.*platform_step"),
    ("[planner.greedy]\nbase_step = -1.0\n", "base_step"),
    ("[planner.greedy]\nplatform_step = 0.05\n", "platform step"),
    ("[planner.ompl]\nsplits = -1\n", "planner.ompl.splits"),
    ("[planner.ompl]\nplanner = \"PRM\"\n", "not supported"),
    ("[planner.ompl]\nturning_radius = 0.01\n", "turning_radius"),
    ("[planner.ompl]\nwho = 1\n", "unknown key.*who; known: .*iterations"),
])
def test_bad_tables_are_rejected_alike_by_check_and_plan(tmp_path, capsys, tables, match):
    with pytest.raises(InputError, match=match):
        PlanOptions.from_scene(_scene(tables))
    f = tmp_path / "bad.toml"
    f.write_text(SCENE + tables)
    messages = []
    for argv in (["check", str(f), "--samples", "50"], ["plan", str(f), "--quiet"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert str(f) in err
        messages.append(err)
    assert messages[0] == messages[1]


@pytest.mark.parametrize("kw", [{"mu_min": math.nan}, {"mu_min": -1.0}, {"seed": -1}, {"seed": 2**31}, {"seed": True},
                                {"planner": "astar"}, {"ompl": {"iterations": 0}}, {"smoothing": {"enabled": 1}}])
def test_plan_options_are_checked_when_built(kw):
    with pytest.raises(InputError):
        PlanOptions(**kw)


def test_every_refused_planner_says_why():
    assert not set(REFUSED_OMPL_PLANNERS) & set(OMPL_PLANNERS)
    for name, why in REFUSED_OMPL_PLANNERS.items():
        with pytest.raises(InputError) as exc:
            OmplOptions(planner=name)
        assert why in str(exc.value)


def test_margins_sit_inside_the_format_limits():
    from mcdpr_ompl import motion
    assert 0 < motion.SMOOTH_BASE_STEP < BASE_SPACING and 0 < motion.SMOOTH_PLATFORM_STEP < PLATFORM_SPACING
    assert 0 < motion.SMOOTH_HEADING_LIMIT_DEG < motion.ARC_HEADING_LIMIT_DEG < HEADING_TOLERANCE_DEG
    assert PlatformParams().step == motion.SMOOTH_PLATFORM_STEP
