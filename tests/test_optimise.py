"""The shared post-optimisation (``mcdpr_ompl.optimise``): direct compound motions, turn merging,
and whole segments that get shorter without losing µ, clearance or any rule of the format."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mcdpr_ompl import CollisionChecker, PlanOptions, ValidityEvaluator, load_scene, parse_scene, plan_scene
from mcdpr_ompl.motion import drive_reversals, heading_errors, path_lengths
from mcdpr_ompl.optimise import absorb_turns, base_shortcut, base_shortcuts, direct_motion, merge_turns, optimise_segment, path_cost
from mcdpr_ompl.options import OptimiseOptions
from mcdpr_ompl.scenes import path as scene_path
from mcdpr_ompl.statics import capacity_margin
from mcdpr_ompl.timing import path_duration

from oracle import check_plan, oracle_hull_mu, oracle_lp_margin

HALF = 0.75
OFFSETS = np.array([[-HALF, -HALF], [HALF, -HALF], [HALF, HALF], [-HALF, HALF]])

OPEN = parse_scene("""
name = "open"
[floor]
bounds = [-5.0, -5.0, 5.0, 5.0]
[[obstacles]]
name = "post"
center = [0.0, 2.5]
radius = 0.3
height = 2.0
[[waypoints]]
position = [0.0, 0.0, 0.8]
[[waypoints]]
position = [1.0, 0.0, 0.8]
""")


def _square(center, yaw=0.0):
    b = np.zeros((4, 3))
    b[:, :2] = np.asarray(center)[None] + OFFSETS
    b[:, 2] = yaw
    return b


def _evaluator(scene=OPEN, mu_min=0.0):
    return ValidityEvaluator(CollisionChecker.from_scene(scene), mu_min)


def _shuffle_path():
    """A valid but wasteful segment: every base drives 0.6 m forward, 0.3 m back, then on; the
    platform zigzags across the straight line while it goes from (0, 0) to (1, 0)."""
    start = _square((0.0, 0.0))
    legs = [0.6, -0.3, 0.7]
    bases = [start]
    for leg in legs:
        n = int(math.ceil(abs(leg) / 0.01))
        for _ in range(n):
            b = bases[-1].copy()
            b[:, 0] += leg / n
            bases.append(b)
    bases = np.array(bases)
    T = bases.shape[0]
    s = np.linspace(0.0, 1.0, T)
    plat = np.column_stack([s, 0.08 * np.sin(s * 6 * np.pi), np.full(T, 0.8)])
    steps = np.linalg.norm(np.diff(plat, axis=0), axis=1)
    assert steps.max() <= 0.02
    return bases, plat


def test_direct_motion_is_differential_drive_within_the_spacing_and_hits_both_ends():
    rng = np.random.default_rng(5)
    for _ in range(20):
        a = _square(rng.uniform(-1, 1, 2), 0.0)
        a[:, 2] = rng.uniform(-math.pi, math.pi, 4)
        b = _square(rng.uniform(-1, 1, 2), 0.0)
        b[:, :2] += rng.uniform(-0.3, 0.3, (4, 2))
        b[:, 2] = rng.uniform(-math.pi, math.pi, 4)
        pa, pb = np.r_[rng.uniform(-1, 1, 2), 0.8], np.r_[rng.uniform(-1, 1, 2), 0.7]
        nb, npl = direct_motion(a, pa, b, pb)
        assert np.array_equal(nb[0], a) and np.array_equal(nb[-1], b)
        assert np.array_equal(npl[0], pa) and np.array_equal(npl[-1], pb)
        assert np.hypot(*np.moveaxis(np.diff(nb[:, :, :2], axis=0), -1, 0)).max() <= 0.04 + 1e-12
        assert np.linalg.norm(np.diff(npl, axis=0), axis=1).max() <= 0.016 + 1e-12
        err, moved = heading_errors(nb)
        assert moved.any() and err[moved].max() < 1e-6          # every translation along the heading
        dyaw = np.abs(np.angle(np.exp(1j * np.diff(nb[:, :, 2], axis=0))))
        assert dyaw.max() <= math.radians(10) + 1e-9
        # the platform moves only while the bases drive: never during a turn in place
        turning = ~moved.any(axis=1)
        assert np.allclose(np.diff(npl, axis=0)[turning], 0.0)
        # each base drives straight: its travel is the chord
        lb, _ = path_lengths(nb, npl)
        assert np.allclose(lb, np.hypot(*(b[:, :2] - a[:, :2]).T))


def test_merge_turns_replaces_a_turn_and_its_undoing_by_nothing():
    a = _square((0.0, 0.0))
    turn = np.repeat(a[None], 19, axis=0)
    turn[:, :, 2] = np.concatenate([np.linspace(0, math.pi / 2, 10), np.linspace(math.pi / 2, 0, 10)[1:]])[:, None]
    drive = np.repeat(a[None], 5, axis=0)
    drive[:, :, 0] += np.linspace(0.04, 0.2, 5)[:, None]
    bases = np.concatenate([a[None], turn, drive])
    plat = np.repeat(np.array([[0.0, 0.0, 0.8]]), bases.shape[0], axis=0)
    plat[-5:, 0] = np.linspace(0.01, 0.05, 5)
    out_b, out_p, origin = merge_turns(bases, plat, _evaluator())
    assert out_b.shape[0] == 1 + 5 + 1 - 1 or out_b.shape[0] < bases.shape[0]
    # no in-place turning is left: the yaw never changes
    assert np.allclose(out_b[:, :, 2], 0.0)
    assert np.array_equal(out_b[-1], bases[-1]) and np.array_equal(out_p[-1], plat[-1])
    assert np.array_equal(out_b, bases[origin]) or np.allclose(out_b[:, :, :2], bases[origin][:, :, :2])
    assert (np.diff(origin) > 0).all()


def _corner_path(turn_deg, legs=(10, 10), yaw0=0.0):
    """Every base drives ``legs[0]`` steps of 4 cm along ``yaw0``, stops, turns by each of ``turn_deg``
    (one angle or several) in place (two samples each, the platform holding), driving ``legs[k]``
    steps along the new heading after the k-th turn; the platform follows the bases' centre."""
    turns = np.atleast_1d(np.asarray(turn_deg, dtype=float))
    a = _square((0.0, 0.0), yaw0)
    out, heading = [a.copy()], yaw0
    for k in range(len(turns) + 1):
        base = out[-1].copy()
        for n in range(1, legs[k] + 1):
            b = base.copy()
            b[:, 0] += 0.04 * n * math.cos(heading)
            b[:, 1] += 0.04 * n * math.sin(heading)
            out.append(b)
        if k < len(turns):
            th = math.radians(turns[k])
            for f in (0.5, 1.0):
                b = out[-1].copy()
                b[:, 2] = np.angle(np.exp(1j * (heading + f * th)))
                out.append(b)
            heading += th
    bases = np.array(out)
    plat = np.zeros((bases.shape[0], 3))
    plat[:, :2] = bases[:, :, :2].mean(axis=1)
    plat[:, 2] = 0.8
    return bases, plat


def _heading_error_deg(bases):
    """Angle between each translating step and the line of its mean heading, by hand [deg]."""
    d = bases[1:, :, :2] - bases[:-1, :, :2]
    y0, y1 = bases[:-1, :, 2], bases[1:, :, 2]
    mean = y0 + 0.5 * np.arctan2(np.sin(y1 - y0), np.cos(y1 - y0))
    ang = np.arctan2(d[..., 1], d[..., 0]) - mean
    err = np.degrees(np.abs(np.arcsin(np.sin(ang))))            # a line: forward or backward alike
    return err[np.hypot(d[..., 0], d[..., 1]) > 1e-9]


