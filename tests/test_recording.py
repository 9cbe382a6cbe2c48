"""Rerun recordings: read back with rerun.chunk.RrdReader and compared with the plan's data.

The recordings are written from a typed :class:`~mcdpr_ompl.plan.Plan` (the consumers' input);
the expected values come from the synthetic plan-format dict it was read from (``plan_factory``),
so they do not go through the code under test. Plan-format mappings are still accepted (and
checked by ``Plan.from_dict``): the bad-input tests pass mutated dicts.
"""

from __future__ import annotations

import io
import os
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from plan_factory import OBSTACLES, TASKS, make_plan  # noqa: E402

from mcdpr_ompl import recording  # noqa: E402
from mcdpr_ompl.errors import InputError  # noqa: E402
from mcdpr_ompl.plan import GreedyHistory, OmplHistory, Plan, Samples  # noqa: E402
from mcdpr_ompl.recording import ProgressBar, progress_bar, replay, write_recording  # noqa: E402

from rerun.chunk import RrdReader  # noqa: E402
G = 9.81


# ----------------------------------------------------------------------------------- read helpers
def temporal(reader, entity, component, index):
    """(index values (R,), list of R row values) of a temporal component, sorted by index."""
    idx, rows = [], []
    for c in reader.stream().filter(content=entity, components=component, is_static=False):
        if str(c.entity_path) != entity:
            continue
        rb = c.to_record_batch()
        idx.append(rb.column(index).cast("int64").to_numpy())
        rows.extend(rb.column(component).to_pylist())
    assert idx, f"no temporal {component} on {entity}"
    i = np.concatenate(idx)
    order = np.argsort(i, kind="stable")
    return i[order], [rows[k] for k in order]


def static(reader, entity, component):
    """Value (list of instances) of the last static row of a component."""
    vals = []
    for c in reader.stream().filter(content=entity, components=component, is_static=True):
        if str(c.entity_path) == entity:
            vals.extend(c.to_record_batch().column(component).to_pylist())
    assert vals, f"no static {component} on {entity}"
    return vals[-1]


def content(reader):
    """Every logged row of a recording, without row ids: {(entity, static, columns): [rows...]}."""
    out = {}
    for c in reader.stream():
        rb = c.to_record_batch()
        names = tuple(n for n in rb.schema.names if n != "rerun.controls.RowId")
        key = (str(c.entity_path), bool(c.is_static), names)
        out.setdefault(key, []).extend(zip(*(rb.column(n).to_pylist() for n in names)))
    return out


@pytest.fixture(scope="module")
def data():
    """The plan-format dict (plain JSON data): the oracle of every test."""
    return make_plan(400, seed=0)


@pytest.fixture(scope="module")
def plan(data):
    """The typed plan read from ``data``: what the recordings are written from."""
    p = Plan.from_dict(data)
    assert isinstance(p, Plan) and all(isinstance(s.history, GreedyHistory) for s in p.segments)
    return p