def test_a_small_turn_between_two_drives_becomes_two_arcs_and_the_stop_goes():
    bases, plat = _corner_path(10.0)
    ev = _evaluator()
    out_b, out_p, origin = absorb_turns(bases, plat, ev)
    assert out_b.shape[0] == bases.shape[0] - 2                 # the two turn samples went
    assert np.array_equal(out_b[:, :, :2], bases[origin][:, :, :2]) and np.array_equal(out_p, plat[origin])
    assert np.array_equal(out_b[0], bases[0]) and np.array_equal(out_b[-1], bases[-1])
    # no step is an in-place turn of every base any more, and every drive stays near its heading line
    d = np.hypot(*np.moveaxis(np.diff(out_b[:, :, :2], axis=0), -1, 0))
    assert (d > 1e-9).any(axis=1).all()
    assert _heading_error_deg(out_b).max() <= 8.0 + 1e-9
    # the tension LP (not the closed-form µ) still balances every changed pose, and the cost falls
    assert oracle_lp_margin(out_b, out_p, ev.robot).min() > 0.0
    assert path_cost(out_b, out_p, ev.robot) < path_cost(bases, plat, ev.robot)


@pytest.mark.parametrize("turns, legs, yaw0", [
    (10.0, (10, 10), 0.0), (-12.0, (10, 10), 3.1),          # a turn through ±π
    (15.0, (2, 10), 0.0), (15.0, (10, 2), 0.0),               # uneven room: the corner step is what limits
    (15.0, (10, 0), 0.0), (15.0, (0, 10), 0.0),               # a run at the last / the first sample
    ([6.0, -9.0], (10, 3, 10), 0.5),                          # two runs close together
])
def test_every_absorbed_path_keeps_the_heading_rule_and_turns_each_base_once(turns, legs, yaw0):
    bases, plat = _corner_path(turns, legs, yaw0)
    ev = _evaluator()
    out_b, out_p, origin = absorb_turns(bases, plat, ev)
    assert (np.diff(origin) > 0).all() and origin[0] == 0
    assert np.array_equal(out_b[:, :, :2], bases[origin][:, :, :2]) and np.array_equal(out_p, plat[origin])
    assert np.array_equal(out_b[0], bases[0]) and np.array_equal(out_b[-1], bases[-1])
    # only samples of in-place turns go: every dropped sample repeats its predecessor's position
    gone = np.setdiff1d(np.arange(bases.shape[0]), origin)
    assert np.array_equal(bases[gone, :, :2], bases[gone - 1, :, :2]) and np.array_equal(plat[gone], plat[gone - 1])
    # the rule, computed by hand: every translating step within 8° of its heading line
    assert _heading_error_deg(out_b).size == 0 or _heading_error_deg(out_b).max() <= 8.0 + 1e-9
    # each base turns as before, once: its unwrapped yaw never goes back (one turn)
    total = math.radians(float(np.sum(turns)))
    for y in (np.unwrap(out_b[:, j, 2]) for j in range(4)):
        assert y[-1] - y[0] == pytest.approx(total, abs=1e-9)
        assert np.size(turns) > 1 or (np.sign(total) * np.diff(y) >= -1e-12).all()
    if legs in ((10, 10), (10, 3, 10)):                       # room on both sides: every turn goes
        assert out_b.shape[0] == bases.shape[0] - 2 * np.atleast_1d(turns).size


def test_relax_headings_maps_its_samples_through_both_merges():
    """A turn and its near-undoing (merged to one small turn), then a small turn (absorbed): the
    returned origin maps every sample of the result to the input sample it is."""
    from mcdpr_ompl.optimise import relax_headings
    bases, plat = _corner_path([40.0, -35.0, 5.0], (10, 0, 10, 10))
    ev = _evaluator()
    out_b, out_p, origin = relax_headings(bases, plat, ev, ev.robot)
    assert out_b.shape[0] < bases.shape[0] - 4
    assert np.array_equal(out_b[:, :, :2], bases[origin][:, :, :2]) and np.array_equal(out_p, plat[origin])
    d = np.hypot(*np.moveaxis(np.diff(out_b[:, :, :2], axis=0), -1, 0))
    assert (d > 1e-9).any(axis=1).all()                       # no stop of every base is left
    assert _heading_error_deg(out_b).max() <= 8.0 + 1e-9


def test_a_large_turn_or_a_floor_no_sample_can_meet_keeps_the_turn_in_place():
    bases, plat = _corner_path(30.0)
    out_b, _, origin = absorb_turns(bases, plat, _evaluator())
    assert np.array_equal(out_b, bases) and np.array_equal(origin, np.arange(bases.shape[0]))
    bases, plat = _corner_path(10.0)
    out_b, _, _ = absorb_turns(bases, plat, _evaluator(), floor=np.full(bases.shape[0], np.inf))
    assert np.array_equal(out_b, bases)


def _one_base_shuffles():
    """Base 0 drives 0.4 m east, 0.2 m back west (in reverse) while the platform moves 0.25 m north;
    the other bases stay parked."""
    a = _square((0.0, 0.0))
    xs = np.concatenate([np.linspace(0.0, 0.4, 11), np.linspace(0.4, 0.2, 6)[1:]])
    bases = np.repeat(a[None], xs.size, axis=0)
    bases[:, 0, 0] += xs
    plat = np.zeros((xs.size, 3))
    plat[:, 1] = np.linspace(0.0, 0.25, xs.size)
    plat[:, 2] = 0.8
    return bases, plat


def test_one_base_drops_its_back_and_forth_while_the_others_and_the_platform_keep_theirs():
    bases, plat = _one_base_shuffles()
    ev = _evaluator()
    assert ev.path_problem(bases, plat, capacity_margin(bases, plat, ev.robot)) is None
    assert drive_reversals(bases).sum() == 1
    out, kept = base_shortcuts(bases, plat, ev, ev.robot, np.random.default_rng(0), 200)
    assert kept >= 1
    assert np.array_equal(out[:, 1:], bases[:, 1:])              # the other bases as they were
    assert np.array_equal(out[0], bases[0]) and np.array_equal(out[-1], bases[-1])
    lb, _ = path_lengths(out, plat)
    assert lb[0] == pytest.approx(0.2, abs=1e-9) and drive_reversals(out).sum() == 0   # 0.2 m, straight east
    assert (np.diff(out[:, 0, 0]) >= -1e-12).all() and _heading_error_deg(out).max() <= 1e-6
    assert (np.hypot(*np.diff(out[:, 0, :2], axis=0).T) <= 0.04 + 1e-12).all()
    assert oracle_lp_margin(out, plat, ev.robot).min() > 0.0      # by the tension LP, not the closed form
    assert path_cost(out, plat, ev.robot) < path_cost(bases, plat, ev.robot)
    # samples marked fixed (a dubins segment's) and a floor no sample meets keep the path as it is
    same, n = base_shortcuts(bases, plat, ev, ev.robot, np.random.default_rng(0), 200,
                             fixed=np.ones(bases.shape[0], dtype=bool))
    assert n == 0 and np.array_equal(same, bases)
    same, n = base_shortcuts(bases, plat, ev, ev.robot, np.random.default_rng(0), 200,
                             floor=np.full(bases.shape[0], np.inf))
    assert n == 0 and np.array_equal(same, bases)


def test_base_shortcuts_with_one_evaluator_per_segment_change_each_segment_by_its_own():
    """Two segments whose base 0 drives back and forth; with one evaluator per segment (as with a
    payload: each segment's own platform mass) a segment whose evaluator accepts nothing keeps its
    samples, the other is straightened."""
    b0, p0 = _one_base_shuffles()
    b1, p1 = b0[1:].copy(), p0[1:].copy()
    b1[:, 0, 0] += b0[-1, 0, 0] - b0[0, 0, 0]                    # on from where the first one ended
    p1[:, 1] += p0[-1, 1]
    bases, plat = np.concatenate([b0, b1]), np.concatenate([p0, p1])
    seg = np.repeat([0, 1], [b0.shape[0], b1.shape[0]])
    ev, nothing = _evaluator(), _evaluator(mu_min=1e6)
    assert drive_reversals(bases).sum() == 3
    for evs, changed in (([ev, nothing], 0), ([nothing, ev], 1)):
        out, kept = base_shortcuts(bases, plat, evs, ev.robot, np.random.default_rng(0), 3000, segment=seg)
        other = seg != changed
        assert kept >= 1 and np.array_equal(out[other], bases[other])
        mine = out[seg == changed]
        assert drive_reversals(mine).sum() == 0 and (np.diff(mine[:, 0, 0]) >= -1e-12).all()
        assert np.array_equal(out[:, 1:], bases[:, 1:])
        assert oracle_lp_margin(out, plat, ev.robot).min() > 0.0


def test_a_base_shortcut_needs_samples_for_its_turns_and_its_drive():
    bases = np.repeat(_square((0.0, 0.0))[None], 10, axis=0)
    bases[4:, 1, 2] = math.radians(45.0)                          # base 1 ends turned by 45°
    assert base_shortcut(bases, 1, 0, 4) is None                  # 45° in four steps of 10° at most
    turn = base_shortcut(bases, 1, 0, 5)
    assert np.allclose(np.diff(turn[:, 2]), math.radians(9.0)) and np.array_equal(turn[:, :2], bases[:6, 1, :2])
    bases[7:, 2, 0] += 0.3                                        # base 2 ends 0.3 m further east
    assert base_shortcut(bases, 2, 0, 7) is None                  # 0.3 m needs 8 steps of 4 cm at most
    drive = base_shortcut(bases, 2, 0, 8)
    assert np.allclose(np.diff(drive[:, 0]), 0.3 / 8) and np.allclose(drive[:, 1:], bases[:9, 2, 1:])


def test_a_shuffling_segment_gets_shorter_and_keeps_its_margin_by_an_lp_oracle():
    bases, plat = _shuffle_path()
    ev = _evaluator()
    mu = capacity_margin(bases, plat, ev.robot)
    assert ev.path_problem(bases, plat, mu) is None
    out = optimise_segment(bases, plat, mu, ev, np.random.default_rng(0), OptimiseOptions())
    assert out.details["used"]
    assert np.array_equal(out.bases[0], bases[0]) and np.array_equal(out.bases[-1], bases[-1])
    assert np.array_equal(out.platform[0], plat[0]) and np.array_equal(out.platform[-1], plat[-1])
    assert ev.path_problem(out.bases, out.platform, out.mu) is None
    assert drive_reversals(bases).sum() == 8 and drive_reversals(out.bases).sum() == 0
    lb0, lp0 = path_lengths(bases, plat)
    lb1, lp1 = path_lengths(out.bases, out.platform)
    assert np.allclose(lb1, 1.0) and lb0.sum() > 6.0 and lp1 < lp0       # straight, 1 m each
    assert path_duration(out.bases, out.platform, ev.robot) < path_duration(bases, plat, ev.robot)
    # the floor: µ never below the input's minimum, checked by the LP margin (not the closed form)
    pick = np.linspace(0, out.bases.shape[0] - 1, 25).astype(int)
    lp = oracle_lp_margin(out.bases[pick], out.platform[pick], ev.robot)
    lp_in = oracle_lp_margin(bases, plat, ev.robot)
    assert lp.min() >= lp_in.min() - 1e-6


def test_a_user_floor_just_below_the_segment_minimum_is_kept():
    """With ``mu_min`` just under the raw segment's smallest µ, every new sample keeps µ above it."""
    bases, plat = _shuffle_path()
    ev = _evaluator()
    mu = capacity_margin(bases, plat, ev.robot)
    # a user floor just below the raw minimum: only shortcuts that keep µ above it may be taken
    strict = _evaluator(mu_min=float(mu.min()) - 1e-6)
    out = optimise_segment(bases, plat, mu, strict, np.random.default_rng(0), OptimiseOptions())
    assert capacity_margin(out.bases, out.platform, ev.robot).min() > float(mu.min()) - 1e-6


def test_disabled_returns_the_input_untouched():
    bases, plat = _shuffle_path()
    ev = _evaluator()
    mu = capacity_margin(bases, plat, ev.robot)
    out = optimise_segment(bases, plat, mu, ev, np.random.default_rng(0), OptimiseOptions(enabled=False))
    assert out.bases is bases and out.platform is plat and not out.details["used"]


def test_path_cost_counts_reversals_on_top_of_the_duration():
    bases, plat = _shuffle_path()
    ev = _evaluator()
    assert path_cost(bases, plat, ev.robot) == pytest.approx(path_duration(bases, plat, ev.robot) + 8.0)


def test_optimise_options_are_checked():
    from mcdpr_ompl import InputError
    for bad in ({"min_gap": 1}, {"random_tries": -1}, {"enabled": "yes"}, {"smooth": 1}, {"plan_floor": 0},
                {"base_tries": -0.5}, {"base_tries": True}, {"base_tries": float("nan")}, {"base_tries": "2"},
                {"platform_tries": -1}, {"platform_tries": False}, {"coordinated_tries": float("inf")},
                {"coordinated_tries": "1"}, {"rounds": -1}, {"rounds": 1.5}, {"rounds": True}):
        with pytest.raises(InputError):
            OptimiseOptions(**bad)


@pytest.fixture(scope="module")
def open_floor_pair():
    scene = load_scene(scene_path("open_floor"))
    raw = plan_scene(scene, PlanOptions.from_scene(scene, seed=0, timings=False, optimise={"enabled": False}))
    opt = plan_scene(scene, PlanOptions.from_scene(scene, seed=0, timings=False))
    # rounds=0: no partial shortcuts over the assembled plan (a base's may cross a way-point sample), so that
    # each segment of ``own`` is the per-segment optimisation of the raw one
    own = plan_scene(scene, PlanOptions.from_scene(scene, seed=0, timings=False,
                                                   optimise={"plan_floor": False, "rounds": 0}))
    return scene, raw, opt, own


def test_optimised_plan_passes_the_independent_checker(open_floor_pair):
    scene, raw, opt, own = open_floor_pair
    assert check_plan(opt, scene) == []
    assert check_plan(own, scene) == []


def test_each_segment_keeps_its_floor_and_gets_no_worse(open_floor_pair):
    """The planners' raw segments are the same with and without the post-optimisation (it runs
    after each segment with its own generator); with ``plan_floor`` off, each optimised segment
    keeps µ above the raw one's minimum and is no longer in duration."""
    scene, raw, _, opt = open_floor_pair
    robot = scene.robot
    assert len(raw.segments) == len(opt.segments)
    for r, o in zip(raw.segments, opt.segments):
        rs = slice(max(r.sample_start - 1, 0), r.sample_stop)
        os_ = slice(max(o.sample_start - 1, 0), o.sample_stop)
        rb, rp = raw.samples.bases[rs], raw.samples.platform[rs]
        ob, op = opt.samples.bases[os_], opt.samples.platform[os_]
        assert np.allclose(ob[-1, :, :2], rb[-1, :, :2]) and np.array_equal(op[-1], rp[-1])
        assert capacity_margin(ob, op, robot).min() >= capacity_margin(rb, rp, robot).min() - 1e-6
        assert path_duration(ob, op, robot) <= path_duration(rb, rp, robot) + 1e-6
    assert drive_reversals(opt.samples.bases).sum() <= drive_reversals(raw.samples.bases).sum()