@pytest.fixture(scope="module")
def rrd(plan, tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "plan.rrd"
    assert write_recording(path, plan, recording_id="test-run") == path
    return RrdReader(path)


# ----------------------------------------------------------------------------------- content
def test_recording_ids_and_entity_tree(rrd, plan):
    (store,) = rrd.recordings()
    assert store.application_id == "mcdpr_ompl"
    assert store.recording_id == "test-run"
    paths = set(rrd.store().schema().entity_paths())
    expected = {"/world", "/world/floor", "/world/inflated", "/world/waypoints", "/world/platform", "/world/trails",
                "/world/paths/platform", "/world/paths/bases", "/plots/mu", "/top/floor", "/top/obstacles",
                "/top/waypoints", "/top/platform", "/top/cables", "/top/trails", "/plots/search_mu",
                "/world/search/candidates", "/world/search/bases", "/world/search/steps"}
    expected |= {f"/world/obstacles/{o['name']}" for o in OBSTACLES}
    for j in range(4):
        expected |= {f"/world/bases/{j}", f"/world/bases/{j}/heading", f"/world/cables/{j}", f"/top/bases/{j}",
                     f"/plots/tensions/{j}"}
    assert expected <= paths, sorted(expected - paths)
    names = {c.name for c in rrd.store().schema().index_columns()}
    assert {"sample", "iteration"} <= names
    assert "log_time" not in names            # deterministic: no wall-clock timeline
    assert "time" not in names                # the plan is not timed


def test_mu_series_is_exactly_the_plan_mu(rrd, data):
    idx, rows = temporal(rrd, "/plots/mu", "Scalars:scalars", "sample")
    mu = np.array(data["samples"]["mu"])
    np.testing.assert_array_equal(idx, np.arange(mu.shape[0]))
    assert all(len(r) == 1 for r in rows)
    np.testing.assert_array_equal(np.array([r[0] for r in rows]), mu)   # float64 kept exactly


def test_scene_geometry_matches_the_plan(rrd, data):
    for ob in OBSTACLES:
        e = f"/world/obstacles/{ob['name']}"
        (center,) = static(rrd, e, "Cylinders3D:centers")
        np.testing.assert_allclose(center, [*ob["center"], ob["height"] / 2], rtol=1e-6)   # mid-point
        assert static(rrd, e, "Cylinders3D:lengths") == pytest.approx([ob["height"]])
        assert static(rrd, e, "Cylinders3D:radii") == pytest.approx([ob["radius"]])
    assert static(rrd, "/world/waypoints", "Points3D:labels") == list(TASKS)
    np.testing.assert_allclose(static(rrd, "/world/waypoints", "Points3D:positions"), data["waypoints"], rtol=1e-6)
    floor = np.array(static(rrd, "/world/floor", "LineStrips3D:strips")[0])
    xmin, ymin, xmax, ymax = data["floor"]["bounds"]
    assert floor[:, 0].min() == xmin and floor[:, 0].max() == xmax and floor[:, 1].max() == ymax
    np.testing.assert_array_equal(floor[0], floor[-1])                  # closed polygon
    inflated = static(rrd, "/world/inflated", "LineStrips3D:strips")
    base_radius = data["robot"]["base_radius"]
    for ob, ring in zip(OBSTACLES, inflated):
        d = np.linalg.norm(np.array(ring)[:, :2] - ob["center"], axis=1)
        np.testing.assert_allclose(d, ob["radius"] + base_radius, rtol=1e-5)


def test_cables_run_from_exit_points_to_the_platform(rrd, data):
    bases = np.array(data["samples"]["bases"])
    platform = np.array(data["samples"]["platform"])
    h = data["robot"]["exit_height"]
    for j in range(4):
        idx, rows = temporal(rrd, f"/world/cables/{j}", "LineStrips3D:strips", "sample")
        np.testing.assert_array_equal(idx, np.arange(len(platform)))
        strips = np.array([r[0] for r in rows])                         # (T, 2, 3)
        np.testing.assert_allclose(strips[:, 0, :2], bases[:, j, :2], atol=1e-5)
        np.testing.assert_allclose(strips[:, 0, 2], h, atol=1e-6)
        np.testing.assert_allclose(strips[:, 1], platform, atol=1e-5)
        _, colors = temporal(rrd, f"/world/cables/{j}", "LineStrips3D:colors", "sample")
        assert len(colors) == len(platform)


def test_tension_series_balance_the_platform_weight(rrd, data):
    """Independent check: sum_j t_j u_j = (0, 0, m_p g) with u_j computed here from the plan."""
    bases = np.array(data["samples"]["bases"])
    platform = np.array(data["samples"]["platform"])
    h = data["robot"]["exit_height"]
    a = np.concatenate([bases[:, :, :2], np.full(bases.shape[:2] + (1,), h)], axis=2)
    u = a - platform[:, None]
    u /= np.linalg.norm(u, axis=2, keepdims=True)
    t = np.stack([np.array([r[0] for r in temporal(rrd, f"/plots/tensions/{j}", "Scalars:scalars", "sample")[1]])
                  for j in range(4)], axis=1)                            # (T, 4)
    wrench = np.einsum("tj,tjk->tk", t, u)
    np.testing.assert_allclose(wrench, np.broadcast_to([0, 0, data["robot"]["platform_mass"] * G], wrench.shape),
                               atol=1e-6)
    assert (t >= data["robot"]["tension_min"] - 1e-9).all() and (t <= data["robot"]["tension_max"] + 1e-9).all()


def test_top_view_is_the_floor_plan_with_y_negated(rrd, data):
    platform = np.array(data["samples"]["platform"])
    _, rows = temporal(rrd, "/top/platform", "Points2D:positions", "sample")
    np.testing.assert_allclose(np.array([r[0] for r in rows]), platform[:, :2] * [1, -1], atol=1e-5)
    _, rows = temporal(rrd, "/top/bases/2", "Points2D:positions", "sample")
    bases = np.array(data["samples"]["bases"])
    np.testing.assert_allclose(np.array([r[0] for r in rows]), bases[:, 2, :2] * [1, -1], atol=1e-5)


def test_trails_grow_along_the_paths_and_end_at_the_last_sample(rrd, data):
    platform = np.array(data["samples"]["platform"])
    idx, rows = temporal(rrd, "/world/trails", "LineStrips3D:strips", "sample")
    assert idx[0] == 0 and idx[-1] == len(platform) - 1
    assert 2 <= len(idx) <= 100
    final = rows[-1]
    assert len(final) == 5                                              # platform + four bases
    plat_trail = np.array(final[0])
    np.testing.assert_allclose(plat_trail[0], platform[0], atol=1e-5)
    np.testing.assert_allclose(plat_trail[-1], platform[-1], atol=1e-5)
    # every trail vertex is a sample of the path
    d = np.linalg.norm(plat_trail[:, None] - platform[None], axis=2).min(axis=1)
    assert d.max() < 1e-5
    lengths = [len(r[0]) for r in rows]
    assert lengths == sorted(lengths)


def test_greedy_search_on_the_iteration_timeline(rrd, data):
    hist = [s["history"] for s in data["segments"]]
    mu = np.concatenate([h["mu"] for h in hist])
    idx, rows = temporal(rrd, "/plots/search_mu", "Scalars:scalars", "iteration")
    np.testing.assert_array_equal(idx, np.arange(mu.shape[0]))
    np.testing.assert_array_equal([r[0] for r in rows], mu)
    # candidate steps: all candidates of every base at each iteration
    idx, rows = temporal(rrd, "/world/search/candidates", "Points3D:positions", "iteration")
    counts = [sum(len(c) for c in it) for h in hist for it in h["candidates"]]
    assert [len(r) for r in rows] == counts
    k0 = len(hist[0]["mu"])
    # K - 1 search steps per segment: step k is shown at iteration k + 1, with the chosen step
    np.testing.assert_array_equal(idx[: k0 - 1], np.arange(1, k0))
    assert idx[k0 - 1] == k0 + 1
    first = np.array(rows[0])[:, :2]
    expect = np.concatenate([np.array(c) for c in hist[0]["candidates"][0]])
    np.testing.assert_allclose(first, expect, atol=1e-5)
    # chosen steps: from the previous configuration to the next, four per iteration after the first
    idx, rows = temporal(rrd, "/world/search/steps", "Arrows3D:vectors", "iteration")
    b0 = np.array(hist[0]["bases"])
    np.testing.assert_array_equal(idx[: k0 - 1], np.arange(1, k0))
    np.testing.assert_allclose(np.array(rows[0])[:, :2], b0[1, :, :2] - b0[0, :, :2], atol=1e-5)
    assert len(idx) == sum(len(h["mu"]) - 1 for h in hist)


def test_ompl_search_tree_and_best_cost(tmp_path):
    data = make_plan(200, seed=3, history="ompl")
    plan = Plan.from_dict(data)
    assert all(isinstance(s.history, OmplHistory) for s in plan.segments)
    path = write_recording(tmp_path / "ompl.rrd", plan)
    r = RrdReader(path)
    costs = np.concatenate([np.array(s["history"]["best_cost"])[:, 1] for s in data["segments"]])
    idx, rows = temporal(r, "/plots/search_cost", "Scalars:scalars", "iteration")
    np.testing.assert_array_equal([x[0] for x in rows], costs)
    assert (np.diff(idx) > 0).all()
    for i, seg in enumerate(data["segments"]):
        edges = np.array(seg["history"]["tree_edges"])
        idx, rows = temporal(r, f"/world/search/tree/{i}", "LineStrips3D:strips", "iteration")
        assert 1 < len(rows) <= 20
        assert [len(x) for x in rows] == sorted(len(x) for x in rows)   # cumulative snapshots
        np.testing.assert_allclose(np.array(rows[-1]), edges, atol=1e-5)
    assert "/plots/search_mu" not in r.store().schema().entity_paths()


def test_without_search_there_is_no_iteration_timeline(tmp_path, plan):
    r = RrdReader(write_recording(tmp_path / "nosearch.rrd", plan, include_search=False))
    names = {c.name for c in r.store().schema().index_columns()}
    assert "iteration" not in names and "sample" in names
    assert not [p for p in r.store().schema().entity_paths() if "search" in p]


def test_timed_plan_has_a_time_timeline_in_seconds(tmp_path):
    data = make_plan(120, seed=1, timed=True)
    r = RrdReader(write_recording(tmp_path / "timed.rrd", Plan.from_dict(data)))
    idx, _ = temporal(r, "/plots/mu", "Scalars:scalars", "time")
    np.testing.assert_allclose(idx * 1e-9, data["samples"]["t"], atol=1e-9)     # stored as duration[ns]
    # the same samples, not timed: no time timeline
    untimed = {**data, "stats": {**data["stats"], "timed": False}}
    names = {c.name for c in RrdReader(write_recording(tmp_path / "untimed.rrd", untimed)).store().schema()
             .index_columns()}
    assert "time" not in names and "sample" in names


def test_a_time_parameterised_plan_records_its_seconds(tmp_path):
    """timed_plan returns a Plan; its recording is on the trajectory's seconds."""
    from mcdpr_ompl.trajectory import time_parameterise, timed_plan

    line = _line_plan(120)
    traj = time_parameterise(line, line.robot, dwell=0.0)
    timed = timed_plan(line, traj)
    assert isinstance(timed, Plan) and timed.stats.timed
    r = RrdReader(write_recording(tmp_path / "traj.rrd", timed))
    idx, _ = temporal(r, "/plots/mu", "Scalars:scalars", "time")
    np.testing.assert_allclose(idx * 1e-9, traj.sample_times, atol=1e-9)
    assert idx[-1] * 1e-9 == pytest.approx(traj.duration, abs=1e-9)


def _line_plan(n):
    """A Plan of the whole robot translating 1.5 m along +x in n steps (from a factory plan's robot)."""
    d = make_plan(40, seed=0, history="none")
    k = np.arange(n + 1)[:, None]
    platform = np.column_stack([1.0 + 1.5 * k[:, 0] / n, np.full(n + 1, 3.0), np.full(n + 1, 0.8)])
    offsets = np.array([[-0.75, -0.75], [0.75, -0.75], [0.75, 0.75], [-0.75, 0.75]])
    bases = np.zeros((n + 1, 4, 3))
    bases[:, :, :2] = platform[:, None, :2] + offsets
    plan = Plan.from_dict({**d, "waypoints": [platform[0].tolist(), platform[-1].tolist()], "tasks": [None, None],
                           "segments": [{"from": 0, "to": 1, "planner": "greedy"}], "obstacles": []})
    from mcdpr_ompl.statics import capacity_margin

    mu = capacity_margin(bases, platform, plan.robot)
    return plan.with_samples(Samples(np.arange(n + 1.0), np.zeros(n + 1, dtype=np.int64), bases, platform, mu),
                             n_samples=n + 1, timed=False)


def test_blueprint_has_3d_2d_and_time_series_views(rrd):
    (bp,) = rrd.blueprints()
    assert bp.application_id == "mcdpr_ompl"
    classes, origins, timeline = [], [], []
    for c in rrd.stream(store=bp):
        rb = c.to_record_batch()
        names = rb.schema.names
        if "ViewBlueprint:class_identifier" in names:
            classes += [v[0] for v in rb.column("ViewBlueprint:class_identifier").to_pylist()]
            origins += [v[0] for v in rb.column("ViewBlueprint:space_origin").to_pylist()]
        if "TimePanelBlueprint:timeline" in names:
            timeline += [v[0] for v in rb.column("TimePanelBlueprint:timeline").to_pylist()]
    assert {"3D", "2D", "TimeSeries"} <= set(classes)
    assert {"/world", "/top", "/plots"} <= set(origins)
    assert timeline == ["sample"]


@pytest.mark.parametrize("as_dict", [False, True], ids=["plan", "dict"])
def test_failed_plan_without_samples_still_records_scene_and_search(tmp_path, data, plan, as_dict):
    if as_dict:
        failed = {k: v for k, v in data.items() if k != "samples"}
        failed["stats"] = {"success": False}
    else:
        failed = plan.with_samples(Samples.empty(), success=False)
        assert len(failed.samples) == 0 and not failed.stats.success
    r = RrdReader(write_recording(tmp_path / "failed.rrd", failed))
    paths = set(r.store().schema().entity_paths())
    assert {"/world/floor", "/world/waypoints", "/plots/search_mu"} <= paths
    assert "/plots/mu" not in paths and "/world/platform" not in paths
    idx, rows = temporal(r, "/plots/search_mu", "Scalars:scalars", "iteration")
    np.testing.assert_array_equal([x[0] for x in rows], np.concatenate([s["history"]["mu"] for s in data["segments"]]))


def test_a_plan_and_its_mapping_give_the_same_recording(tmp_path, data, plan):
    """The consumers read a mapping with Plan.from_dict: same rows as from the typed plan."""
    from_plan = content(RrdReader(write_recording(tmp_path / "p.rrd", plan, recording_id="same")))
    from_dict = content(RrdReader(write_recording(tmp_path / "d.rrd", data, recording_id="same")))
    from_numpy = content(RrdReader(write_recording(tmp_path / "n.rrd", plan.to_dict(), recording_id="same")))
    assert from_plan.keys() == from_dict.keys() == from_numpy.keys()
    assert from_plan == from_dict == from_numpy
    # the comparison is not vacuous: another plan's rows differ
    other = content(RrdReader(write_recording(tmp_path / "o.rrd", make_plan(400, seed=1), recording_id="same")))
    assert other != from_plan


@pytest.mark.parametrize("history", ["greedy", "ompl"])
def test_a_legacy_plan_dict_gives_the_same_search_timeline(tmp_path, history):
    """Segments without "planner" and histories without "kind" (files written before the typed
    plan): the planner is the plan's own, and the search is recorded as before."""
    new, old = make_plan(200, seed=5, history=history), make_plan(200, seed=5, history=history, legacy=True)
    assert all("planner" not in s and "kind" not in s["history"] for s in old["segments"])
    a = content(RrdReader(write_recording(tmp_path / "new.rrd", new, recording_id="x")))
    b = content(RrdReader(write_recording(tmp_path / "old.rrd", old, recording_id="x")))
    search = [k for k in a if "search" in k[0]]
    assert len(search) >= 2
    assert a == b


def test_default_recording_id_depends_only_on_the_plan(tmp_path, data, plan):
    def rid(name, p):
        return RrdReader(write_recording(tmp_path / name, p)).recordings()[0].recording_id

    a = rid("a.rrd", plan)
    b = rid("b.rrd", plan)
    from_dict = rid("d.rrd", data)
    from_file = rid("f.rrd", Plan.from_json(plan.to_json()))
    c = rid("c.rrd", make_plan(400, seed=1))
    assert a == b == from_dict == from_file != c
    assert a.startswith("plan-")


def test_5000_sample_plan_stays_small(tmp_path):
    plan = Plan.from_dict(make_plan(5000, seed=2, timed=True))
    path = write_recording(tmp_path / "big.rrd", plan)
    assert path.stat().st_size < 20e6
    idx, _ = temporal(RrdReader(path), "/plots/mu", "Scalars:scalars", "sample")
    assert len(idx) == 5000


# ----------------------------------------------------------------------------------- atomicity
@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt()])
@pytest.mark.parametrize("existing", [False, True])
def test_interrupted_write_leaves_no_file_and_no_temp(tmp_path, plan, monkeypatch, exc, existing):
    out = tmp_path / "run.rrd"
    before = None
    if existing:
        write_recording(out, plan, recording_id="old")
        before = out.read_bytes()
    real = recording._log_search

    def boom(wr, pa):                       # fail after most of the data is logged
        real(wr, pa)
        wr.rec.flush()
        raise exc

    monkeypatch.setattr(recording, "_log_search", boom)
    with pytest.raises(type(exc)):
        write_recording(out, plan, recording_id="new")
    assert sorted(os.listdir(tmp_path)) == (["run.rrd"] if existing else [])
    if existing:
        assert out.read_bytes() == before
        assert RrdReader(out).recordings()[0].recording_id == "old"