def _segment(plan, rec):
    s = slice(max(rec.sample_start - 1, 0), rec.sample_stop)
    return plan.samples.bases[s], plan.samples.platform[s]


def test_the_plan_floor_keeps_the_plans_margin_and_trades_the_rest_for_time():
    """The second pass lowers a segment's floor to the plan's smallest µ, never below it: the plan
    keeps its µ min (by the hull of the wrench set, not the closed form), at least one segment gives margin it
    had to spare for a quicker path, and the plan is quicker in all. (Which seed of open_floor has a segment
    with margin to spare depends on the machine: the same code and packages gave seed 0 one on an earlier
    machine and not on a later one, whose CPU has other SIMD extensions; one of the first three seeds must.)"""
    scene = load_scene(scene_path("open_floor"))
    robot = scene.robot
    # the partial shortcuts over the assembled plan may raise µ min (never lower it): off here, so that
    # the two plans differ by the second pass alone
    off = {"base_tries": 0, "platform_tries": 0, "coordinated_tries": 0}
    for seed in range(3):
        opt = plan_scene(scene, PlanOptions.from_scene(scene, seed=seed, timings=False, optimise=off))
        lowered = [r for r in opt.segments if r.details["optimise"].get("plan_floor", {}).get("used")]
        if lowered:
            break
    assert lowered
    own = plan_scene(scene, PlanOptions.from_scene(scene, seed=seed, timings=False,
                                                   optimise={"plan_floor": False, **off}))
    assert opt.stats.mu_min == pytest.approx(own.stats.mu_min, abs=1e-6)
    for r in lowered:
        o = own.segments[r.index]
        ob, op = _segment(opt, r)
        nb, npl = _segment(own, o)
        assert np.allclose(ob[-1, :, :2], nb[-1, :, :2]) and np.array_equal(op[-1], npl[-1])
        mu_new = capacity_margin(ob, op, robot)
        assert mu_new.min() < capacity_margin(nb, npl, robot).min()          # margin given up...
        assert path_duration(ob, op, robot) < path_duration(nb, npl, robot)  # ...for time
        worst = np.argsort(mu_new)[:5]
        hull = [oracle_hull_mu(ob[k], op[k], robot) for k in worst]
        assert min(hull) >= own.stats.mu_min - 1e-6
    assert path_duration(opt.samples.bases, opt.samples.platform, robot) < \
        path_duration(own.samples.bases, own.samples.platform, robot)


def test_a_plan_floor_below_the_segment_minimum_opens_shortcuts_the_own_floor_forbids():
    """``floor=`` replaces the segment's own minimum: given a recorded margin no shortcut keeps (1 N
    above the real one), the segment stays as it is, and with ``floor`` at the real minimum it is
    shortened, every sample above that floor."""
    bases, plat = _shuffle_path()
    ev = _evaluator()
    mu = capacity_margin(bases, plat, ev.robot)
    high = mu + 1.0
    kept = optimise_segment(bases, plat, high, ev, np.random.default_rng(0), OptimiseOptions())
    assert not kept.details["used"] and kept.bases is bases
    out = optimise_segment(bases, plat, high, ev, np.random.default_rng(0), OptimiseOptions(),
                           floor=float(mu.min()) - 1e-6)
    assert out.details["used"] and out.details["floor"] == pytest.approx(float(mu.min()) - 1e-6)
    assert capacity_margin(out.bases, out.platform, ev.robot).min() > float(mu.min()) - 1e-6
    assert path_duration(out.bases, out.platform, ev.robot) < path_duration(bases, plat, ev.robot)
    # never below the user's floor
    strict = _evaluator(mu_min=float(mu.min()) - 1e-7)
    out = optimise_segment(bases, plat, high, strict, np.random.default_rng(0), OptimiseOptions(), floor=0.0)
    assert out.details["floor"] == pytest.approx(float(mu.min()) - 1e-7)


def test_a_floor_above_inner_samples_of_the_input_holds_on_every_inner_sample_or_returns_the_input():
    """``floor=`` above the smallest µ of the input's inner samples: the result keeps every inner
    sample above it (the low samples shortcut away), or is the input itself, never a mix."""
    bases, plat = _shuffle_path()
    ev = _evaluator()
    mu = capacity_margin(bases, plat, ev.robot)
    inner = mu[1:-1]
    # the zigzag dips in between (the straight path does not), while a floor above the end points' µ
    # cannot hold next to them
    seen = []
    for floor in (float(np.median(inner)), float(max(mu[0], mu[-1])) + 0.05):
        assert (inner < floor).any()
        out = optimise_segment(bases, plat, mu, ev, np.random.default_rng(0), OptimiseOptions(), floor=floor)
        seen.append(bool(out.details["used"]))
        if out.details["used"]:
            assert capacity_margin(out.bases, out.platform, ev.robot)[1:-1].min() > floor
        else:
            assert out.bases is bases and out.platform is plat
    assert seen == [True, False]


def test_the_post_optimisation_is_reproducible(open_floor_pair):
    scene, _, opt, _ = open_floor_pair
    again = plan_scene(scene, PlanOptions.from_scene(scene, seed=0, timings=False))
    assert np.array_equal(again.samples.bases, opt.samples.bases)
    assert np.array_equal(again.samples.platform, opt.samples.platform)


def _out_turn_back():
    """Every base drives 0.4 m east, turns 180° in place, drives 0.4 m west (forward both times)."""
    start = _square((0.0, 0.0))
    bases = [start]
    for _ in range(10):
        b = bases[-1].copy()
        b[:, 0] += 0.04
        bases.append(b)
    for k in range(1, 19):
        b = bases[-1].copy()
        b[:, 2] = math.radians(10 * k)
        bases.append(b)
    for _ in range(10):
        b = bases[-1].copy()
        b[:, 0] -= 0.04
        bases.append(b)
    bases = np.array(bases)
    plat = np.repeat(np.array([[0.0, 0.0, 0.8]]), bases.shape[0], axis=0)
    return bases, plat


def test_flip_legs_drives_back_in_reverse_instead_of_turning_around():
    from mcdpr_ompl.optimise import flip_legs, relax_headings
    from mcdpr_ompl.quality import _in_place_turning
    bases, plat = _out_turn_back()
    ev = _evaluator()
    assert ev.valid(bases, plat).all()
    assert drive_reversals(bases).sum() == 0 and _in_place_turning(bases) == pytest.approx(4 * math.pi)
    flipped = flip_legs(bases, plat, ev, ev.robot)
    assert np.array_equal(flipped[:, :, :2], bases[:, :, :2])             # only headings change
    assert np.array_equal(flipped[0], bases[0])                           # the start keeps its heading
    assert _in_place_turning(flipped) == pytest.approx(0.0, abs=1e-9)
    assert drive_reversals(flipped).sum() == 4                            # one reversal per base instead
    err, moved = heading_errors(flipped)
    assert err[moved].max() < 1e-6
    # relax_headings keeps the cheaper of the two by the cost: here four reversals (1 s each) cost
    # more than one simultaneous half-turn (π s), so it keeps the turn and only merges nothing
    out_b, _, _ = relax_headings(bases, plat, ev, ev.robot)
    assert np.array_equal(out_b, bases)