def _bad(plan, mutate):
    p = {k: (dict(v) if isinstance(v, dict) else v) for k, v in plan.items()}
    p["segments"] = [{**s, "history": dict(s["history"])} for s in p["segments"]]
    mutate(p)
    return p


def _hist(p, i=0):
    return p["segments"][i]["history"]


@pytest.mark.parametrize("mutate, match", [
    (lambda p: p["samples"].pop("mu"), r"^plan\.samples: missing key 'mu'$"),
    (lambda p: p["samples"].pop("bases"), r"^plan\.samples: missing key\(s\) 'bases'$"),
    (lambda p: p["samples"].update(mu=p["samples"]["mu"][:-1] + [float("nan")]),
     r"^plan\.samples\.mu: every value must be finite"),
    (lambda p: p["samples"].update(platform=p["samples"]["platform"][:-3]),
     r"^plan\.samples\.platform: expected shape \(400, 3\), got \(397, 3\)$"),
    (lambda p: p["samples"].update(bases=np.zeros((400, 3, 3))),
     r"^plan\.samples\.bases: expected shape \(400, 4, 3\), got \(400, 3, 3\)$"),
    (lambda p: p["samples"].update(segment=[0.5] * 400), r"^plan\.samples\.segment: expected integer"),
    (lambda p: p.update(tasks=["pick"]), r"^plan\.tasks: expected 3 entries"),
    (lambda p: p.update(obstacles=[{"center": [1, 1], "radius": -1.0}]),
     r"^plan\.obstacles\[0\]: radius and height must be > 0$"),
    (lambda p: p.update(floor={"bounds": [0, 0, -1, 5]}), r"^plan\.floor\.bounds: expected xmin < xmax"),
    (lambda p: p.update(robot={"base_radius": -2.0}), "base_radius"),
    (lambda p: _hist(p).update(kind="astar"), r"^plan\.segments\[0\]\.history\.kind: expected 'greedy' or 'ompl'"),
    (lambda p: _hist(p, 1).update(bases=_hist(p, 1)["bases"][:-1]),
     r"^plan\.segments\[1\]\.history\.bases: expected shape \(\d+, 4, 3\)"),
    (lambda p: _hist(p).update(step_sizes=[[0.1, 0.1, 0.1]] * len(_hist(p)["mu"])),
     r"^plan\.segments\[0\]\.history\.step_sizes: expected shape \(\d+, 4\)"),
], ids=["no-mu", "no-bases", "nan-mu", "short-platform", "bases-shape", "segment-float", "tasks", "obstacle",
        "floor", "robot", "history-kind", "history-bases", "history-steps"])
def test_bad_plan_raises_input_error_and_writes_nothing(tmp_path, data, mutate, match):
    bad = _bad(data, mutate)
    with pytest.raises(InputError, match=match):
        write_recording(tmp_path / "x.rrd", bad)
    assert os.listdir(tmp_path) == []
    with pytest.raises(InputError, match=match):          # the same check as reading the mapping
        Plan.from_dict(bad)


def test_candidates_may_have_one_entry_per_iteration(tmp_path, data):
    """K lists (one per iteration) are shown at iteration k; K - 1 (one per step) at k + 1."""
    p = {**data, "segments": [dict(s) for s in data["segments"]]}
    for s in p["segments"]:
        h = dict(s["history"])
        h["candidates"] = h["candidates"][:1] + h["candidates"]      # K lists
        s["history"] = h
    r = RrdReader(write_recording(tmp_path / "k.rrd", p))
    idx, _ = temporal(r, "/world/search/candidates", "Points3D:positions", "iteration")
    n_its = sum(len(s["history"]["mu"]) for s in p["segments"])
    np.testing.assert_array_equal(idx, np.arange(n_its))
    for s in p["segments"]:
        s["history"]["candidates"] = s["history"]["candidates"][:3]
    k = len(p["segments"][0]["history"]["mu"])
    with pytest.raises(InputError, match=rf"^plan\.segments\[0\]\.history\.candidates: expected {k - 1} \(or {k}\) "
                                         rf"search steps for {k} iterations, got 3$"):
        write_recording(tmp_path / "bad.rrd", p)
    assert sorted(os.listdir(tmp_path)) == ["k.rrd"]