def test_relax_headings_undoes_a_turn_around_followed_by_reversing():
    """Drive east, turn around, reverse east: driving on forward is shorter and has no reversal."""
    from mcdpr_ompl.optimise import relax_headings
    from mcdpr_ompl.quality import _in_place_turning
    bases, plat = _out_turn_back()
    bases[29:, :, 0] = bases[28, :, 0][None] + 0.019 * np.arange(1, 11)[:, None]    # the last leg goes east
    plat[29:, 0] = 0.019 * np.arange(1, 11)                                            # with the platform
    ev = _evaluator()
    assert ev.valid(bases, plat).all() and drive_reversals(bases).sum() == 4
    out_b, out_p, origin = relax_headings(bases, plat, ev, ev.robot)
    assert out_b.shape[0] == bases.shape[0] - 18                          # the turn samples are gone
    assert drive_reversals(out_b).sum() == 0 and _in_place_turning(out_b) == pytest.approx(0.0, abs=1e-9)
    assert np.allclose(out_b[:, :, :2], bases[origin][:, :, :2])
    assert path_cost(out_b, out_p, ev.robot) < path_cost(bases, plat, ev.robot)
    assert ev.path_problem(out_b, out_p, capacity_margin(out_b, out_p, ev.robot)) is None


def test_the_heading_pass_by_segment_changes_each_segment_by_its_own_evaluator():
    """The turn-around of the test above in the second of two segments: with one evaluator per
    segment (as with a payload), an evaluator that accepts nothing keeps its segment's samples, and
    the first segment's last sample (the way-point the second starts at) stays where it was."""
    from mcdpr_ompl.optimise import relax_headings_by_segment
    from mcdpr_ompl.quality import _in_place_turning
    bases, plat = _out_turn_back()
    bases[29:, :, 0] = bases[28, :, 0][None] + 0.019 * np.arange(1, 11)[:, None]
    plat[29:, 0] = 0.019 * np.arange(1, 11)
    T = bases.shape[0]
    seg = (np.arange(T) > 5).astype(int)                   # way-point at sample 5, then the turn-around
    ev, nothing = _evaluator(), _evaluator(mu_min=1e6)
    same_b, same_p, same_o = relax_headings_by_segment(bases, plat, seg, [ev, nothing], ev.robot)
    assert np.array_equal(same_b, bases) and np.array_equal(same_p, plat) and np.array_equal(same_o, np.arange(T))
    out_b, out_p, origin = relax_headings_by_segment(bases, plat, seg, [nothing, ev], ev.robot)
    assert np.array_equal(out_b[:6], bases[:6]) and np.array_equal(origin[:6], np.arange(6))
    assert out_b.shape[0] == T - 18 and (origin[6:] > 5).all()
    assert drive_reversals(out_b).sum() == 0 and _in_place_turning(out_b) == pytest.approx(0.0, abs=1e-9)
    assert np.allclose(out_b[:, :, :2], bases[origin][:, :, :2]) and np.allclose(out_p, plat[origin])
    assert oracle_lp_margin(out_b, out_p, ev.robot).min() > 0.0
    # a third segment on from there (reversing on east): the second one's way-point keeps its bases
    more = bases[-1][None].repeat(5, axis=0)
    more[:, :, 0] += 0.019 * np.arange(1, 6)[:, None]
    b3 = np.concatenate([bases, more])
    p3 = np.concatenate([plat, plat[-1][None] + np.outer(0.019 * np.arange(1, 6), [1.0, 0.0, 0.0])])
    s3 = np.concatenate([seg, np.full(5, 2)])
    out_b, out_p, origin = relax_headings_by_segment(b3, p3, s3, [nothing, ev, ev], ev.robot)
    assert ev.path_problem(out_b, out_p, capacity_margin(out_b, out_p, ev.robot)) is None
    for w in (5, T - 1):
        assert np.array_equal(out_b[np.flatnonzero(origin == w)[-1]], b3[w])


def test_flip_legs_keeps_a_turn_that_has_too_few_samples_for_the_other_way():
    from mcdpr_ompl.optimise import flip_legs
    bases, plat = _out_turn_back()
    # the turn is only 90° over 9 samples; after it the base drives south: flipping the first leg would
    # need a 270° or a 90° turn the other way round within the same 9 samples of 10° (90° fits only as is)
    bases = bases[:11 + 9]
    ev = _evaluator()
    out = flip_legs(bases, plat[:bases.shape[0]], ev, ev.robot)
    assert np.array_equal(out, bases)


def test_flip_legs_pins_a_leg_below_its_floor_and_still_flips_the_others():
    """East, turn around, west, turn around, east. Reversing the middle leg saves both turns; a
    per-sample µ floor that leg cannot meet pins it, and the programme then reverses the last leg
    instead (one turn saved) rather than giving up on the base."""
    from mcdpr_ompl.optimise import flip_legs
    bases, plat = _out_turn_back()
    tail = [bases[-1]]
    for k in range(1, 19):
        b = tail[-1].copy()
        b[:, 2] = math.radians(180 + 10 * k)
        tail.append(b)
    for _ in range(10):
        b = tail[-1].copy()
        b[:, 0] += 0.04
        tail.append(b)
    bases = np.concatenate([bases, np.array(tail[1:])])
    plat = np.repeat(plat[:1], bases.shape[0], axis=0)
    ev = _evaluator()
    assert ev.valid(bases, plat).all()
    free = flip_legs(bases, plat, ev, ev.robot)                           # no floor: the middle leg reverses
    np.testing.assert_allclose(np.cos(free[28:39, :, 2]), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.cos(free[56:, :, 2]), 1.0, atol=1e-9)
    floor = np.full(bases.shape[0], -np.inf)
    floor[28:39] = np.inf                                                 # the middle leg's samples
    out = flip_legs(bases, plat, ev, ev.robot, floor)
    assert np.array_equal(out[:, :, :2], bases[:, :, :2])                 # only headings change
    assert np.abs(np.sin(out[28:39, :, 2] - bases[28:39, :, 2])).max() < 1e-12   # pinned: as before
    np.testing.assert_allclose(np.cos(out[28:39, :, 2]), -1.0, atol=1e-9)
    np.testing.assert_allclose(np.cos(out[56:, :, 2]), -1.0, atol=1e-9)   # the last leg in reverse
    np.testing.assert_allclose(np.cos(out[38:57, :, 2]), -1.0, atol=1e-9)  # so no second turn
    assert drive_reversals(out).sum() == 4
    err, moved = heading_errors(out)
    assert err[moved].max() < 1e-6
    # samples marked fixed (a dubins segment's, which drive forward) pin their legs the same way
    fixed = np.zeros(bases.shape[0], dtype=bool)
    fixed[30:35] = True
    assert np.array_equal(flip_legs(bases, plat, ev, ev.robot, fixed=fixed), out)