def test_numpy_plan_gives_the_same_recording_content(tmp_path, data):
    arr = {**data, "samples": {k: np.asarray(v) for k, v in data["samples"].items()},
           "waypoints": np.asarray(data["waypoints"])}
    r = RrdReader(write_recording(tmp_path / "np.rrd", arr, recording_id="np"))
    _, rows = temporal(r, "/plots/mu", "Scalars:scalars", "sample")
    np.testing.assert_array_equal([x[0] for x in rows], data["samples"]["mu"])


def test_output_file_mode_follows_the_umask(tmp_path, plan):
    old = os.umask(0o022)
    try:
        out = write_recording(tmp_path / "m.rrd", plan)
    finally:
        os.umask(old)
    assert out.stat().st_mode & 0o777 == 0o644


def test_bad_output_path_raises_input_error(tmp_path, plan):
    with pytest.raises(InputError, match=r"end in \.rrd"):
        write_recording(tmp_path / "x.json", plan)
    with pytest.raises(InputError, match="does not exist"):
        write_recording(tmp_path / "missing" / "x.rrd", plan)
    with pytest.raises(InputError, match="plan: expected a dict"):
        write_recording(tmp_path / "x.rrd", [1, 2])
    with pytest.raises(InputError, match="recording_id"):
        write_recording(tmp_path / "x.rrd", plan, recording_id="")
    assert os.listdir(tmp_path) == []


# ----------------------------------------------------------------------------------- replay
@pytest.fixture()
def no_spawn(monkeypatch):
    calls = []

    def fake_run(cmd):
        calls.append(list(cmd))
        return 0

    monkeypatch.setattr(recording, "_run", fake_run)
    return calls


def test_replay_without_display_returns_2_and_suggests_web(rrd, monkeypatch, capsys, no_spawn):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(recording.sys, "platform", "linux")
    assert replay(rrd.path) == 2
    err = capsys.readouterr().err
    assert "--web" in err and "DISPLAY" in err
    assert no_spawn == []


def test_replay_web_binds_localhost_only_and_prints_the_address(rrd, monkeypatch, capsys, no_spawn):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.setattr(recording, "viewer_executable", lambda: "/opt/venv/bin/rerun")
    assert replay(rrd.path, web=True, port=9191) == 0
    (cmd,) = no_spawn
    assert cmd[:2] == ["/opt/venv/bin/rerun", str(rrd.path)]
    assert "--web-viewer" in cmd
    assert cmd[cmd.index("--bind") + 1] == "127.0.0.1"
    assert cmd[cmd.index("--web-viewer-port") + 1] == "9191"
    assert "0.0.0.0" not in cmd
    assert "http://127.0.0.1:9191" in capsys.readouterr().out