def _east_reverse_east():
    """East forward, turn around, east in reverse, turn around, east forward (the platform still)."""
    bases, plat = _out_turn_back()
    bases[29:, :, 0] = bases[28, :, 0][None] + 0.019 * np.arange(1, 11)[:, None]    # the second leg: reversing
    plat[29:, 0] = 0.019 * np.arange(1, 11)                                           # with the platform
    tail, tail_p = [bases[-1]], [plat[-1]]
    for k in range(1, 19):
        b = tail[-1].copy()
        b[:, 2] = math.radians(180 + 10 * k)
        tail.append(b)
        tail_p.append(tail_p[-1])
    for _ in range(10):
        b = tail[-1].copy()
        b[:, 0] += 0.019
        tail.append(b)
        tail_p.append(tail_p[-1] + np.array([0.019, 0.0, 0.0]))
    return np.concatenate([bases, np.array(tail[1:])]), np.concatenate([plat, np.array(tail_p[1:])])


def test_relax_headings_flips_legs_outside_the_forward_only_samples():
    """A plan mixing a segment whose legs must keep their direction (the dubins model's) with others:
    the heading pass keeps that leg as it is and still flips another (it flipped none before)."""
    from mcdpr_ompl.optimise import relax_headings
    from mcdpr_ompl.quality import _in_place_turning
    bases, plat = _east_reverse_east()
    ev = _evaluator()
    assert ev.valid(bases, plat).all() and drive_reversals(bases).sum() == 8
    second = lambda o: (o >= 29) & (o <= 38)                    # noqa: E731 (samples of the reversing leg)
    free, _, o_free = relax_headings(bases, plat, ev, ev.robot)
    assert np.abs(np.sin(free[second(o_free), 0, 2] - bases[o_free[second(o_free)], 0, 2])).max() < 1e-9
    assert np.cos(free[second(o_free), 0, 2] - bases[o_free[second(o_free)], 0, 2]).max() < -0.99   # flipped
    mask = np.zeros(bases.shape[0], dtype=bool)
    mask[31:36] = True
    out_b, _, origin = relax_headings(bases, plat, ev, ev.robot, forward_only=mask)
    np.testing.assert_allclose(out_b[second(origin)], bases[origin[second(origin)]], atol=1e-12)   # as it was
    assert _in_place_turning(out_b) < _in_place_turning(bases) - 1.0    # the last leg flipped: one turn less
    assert drive_reversals(out_b).sum() == 4
    nothing, _, _ = relax_headings(bases, plat, ev, ev.robot, forward_only=True)
    assert _in_place_turning(nothing) == pytest.approx(_in_place_turning(bases))


class _HeadingFloorEvaluator:
    """A stub evaluator: every configuration is collision-free and µ = 1 N, but µ = 0 N where base 0
    heads south-east (yaw in (-π/2, 0)), so that a floor of 0.5 N refuses those samples."""

    def __init__(self, robot):
        self.robot = robot

    def valid(self, bases, platform):
        y = bases[:, 0, 2]
        self._mu = np.where((y > -math.pi / 2 + 1e-6) & (y < -1e-6), 0.0, 1.0)
        return np.ones(bases.shape[0], dtype=bool)

    def mu(self, bases, platform):
        return self._mu


def test_flip_legs_keeps_a_turn_between_unflipped_legs_whose_respread_fails():
    """East, a 270° turn to the left, south, a 180° turn, north. Reversing the north leg saves its
    turn; the turns are then re-spread as the shortest ones, the first as 90° to the right, through
    the south-east. Where base 0 may not head south-east, that turn (between two legs driven as
    before) keeps its own samples, and the north leg is still reversed."""
    from mcdpr_ompl.optimise import flip_legs
    ev = _evaluator()
    bases = [_square((0.0, 0.0))]

    def step(dx=0.0, dy=0.0, yaw=None):
        b = bases[-1].copy()
        b[:, 0] += dx
        b[:, 1] += dy
        if yaw is not None:
            b[:, 2] = math.atan2(math.sin(yaw), math.cos(yaw))
        bases.append(b)

    for _ in range(10):
        step(dx=0.04)                                          # leg A: east, samples 0..10
    for k in range(1, 28):
        step(yaw=math.radians(10 * k))                         # 270° left: samples 10..37
    for _ in range(10):
        step(dy=-0.04)                                         # leg B: south, samples 37..47
    for k in range(1, 19):
        step(yaw=math.radians(270 + 10 * k))                   # 180° left: samples 47..65
    for _ in range(10):
        step(dy=0.04)                                          # leg C: north, samples 65..75
    bases = np.array(bases)
    plat = np.repeat(np.array([[0.0, 0.0, 0.8]]), bases.shape[0], axis=0)
    stub = _HeadingFloorEvaluator(ev.robot)
    floor = np.full(bases.shape[0], 0.5)
    free = flip_legs(bases, plat, ev, ev.robot)                # the real rules: nothing refused
    out = flip_legs(bases, plat, stub, ev.robot, floor)
    assert np.array_equal(out[:, :, :2], bases[:, :, :2])
    for o in (free, out):
        np.testing.assert_allclose(np.sin(o[65:, :, 2]), -1.0, atol=1e-9)   # leg C in reverse
        np.testing.assert_allclose(np.sin(o[47:66, :, 2]), -1.0, atol=1e-9)  # so no turn before it
    turn = slice(11, 37)
    assert (np.cos(free[turn, :, 2]) > 0).all()               # re-spread: 90° right, through the south-east
    assert (np.cos(out[turn, 1:, 2]) > 0).all()               # bases 1-3 too ...
    np.testing.assert_allclose(out[turn, 0, 2], bases[turn, 0, 2], atol=1e-12)   # ... base 0 keeps its turn
    y = out[:, 0, 2]
    assert not ((y > -math.pi / 2 + 1e-6) & (y < -1e-6)).any()
    err, moved = heading_errors(out)
    assert err[moved].max() < 1e-6


def test_flipped_legs_get_their_margin_recomputed():
    """µ depends on the headings (the wheel contacts): after relax_headings flips a leg, the stored
    µ must be the flipped plan's. Random scene 140, greedy seed 1, was rejected by the gate for a
    stale stored µ (5.58 N stored, 5.37 N true) before the pipeline recomputed it."""
    from mcdpr_ompl.random_scene import generate

    scene = parse_scene(generate(140, 3, 3), "random:140")
    plan = plan_scene(scene, PlanOptions(seed=1, timings=False))
    s = plan.samples
    np.testing.assert_allclose(s.mu, capacity_margin(s.bases, s.platform, scene.robot), rtol=1e-9, atol=1e-9)
    for r in plan.segments:
        assert r.mu_min == pytest.approx(float(s.mu[r.sample_start:r.sample_stop].min()), abs=1e-12)
    assert check_plan(plan, scene) == []


def _forward_detour():
    """A forward-only segment: every base faces east, drives 0.3 m east, turns to face west, drives
    0.7 m west and turns east again (net 0.4 m west); the platform holds still above the start."""
    from mcdpr_ompl.smoothing import turn_samples
    b = _square((0.0, 0.0))
    parts = [b[None]]

    def drive(cur, dx, n):
        out = np.repeat(cur[None], n, axis=0)
        out[:, :, 0] += (np.arange(1, n + 1) / n * dx)[:, None]
        return out

    for dx, yaw in ((0.3, math.pi), (-0.7, 0.0)):
        parts.append(drive(parts[-1][-1], dx, int(math.ceil(abs(dx) / 0.02))))
        parts.append(turn_samples(parts[-1][-1], np.full(4, yaw)))
    bases = np.concatenate(parts)
    return bases, np.repeat(np.array([[0.0, 0.0, 0.8]]), bases.shape[0], axis=0)