def test_replay_with_display_runs_the_native_viewer(rrd, monkeypatch, no_spawn):
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(recording, "viewer_executable", lambda: "/opt/venv/bin/rerun")
    assert replay(rrd.path) == 0
    assert no_spawn == [["/opt/venv/bin/rerun", str(rrd.path)]]


def test_viewer_executable_prefers_the_one_next_to_python(tmp_path, monkeypatch):
    exe = tmp_path / "rerun"
    exe.write_text("#!/bin/sh\n")
    exe.chmod(0o755)
    monkeypatch.setattr(recording.sys, "executable", str(tmp_path / "python"))
    assert recording.viewer_executable() == str(exe)


def test_replay_rejects_bad_paths_and_ports(tmp_path, rrd, no_spawn):
    with pytest.raises(InputError, match="does not exist"):
        replay(tmp_path / "nope.rrd")
    txt = tmp_path / "plan.json"
    txt.write_text("{}")
    with pytest.raises(InputError, match=r"\.rrd"):
        replay(txt)
    fake = tmp_path / "fake.rrd"
    fake.write_text("not a recording")
    with pytest.raises(InputError, match="not a rerun recording"):
        replay(fake)
    with pytest.raises(InputError, match="is not a file"):
        replay(tmp_path)
    with pytest.raises(InputError, match="port"):
        replay(rrd.path, web=True, port=70000)
    assert no_spawn == []