def test_forward_only_shortcuts_drive_forward_where_reversing_would_be_quicker():
    """The dubins model's segments stay forward-only: the shortcut turns, drives its chord forward and
    turns back, where the unconstrained one backs straight up (so the test can tell them apart)."""
    from mcdpr_ompl.optimise import drives_in_reverse
    bases, plat = _forward_detour()
    ev = _evaluator()
    mu = capacity_margin(bases, plat, ev.robot)
    assert ev.path_problem(bases, plat, mu) is None and not drives_in_reverse(bases)
    free = optimise_segment(bases, plat, mu, ev, np.random.default_rng(0), OptimiseOptions())
    assert free.details["used"] and drives_in_reverse(free.bases)
    fwd = optimise_segment(bases, plat, mu, ev, np.random.default_rng(0), OptimiseOptions(), forward_only=True)
    assert fwd.details["used"] and not drives_in_reverse(fwd.bases)
    assert np.array_equal(fwd.bases[-1], bases[-1]) and ev.path_problem(fwd.bases, fwd.platform, fwd.mu) is None
    # independently of drives_in_reverse: every step's travel projected on the base's heading is >= 0
    d = np.diff(fwd.bases[:, :, :2], axis=0)
    yaw = fwd.bases[:-1, :, 2]
    assert (d[..., 0] * np.cos(yaw) + d[..., 1] * np.sin(yaw)).min() >= -1e-12
    lb, _ = path_lengths(fwd.bases, fwd.platform)
    assert np.allclose(lb, 0.4) and path_cost(fwd.bases, fwd.platform, ev.robot) < path_cost(bases, plat, ev.robot)
    # an input that already reverses comes back as it is
    back = optimise_segment(free.bases, free.platform, free.mu, ev, np.random.default_rng(0), OptimiseOptions(),
                            forward_only=True)
    assert not back.details["used"] and back.bases is free.bases


def test_a_dubins_plan_drives_forward_only_through_the_post_optimisation():
    """--base-model dubins: the sampling planner's bases drive forward; the shared post-optimisation
    (shortcuts, smoothing, the plan-wide heading pass) kept 314 steps in reverse before, none now."""
    scene = parse_scene(OPEN_THREE)
    opts = PlanOptions.from_scene(scene, planner="ompl", seed=1, ompl={"base_model": "dubins"},
                                  margin={"enabled": False})
    plan = plan_scene(scene, opts)
    b = plan.samples.bases
    d = np.diff(b[:, :, :2], axis=0)
    yaw = b[:-1, :, 2] + 0.5 * np.angle(np.exp(1j * np.diff(b[:, :, 2], axis=0)))
    along = d[..., 0] * np.cos(yaw) + d[..., 1] * np.sin(yaw)
    assert (along[np.hypot(d[..., 0], d[..., 1]) > 1e-9] >= 0.0).all()
    assert any(s.details["optimise"]["used"] for s in plan.segments)       # the post-optimisation did work
    assert check_plan(plan, scene) == []


OPEN_THREE = """
name = "open-three"
[floor]
bounds = [-5.0, -5.0, 5.0, 5.0]
[[waypoints]]
position = [0.0, 0.0, 0.8]
[[waypoints]]
position = [1.2, 0.6, 0.8]
[[waypoints]]
position = [0.2, 1.2, 0.8]
"""


# ----------------------------------------------------------- the platform's and the coordinated shortcuts
def _relay_path():
    """The greedy planner's relay: the bases drive 0.5 m east while the platform is held at (0, 0),
    then the platform follows 0.5 m east while the bases are held. One segment, valid throughout."""
    bases = [_square((0.0, 0.0))]
    for _ in range(50):
        b = bases[-1].copy()
        b[:, 0] += 0.01
        bases.append(b)
    bases += [bases[-1].copy() for _ in range(50)]
    bases = np.array(bases)
    plat = np.zeros((bases.shape[0], 3))
    plat[:, 2] = 0.8
    plat[51:, 0] = np.arange(1, 51) * 0.01
    return bases, plat


def test_the_platform_steps_solve_their_linear_programme():
    """:func:`_platform_steps` against scipy's LP solver (min sum t_k, t_k >= w_k, t_k >= s_k / vp,
    sum s_k = d, 0 <= s_k <= cap): the same optimum on random cases, the steps feasible."""
    from scipy.optimize import linprog

    from mcdpr_ompl.optimise import _platform_steps

    rng = np.random.default_rng(3)
    vp, cap = 0.3, 0.016
    solved = 0
    for _ in range(40):
        n = int(rng.integers(3, 40))
        w = np.where(rng.random(n) < 0.4, 0.0, rng.uniform(0.0, 0.2, n))
        dist = float(rng.uniform(0.0, 1.2) * n * cap)
        s = _platform_steps(w, dist, vp, cap)
        c = np.r_[np.zeros(n), np.ones(n)]
        a_ub = np.block([[np.zeros((n, n)), -np.eye(n)], [np.eye(n) / vp, -np.eye(n)]])
        res = linprog(c, A_ub=a_ub, b_ub=np.r_[-w, np.zeros(n)], A_eq=np.r_[np.ones(n), np.zeros(n)][None],
                      b_eq=[dist], bounds=[(0, cap)] * n + [(0, None)] * n, method="highs")
        if dist > n * cap:
            assert s is None and res.status == 2
            continue
        solved += 1
        assert s.sum() == pytest.approx(dist, rel=1e-9, abs=1e-12)
        assert s.min() >= 0.0 and s.max() <= cap + 1e-12
        assert np.maximum(w, s / vp).sum() == pytest.approx(res.fun, rel=1e-6, abs=1e-9)
    assert solved >= 20


def test_a_held_platform_moves_while_the_bases_drive():
    from mcdpr_ompl.optimise import platform_shortcut, platform_shortcuts
    from mcdpr_ompl.smoothing import MAX_PLATFORM_STEP

    bases, plat = _relay_path()
    robot = OPEN.robot
    T = bases.shape[0]
    new = platform_shortcut(bases, plat, 0, T - 1, robot)
    assert np.array_equal(new[0], plat[0]) and np.array_equal(new[-1], plat[-1])
    step = np.linalg.norm(np.diff(new, axis=0), axis=1)
    assert step.max() <= MAX_PLATFORM_STEP + 1e-12
    assert step[:50].sum() == pytest.approx(0.5)          # all of it while the bases drive
    assert np.allclose(new[:, 1:], plat[:1, 1:])          # on the straight line
    ev = _evaluator()
    mu = capacity_margin(bases, plat, robot)
    seg = np.zeros(T, dtype=np.int64)
    out, kept = platform_shortcuts(bases, plat, seg, ev, robot, np.random.default_rng(0), 20,
                                   floor=np.full(T, mu.min() - 1e-9))
    assert kept >= 1
    assert path_duration(bases, out, robot) < 0.75 * path_duration(bases, plat, robot)
    assert np.array_equal(out[-1], plat[-1]) and np.array_equal(out[0], plat[0])
    assert (capacity_margin(bases, out, robot) > mu.min() - 1e-9).all()
    assert not ev.checker.violations(bases, out).any()


def test_a_floor_no_platform_move_keeps_leaves_the_platform_alone():
    from mcdpr_ompl.optimise import platform_shortcuts

    bases, plat = _relay_path()
    T = bases.shape[0]
    mu = capacity_margin(bases, plat, OPEN.robot)
    # every changed sample would need µ above the largest the path ever has
    out, kept = platform_shortcuts(bases, plat, np.zeros(T, dtype=np.int64), _evaluator(), OPEN.robot,
                                   np.random.default_rng(0), 50, floor=np.full(T, mu.max() + 1.0))
    assert kept == 0 and np.array_equal(out, plat)