# ----------------------------------------------------------------------------------- progress bar
class FakeTTY(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_draws_on_a_tty():
    out = FakeTTY()
    with ProgressBar(10, label="greedy", stream=out, width=10, min_interval=0.0) as bar:
        for k in range(1, 11):
            bar(k)
    text = out.getvalue()
    assert text.endswith("\rgreedy [##########] 10/10 100%\n")
    assert "\rgreedy [#####.....] 5/10  50%" in text


def test_progress_bar_is_throttled():
    out = FakeTTY()
    now = [0.0]
    bar = ProgressBar(1000, stream=out, min_interval=1.0, clock=lambda: now[0])
    for k in range(1000):
        bar.update()
    now[0] = 5.0
    bar.close()
    assert out.getvalue().count("\r") == 2              # the first draw and the final one


@pytest.mark.parametrize("stream, enabled", [(io.StringIO(), True), (FakeTTY(), False)])
def test_progress_bar_is_silent_off_a_tty_or_when_disabled(stream, enabled):
    bar = progress_bar(5, label="x", enabled=enabled, stream=stream)
    bar(3)
    bar.close()
    assert stream.getvalue() == ""


def test_progress_bar_rejects_a_bad_total():
    with pytest.raises(InputError, match="total"):
        progress_bar(-1, label="x", enabled=True)