def test_the_platform_keeps_its_way_points():
    """Two segments: the way-point sample between them never moves, whatever the shortcuts do."""
    from mcdpr_ompl.optimise import platform_shortcuts

    bases, plat = _relay_path()
    T = bases.shape[0]
    seg = np.zeros(T, dtype=np.int64)
    seg[76:] = 1                                          # sample 75 is the way-point of segment 0
    mu = capacity_margin(bases, plat, OPEN.robot)
    out, _ = platform_shortcuts(bases, plat, seg, _evaluator(), OPEN.robot, np.random.default_rng(1), 200,
                                floor=np.full(T, mu.min() - 1e-9))
    assert np.array_equal(out[75], plat[75]) and np.array_equal(out[-1], plat[-1])
    assert not np.array_equal(out, plat)


def _one_after_the_other():
    """Base 1 turns 90 degrees in place and drives 0.3 m north, then base 3 drives 0.3 m east, then
    the platform moves 0.2 m east; each while everything else is held."""
    b0 = _square((0.0, 0.0))
    bases = [b0]

    def step(j, dx=0.0, dy=0.0, dyaw=0.0):
        b = bases[-1].copy()
        b[j, 0] += dx
        b[j, 1] += dy
        b[j, 2] += dyaw
        bases.append(b)

    for _ in range(9):
        step(0, dyaw=math.radians(10.0))
    for _ in range(30):
        step(0, dy=0.01)
    for _ in range(30):
        step(2, dx=0.01)
    n_b = len(bases)
    bases += [bases[-1].copy() for _ in range(20)]
    bases = np.array(bases)
    plat = np.zeros((bases.shape[0], 3))
    plat[:, 2] = 0.8
    plat[n_b:, 0] = np.arange(1, 21) * 0.01
    return bases, plat


def _on_polyline(points, poly, tol=1e-9):
    """Each point (M, 2) lies on the polyline (N, 2) (brute force over its pieces)."""
    a, b = poly[:-1], poly[1:]
    d = b - a
    L = np.maximum((d ** 2).sum(axis=1), 1e-300)
    out = []
    for p in points:
        t = np.clip(((p - a) * d).sum(axis=1) / L, 0.0, 1.0)
        out.append(float(np.hypot(*(a + t[:, None] * d - p).T).min()) <= tol)
    return np.array(out)


def test_a_coordinated_shortcut_keeps_every_path_and_moves_them_together():
    from mcdpr_ompl.optimise import coordinated_shortcut
    from mcdpr_ompl.smoothing import MAX_PLATFORM_STEP, MAX_STEP

    bases, plat = _one_after_the_other()
    robot = OPEN.robot
    nb, npl = coordinated_shortcut(bases, plat, 0, bases.shape[0] - 1, robot)
    assert np.array_equal(nb[0], bases[0]) and np.array_equal(nb[-1], bases[-1]) and np.array_equal(npl[-1], plat[-1])
    for j in range(4):
        assert _on_polyline(nb[:, j, :2], bases[:, j, :2]).all()
        moved = np.hypot(*np.diff(nb[:, j, :2], axis=0).T)
        turned = np.abs(np.diff(np.unwrap(nb[:, j, 2])))
        assert not ((moved > 1e-9) & (turned > 1e-9) & (np.degrees(turned) > 0.5)).any()   # no step drives and turns
        assert moved.max() <= MAX_STEP + 1e-12
    assert np.linalg.norm(np.diff(npl, axis=0), axis=1).max() <= MAX_PLATFORM_STEP + 1e-12
    err, _ = heading_errors(nb)
    assert err.max() <= 1e-6
    # base 1's north drive happens while base 3 drives east and the platform moves
    k = int(np.flatnonzero(np.abs(nb[:, 2, 0] - bases[0, 2, 0]) > 1e-9)[0])
    assert nb[k, 0, 1] < bases[-1, 0, 1] and npl[k, 0] > 0.0
    assert path_duration(nb, npl, robot) < 0.6 * path_duration(bases, plat, robot)


def test_coordinated_shortcuts_keep_the_margin_and_the_way_points():
    from mcdpr_ompl.optimise import coordinated_shortcuts

    bases, plat = _one_after_the_other()
    robot = OPEN.robot
    T = bases.shape[0]
    seg = np.zeros(T, dtype=np.int64)
    seg[70:] = 1                                          # sample 69 is way-point 1
    mu = capacity_margin(bases, plat, robot)
    floor = np.array([mu[:70].min(), mu[70:].min()]) - 1e-9
    ev = _evaluator()
    nb, npl, nseg, kept = coordinated_shortcuts(bases, plat, seg, ev, robot, np.random.default_rng(0), 40, floor=floor)
    assert kept >= 1 and path_duration(nb, npl, robot) < path_duration(bases, plat, robot)
    last0 = int(np.flatnonzero(nseg == 0)[-1])
    assert np.array_equal(npl[last0], plat[69]) and np.array_equal(npl[-1], plat[-1])
    assert (np.diff(nseg) >= 0).all() and set(nseg.tolist()) == {0, 1}
    nmu = capacity_margin(nb, npl, robot)
    assert (nmu[nseg == 0] > floor[0]).all() and (nmu[nseg == 1] > floor[1]).all()
    assert not ev.checker.violations(nb, npl).any()
    assert not ev.checker.swept_violations(nb[:-1, :, :2], nb[1:, :, :2]).any()


def test_base_shortcuts_by_segment_keep_a_way_point_sample_the_next_segments_rules_refuse():
    """One base zigzags towards a way-point sample (segment 0's last) and drives straight on in segment
    1. With one evaluator per segment, a pick that would move the way-point sample must pass the next
    segment's evaluator too (its clearance, its platform mass): here that one refuses everything, so
    the way-point sample stays exactly where it was while the zigzag before it is straightened."""
    scene = parse_scene('name = "t"\n[floor]\nbounds = [0.0, 0.0, 6.0, 6.0]\n[[waypoints]]\n'
                        'position = [3.0, 3.0, 0.8]\n[[waypoints]]\nposition = [3.1, 3.0, 0.8]\n')
    checker = CollisionChecker.from_scene(scene)
    T, wp = 20, 9
    bases = np.repeat(np.array([[1.0, 1.0, 0.0], [5.0, 1.0, 0.0], [5.0, 5.0, 0.0], [1.0, 5.0, 0.0]])[None], T, axis=0)
    x = np.linspace(1.0, 1.6, T)
    bases[:, 0, 0] = x
    bases[:wp + 1, 0, 1] = 1.0 + 0.04 * (np.arange(wp + 1) % 2)        # a zigzag, the way-point sample off the line
    platform = np.repeat(np.array([[3.0, 3.0, 0.8]]), T, axis=0)
    segment = np.array([0] * (wp + 1) + [1] * (T - wp - 1))
    evs = [ValidityEvaluator(checker, -1e9), ValidityEvaluator(checker, 1e9)]   # the second refuses all
    out, kept = base_shortcuts(bases, platform, evs, scene.robot, np.random.default_rng(3), 20000,
                               segment=segment)
    assert kept > 0 and not np.array_equal(out[1:wp, 0], bases[1:wp, 0])
    assert np.array_equal(out[wp], bases[wp])
    # with the next segment's evaluator accepting too, the way-point sample is straightened as well
    out2, _ = base_shortcuts(bases, platform, [evs[0], evs[0]], scene.robot, np.random.default_rng(3), 20000,
                             segment=segment)
    assert not np.array_equal(out2[wp], bases[wp])
