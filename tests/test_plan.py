"""The typed plan (mcdpr_ompl.plan): the only reader and writer of ``mcdpr-plan/1``.

Plans of ``scenes/open_floor.toml`` by both planners (greedy; OMPL RRTConnect with a small
iteration budget), and synthetic plan-format dicts (``plan_factory``). Expected values are
computed here from the arrays (path lengths, µ statistics, sample ranges) or taken from the data
the test wrote itself, never from the code's own output.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from plan_factory import OBSTACLES, TASKS, make_plan  # noqa: E402

import mcdpr_ompl  # noqa: E402
from mcdpr_ompl import planfile  # noqa: E402
from mcdpr_ompl.errors import InputError, PlanFileError  # noqa: E402
from mcdpr_ompl.options import PlanOptions  # noqa: E402
from mcdpr_ompl.pipeline import plan_scene  # noqa: E402
from mcdpr_ompl.plan import (  # noqa: E402
    FORMAT,
    GreedyHistory,
    OmplHistory,
    Plan,
    PlanStats,
    Samples,
    SegmentRecord,
    as_plan,
    plan_to_json,
    read_plan,
    write_plan,
)
from mcdpr_ompl.robot import Robot  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OPEN_FLOOR = ROOT / "scenes" / "open_floor.toml"
OMPL_OPTS = {"planner": "RRTConnect", "iterations": 300, "time_limit": 10.0, "direct": False}


@pytest.fixture(scope="module")
def greedy_plan():
    # the raw first-solution planner output: the counts below
    return plan_scene(OPEN_FLOOR, PlanOptions(seed=0, timings=False, margin={"enabled": False}, optimise={"enabled": False},
                                              clearance=0.0))


@pytest.fixture(scope="module")
def ompl_plan():
    return plan_scene(OPEN_FLOOR, PlanOptions(planner="ompl", ompl=OMPL_OPTS, seed=0, timings=False))


@pytest.fixture(params=["greedy", "ompl"])
def any_plan(request, greedy_plan, ompl_plan):
    return {"greedy": greedy_plan, "ompl": ompl_plan}[request.param]


def _legacy_json(plan: Plan) -> str:
    """The plan as files were written before the typed plan: no segment "planner", no history "kind"."""
    doc = json.loads(plan.to_json())
    for seg in doc["segments"]:
        del seg["planner"]
        if "history" in seg:
            del seg["history"]["kind"]
    return json.dumps(doc, indent=1)


def _assert_same_arrays(a: Plan, b: Plan) -> None:
    for name in ("t", "segment", "bases", "platform", "mu"):
        x, y = getattr(a.samples, name), getattr(b.samples, name)
        assert x.dtype.kind == y.dtype.kind, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    np.testing.assert_array_equal(a.bounds, b.bounds)
    np.testing.assert_array_equal(a.stats.base_path_length, b.stats.base_path_length)
    assert len(a.segments) == len(b.segments)
    for ra, rb in zip(a.segments, b.segments):
        assert type(ra.history) is type(rb.history)
        if isinstance(ra.history, GreedyHistory):
            for name in ("mu", "bases", "step_sizes"):
                np.testing.assert_array_equal(getattr(ra.history, name), getattr(rb.history, name), err_msg=name)
            assert len(ra.history.candidates) == len(rb.history.candidates)
            for ca, cb in zip(ra.history.candidates, rb.history.candidates):
                for pa, pb in zip(ca, cb):
                    np.testing.assert_array_equal(pa, pb)
        else:
            np.testing.assert_array_equal(ra.history.tree_edges, rb.history.tree_edges)


# ------------------------------------------------------------------------------ the planned plans
def test_plan_scene_returns_a_plan_consistent_with_its_samples(any_plan):
    """Statistics and segment records agree with values computed here from the samples."""
    p = any_plan
    s = p.samples
    n = len(s)
    assert isinstance(p, Plan) and isinstance(s, Samples) and isinstance(p.stats, PlanStats)
    assert n == p.n_samples == p.stats.n_samples == s.mu.shape[0] > 2
    assert s.t.shape == (n,) and s.segment.shape == (n,) and s.bases.shape == (n, 4, 3)
    assert s.platform.shape == (n, 3) and s.segment.dtype.kind == "i"
    np.testing.assert_array_equal(s.t, np.arange(n))                     # untimed: the sample index
    assert p.stats.timed is False and p.timed is False and p.stats.success and p.stats.validated
    assert p.stats.seed == 0 and p.stats.plan_time_s is None and p.stats.stage_time_s is None
    assert p.stats.mu_min == s.mu.min() and p.stats.mu_mean == pytest.approx(s.mu.mean(), rel=1e-12)
    steps = np.linalg.norm(np.diff(s.bases[:, :, :2], axis=0), axis=2)
    np.testing.assert_allclose(p.stats.base_path_length, steps.sum(axis=0), rtol=1e-12)
    assert p.stats.platform_path_length == pytest.approx(np.linalg.norm(np.diff(s.platform, axis=0), axis=1).sum(),
                                                         rel=1e-12)
    # the scene: open_floor.toml has three way-points (pick, via, place), no obstacles, a 6 m x 5 m floor
    assert p.scene == "open-floor"
    np.testing.assert_array_equal(p.waypoints, [[1.5, 1.5, 0.8], [3.0, 2.5, 0.9], [4.5, 3.5, 0.75]])
    assert p.tasks == ("pick", "via", "place")
    np.testing.assert_array_equal(p.bounds, [0.0, 0.0, 6.0, 5.0])
    assert p.obstacles == () and p.obstacle_centers.shape == (0, 2)
    assert isinstance(p.robot, Robot) and p.robot == Robot()
    # the platform passes through every way-point at a segment boundary
    for w, wp in enumerate(p.waypoints):
        assert np.linalg.norm(s.platform - wp, axis=1).min() < 1e-9, w
    # segment records: one per way-point pair, their sample ranges tile the samples
    assert [(r.index, r.to) for r in p.segments] == [(0, 1), (1, 2)]
    assert p.segments[0].sample_start == 0 and p.segments[-1].sample_stop == n
    for a, b in zip(p.segments, p.segments[1:]):
        assert a.sample_stop == b.sample_start
    for r in p.segments:
        assert isinstance(r, SegmentRecord) and r.time_s is None        # timings=False
        rows = slice(r.sample_start, r.sample_stop)
        assert np.all(s.segment[rows] == r.index)
        assert r.mu_min == pytest.approx(s.mu[rows].min(), rel=1e-9)
        assert r.mu_after == pytest.approx(s.mu[r.sample_stop - 1], rel=1e-9)
        np.testing.assert_allclose(s.platform[r.sample_stop - 1], p.waypoints[r.to], atol=1e-9)
        assert math.isfinite(r.mu_before)


@pytest.mark.parametrize("which, label, kind, history_type", [
    ("greedy", "greedy", "greedy", GreedyHistory),
    ("ompl", "ompl:RRTConnect", "ompl", OmplHistory),
])
def test_every_segment_record_names_its_planner(greedy_plan, ompl_plan, which, label, kind, history_type):
    p = {"greedy": greedy_plan, "ompl": ompl_plan}[which]
    assert p.planner == label
    for r in p.segments:
        assert r.planner == label and r.kind == kind
        assert type(r.history) is history_type and r.history.kind == kind
    doc = json.loads(p.to_json())
    assert doc["planner"] == label
    assert [seg["planner"] for seg in doc["segments"]] == [label] * len(p.segments)
    assert [seg["history"]["kind"] for seg in doc["segments"]] == [kind] * len(p.segments)


def test_greedy_histories_hold_the_search(greedy_plan):
    for r in greedy_plan.segments:
        h = r.history
        k = h.mu.shape[0]
        assert k >= 2
        assert h.bases.shape == (k, 4, 3) and h.step_sizes.shape == (k, 4)
        assert len(h.candidates) in (k - 1, k)
        assert h.first_candidate_iteration == k - len(h.candidates)
        for per_base in h.candidates:
            assert len(per_base) == 4 and all(c.ndim == 2 and c.shape[1] == 2 for c in per_base)
        assert np.isfinite(h.mu).all() and (h.step_sizes > 0.0).all()
        assert h.step_reductions >= 0 and h.refinements >= 0


def test_ompl_histories_hold_the_search(ompl_plan):
    for r in ompl_plan.segments:
        h = r.history
        assert h.planner == "RRTConnect"
        assert h.sub_problems >= 1 and h.iterations == r.iterations and h.tree_states >= 2
        assert h.tree_edges.ndim == 3 and h.tree_edges.shape[1:] == (2, 3) and h.tree_edges.shape[0] > 0
        assert h.solve_time_s is None and h.time_to_first_solution_s is None      # timings=False
        assert math.isfinite(h.mu_min) and h.n_states >= 2


# ------------------------------------------------------------------------------------ round trip
def test_round_trip_gives_the_same_bytes_and_arrays(any_plan, tmp_path):
    text = any_plan.to_json()
    assert any_plan.to_json() == text                                    # deterministic
    back = Plan.from_json(text)
    assert back.to_json() == text
    _assert_same_arrays(any_plan, back)
    # the file form
    path = any_plan.write(tmp_path / "p.json")
    assert path == tmp_path / "p.json"
    assert path.read_bytes() == text.encode("utf-8")
    again = Plan.read(path)
    assert again.to_json() == text
    _assert_same_arrays(any_plan, again)
    # and a second generation
    assert Plan.from_json(again.to_json()).to_json() == text


def test_json_is_plain_data_and_to_dict_holds_numpy_arrays(any_plan):
    text = any_plan.to_json()
    doc = json.loads(text)
    assert json.loads(json.dumps(doc)) == doc
    assert doc["format"] == FORMAT == "mcdpr-plan/1"
    assert set(doc) >= {"format", "scene", "planner", "robot", "waypoints", "tasks", "floor", "obstacles", "samples",
                        "segments", "stats"}
    s = any_plan.samples
    n = len(s)
    # the file holds exactly the arrays (floats round-trip through repr)
    np.testing.assert_array_equal(np.array(doc["samples"]["bases"]), s.bases)
    np.testing.assert_array_equal(np.array(doc["samples"]["mu"]), s.mu)
    assert doc["samples"]["segment"] == s.segment.tolist() and all(type(v) is int for v in doc["samples"]["segment"])
    assert doc["stats"]["n_samples"] == n and doc["stats"]["mu_min"] == s.mu.min()
    assert doc["tasks"] == ["pick", "via", "place"] and doc["floor"] == {"bounds": [0.0, 0.0, 6.0, 5.0]}
    assert doc["robot"] == Robot().to_dict()
    d = any_plan.to_dict()
    assert d["format"] == FORMAT
    for name, shape in (("t", (n,)), ("segment", (n,)), ("bases", (n, 4, 3)), ("platform", (n, 3)), ("mu", (n,))):
        assert isinstance(d["samples"][name], np.ndarray) and d["samples"][name].shape == shape, name
    assert isinstance(d["waypoints"], np.ndarray) and d["waypoints"].shape == (3, 3)
    assert isinstance(d["stats"]["base_path_length"], np.ndarray)
    hist = d["segments"][0]["history"]
    if hist["kind"] == "greedy":
        assert isinstance(hist["mu"], np.ndarray) and isinstance(hist["bases"], np.ndarray)
    else:
        assert isinstance(hist["tree_edges"], np.ndarray)
    # the mapping reads back to the same plan
    assert Plan.from_dict(d).to_json() == text


def test_non_finite_values_are_written_as_null(greedy_plan):
    rec = greedy_plan.segments[0]
    p = Plan.from_dict({**greedy_plan.to_dict(),
                        "segments": [{**rec.to_dict(), "mu_before": float("nan")}]})
    assert math.isnan(p.segments[0].mu_before)
    doc = json.loads(p.to_json())                    # strict JSON: no NaN literal
    assert doc["segments"][0]["mu_before"] is None
    assert "NaN" not in p.to_json()
    assert math.isnan(Plan.from_json(p.to_json()).segments[0].mu_before)


# ------------------------------------------------------------------------------------ old files
@pytest.mark.parametrize("which, label, history_type", [
    ("greedy", "greedy", GreedyHistory),
    ("ompl", "ompl:RRTConnect", OmplHistory),
])
def test_an_old_format_file_reads_with_the_plan_level_planner(greedy_plan, ompl_plan, tmp_path, which, label,
                                                              history_type):
    p = {"greedy": greedy_plan, "ompl": ompl_plan}[which]
    path = tmp_path / "old.json"
    path.write_text(_legacy_json(p))
    raw = json.loads(path.read_text())
    assert all("planner" not in s and "kind" not in s["history"] for s in raw["segments"])
    old = Plan.read(path)
    assert [r.planner for r in old.segments] == [label] * len(p.segments)
    assert all(type(r.history) is history_type for r in old.segments)
    assert not any("kind" in r.history.extra or "planner" in r.details for r in old.segments)
    _assert_same_arrays(p, old)
    # read once, it is the new format: the same bytes as the plan written now
    assert old.to_json() == p.to_json()


def test_a_legacy_dict_types_its_histories_from_the_plan_planner():
    for history, planner, history_type in (("greedy", "greedy", GreedyHistory), ("ompl", "ompl:RRTstar", OmplHistory)):
        data = make_plan(60, seed=2, history=history, legacy=True)
        p = Plan.from_dict(data)
        assert p.planner == planner
        assert [r.planner for r in p.segments] == [planner, planner]
        assert all(type(r.history) is history_type for r in p.segments)
        new = Plan.from_dict(make_plan(60, seed=2, history=history))
        assert p.to_json() == new.to_json()


def test_histories_are_typed_by_the_record_not_by_their_content():
    """A record's "kind" (or its segment's planner) decides the history type, whatever keys the
    history holds and whatever the plan-level planner says."""
    data = make_plan(60, seed=1)                                   # plan-level planner "greedy"
    greedy_hist = data["segments"][0]["history"]
    ompl_hist = make_plan(60, seed=1, history="ompl")["segments"][0]["history"]
    segs = [
        # the segment's own planner, no kind: OMPL although the plan says greedy
        {**data["segments"][0], "planner": "ompl:RRTConnect",
         "history": {k: v for k, v in ompl_hist.items() if k != "kind"}},
        # kind "ompl" on a history that has a "mu" list (which a guess would call greedy)
        {**data["segments"][1], "planner": "ompl:RRTConnect",
         "history": {"kind": "ompl", "mu": [1.0, 2.0], "iterations": 7}},
    ]
    p = Plan.from_dict({**data, "segments": segs})
    assert [r.planner for r in p.segments] == ["ompl:RRTConnect", "ompl:RRTConnect"]
    assert [r.kind for r in p.segments] == ["ompl", "ompl"]
    assert type(p.segments[0].history) is OmplHistory
    np.testing.assert_array_equal(p.segments[0].history.tree_edges, np.array(ompl_hist["tree_edges"]))
    h = p.segments[1].history
    assert type(h) is OmplHistory and h.iterations == 7 and h.extra == {"mu": [1.0, 2.0]}
    # and the other way: kind "greedy" in an OMPL plan
    odata = make_plan(60, seed=1, history="ompl")
    segs = [{**odata["segments"][0], "planner": "greedy", "history": greedy_hist}, odata["segments"][1]]
    p = Plan.from_dict({**odata, "segments": segs})
    assert [type(r.history) for r in p.segments] == [GreedyHistory, OmplHistory]
    assert [r.planner for r in p.segments] == ["greedy", "ompl:RRTstar"]
    np.testing.assert_array_equal(p.segments[0].history.mu, greedy_hist["mu"])
    with pytest.raises(InputError, match=r"^plan\.segments\[0\]\.history\.kind: expected 'greedy' or 'ompl', "
                                         r"got 'rrt'$"):
        Plan.from_dict({**data, "segments": [{**data["segments"][0], "history": {**greedy_hist, "kind": "rrt"}}]})


def test_a_history_of_unknown_origin_is_told_apart_by_its_keys():
    """No kind, no segment planner, no plan planner: a µ per iteration means the greedy search."""
    data = make_plan(60, seed=1, legacy=True)
    ompl = make_plan(60, seed=1, history="ompl", legacy=True)["segments"][0]["history"]
    segs = [data["segments"][0], {**data["segments"][1], "history": ompl}]
    p = Plan.from_dict({**data, "planner": "", "segments": segs})
    assert [type(r.history) for r in p.segments] == [GreedyHistory, OmplHistory]


# ------------------------------------------------------------------------------- unknown keys
def test_unknown_keys_survive_a_round_trip(greedy_plan):
    doc = json.loads(greedy_plan.to_json())
    doc["x_tool"] = {"name": "notebook", "values": [1, 2.5, None]}
    doc["stats"]["x_energy_J"] = 12.5
    doc["segments"][1]["x_comment"] = "replanned by hand"
    doc["segments"][0]["history"]["x_trace"] = [3, 1, 4]
    p = Plan.from_json(json.dumps(doc))
    assert p.extra == {"x_tool": {"name": "notebook", "values": [1, 2.5, None]}}
    assert p.stats.extra == {"x_energy_J": 12.5}
    assert p.segments[1].details["x_comment"] == "replanned by hand" and "x_comment" not in p.segments[0].details
    assert p.segments[0].history.extra == {"x_trace": [3, 1, 4]}
    back = json.loads(p.to_json())
    assert back["x_tool"] == doc["x_tool"]
    assert back["stats"]["x_energy_J"] == 12.5
    assert back["segments"][1]["x_comment"] == "replanned by hand"
    assert back["segments"][0]["history"]["x_trace"] == [3, 1, 4]
    assert back == doc                                             # nothing else changed either
    assert Plan.from_json(p.to_json()).to_json() == p.to_json()
    # the planner's own segment statistics are kept as details too
    for key in ("attempt", "params", "spans", "smoothed_spans", "smoothing_repairs"):
        assert back["segments"][0][key] == doc["segments"][0][key], key
        assert key in p.segments[0].details


# ------------------------------------------------------------------------------------ read errors
def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text) if isinstance(text, str) else path.write_bytes(text)
    return path


def _doc(plan):
    return json.loads(plan.to_json())


READ_ERRORS = [
    ("missing", "no such plan file"),
    ("directory", "cannot read"),
    ("binary", "not a UTF-8 text file"),
    ("not-json", r"not valid JSON \(Expecting value at line 1\)"),
    ("truncated", r"not valid JSON \(.* at line \d+\)"),
    ("array", "a plan must be a JSON object"),
    ("format", r"format: expected 'mcdpr-plan/1', got 'mcdpr-plan/0'"),
    ("no-format", r"format: expected 'mcdpr-plan/1', got None"),
    ("missing-keys", r"missing key\(s\) robot, stats"),
    ("samples-not-object", "samples: must be an object"),
    ("samples-missing-t", r"samples: missing key\(s\) t, mu"),
    ("bases-shape", r"plan\.samples\.bases: expected shape \({n}, 4, 3\), got \({n1}, 4, 3\)"),
    ("platform-shape", r"plan\.samples\.platform: expected shape \({n}, 3\), got \({n}, 2\)"),
    ("mu-nan", r"plan\.samples\.mu: every value must be finite"),
    ("tasks", r"plan\.tasks: expected 3 entries \(one per way-point\)"),
    ("robot", r"robot\.base_radius: must be > 0"),
    ("history-shape", r"plan\.segments\[1\]\.history\.bases: expected shape \({h}, 4, 3\), got \({h1}, 4, 3\)"),
]


@pytest.mark.parametrize("case, message", READ_ERRORS, ids=[c for c, _ in READ_ERRORS])
def test_read_errors_are_plan_file_errors_naming_the_path(tmp_path, greedy_plan, case, message):
    text = greedy_plan.to_json()
    doc = _doc(greedy_plan)
    n = len(greedy_plan.samples)
    h = greedy_plan.segments[1].history.mu.shape[0]
    assert n > 100 and h > 2                                     # the counts the messages name
    message = message.replace("{n}", str(n)).replace("{n1}", str(n - 1))
    message = message.replace("{h}", str(h)).replace("{h1}", str(h - 1))
    if case == "missing":
        path = tmp_path / "nope.json"
    elif case == "directory":
        path = tmp_path / "dir.json"
        path.mkdir()
    elif case == "binary":
        path = _write(tmp_path, "p.json", b"\xff\xfe\x00{")
    elif case == "not-json":
        path = _write(tmp_path, "p.json", "plan = 1\n")
    elif case == "truncated":
        path = _write(tmp_path, "p.json", text[: len(text) // 2])
    elif case == "array":
        path = _write(tmp_path, "p.json", "[1, 2]")
    else:
        if case == "format":
            doc["format"] = "mcdpr-plan/0"
        elif case == "no-format":
            del doc["format"]
        elif case == "missing-keys":
            del doc["stats"], doc["robot"]
        elif case == "samples-not-object":
            doc["samples"] = [1, 2]
        elif case == "samples-missing-t":
            del doc["samples"]["t"], doc["samples"]["mu"]
        elif case == "bases-shape":
            doc["samples"]["bases"] = doc["samples"]["bases"][:-1]
        elif case == "platform-shape":
            doc["samples"]["platform"] = [row[:2] for row in doc["samples"]["platform"]]
        elif case == "mu-nan":
            doc["samples"]["mu"][5] = float("nan")               # json writes the NaN literal
        elif case == "tasks":
            doc["tasks"] = ["pick"]
        elif case == "robot":
            doc["robot"]["base_radius"] = -0.1
        elif case == "history-shape":
            doc["segments"][1]["history"]["bases"] = doc["segments"][1]["history"]["bases"][1:]
        path = _write(tmp_path, "p.json", json.dumps(doc))
    with pytest.raises(PlanFileError) as err:
        Plan.read(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: "), msg
    assert re.search(message, msg), msg
    assert isinstance(err.value, InputError)                 # exit status 2
    with pytest.raises(PlanFileError, match=re.escape(str(path))):
        read_plan(path)


def test_from_json_names_its_source():
    with pytest.raises(PlanFileError, match=r"^my-notebook: not valid JSON"):
        Plan.from_json("{", source="my-notebook")
    with pytest.raises(PlanFileError, match=r"^plan: a plan must be a JSON object$"):
        Plan.from_json("3")


def test_from_dict_checks_what_is_there_and_names_the_key(greedy_plan):
    d = greedy_plan.to_dict()
    n = len(greedy_plan.samples)
    with pytest.raises(InputError, match=r"^plan: expected a dict, got list$"):
        Plan.from_dict([1])
    with pytest.raises(InputError, match=r"^plan\.samples\.segment: expected integer segment indices$"):
        Plan.from_dict({**d, "samples": {**d["samples"], "segment": d["samples"]["segment"] + 0.5}})
    with pytest.raises(InputError, match=rf"^plan\.samples\.t: expected shape \({n},?\), got \({n - 1},\)$"):
        Plan.from_dict({**d, "samples": {**d["samples"], "t": d["samples"]["t"][1:]}})
    with pytest.raises(InputError, match=r"^plan\.obstacles\[0\]: radius and height must be > 0$"):
        Plan.from_dict({**d, "obstacles": [{"center": [1.0, 1.0], "radius": 0.5, "height": 0.0}]})
    with pytest.raises(InputError, match=r"^plan\.floor\.bounds: expected xmin < xmax and ymin < ymax$"):
        Plan.from_dict({**d, "floor": {"bounds": [0.0, 5.0, 6.0, 5.0]}})
    with pytest.raises(InputError, match=r"^plan\.segments must be a list of mappings$"):
        Plan.from_dict({**d, "segments": "none"})
    # lenient about what a plan must hold: no robot is MoPICK's, no samples are none
    p = Plan.from_dict({k: v for k, v in d.items() if k not in ("robot", "samples")})
    assert p.robot == Robot() and len(p.samples) == 0 and p.samples.bases.shape == (0, 4, 3)
    # samples without t and segment: the sample index and segment 0
    s = Samples.from_dict({"bases": d["samples"]["bases"], "platform": d["samples"]["platform"],
                           "mu": d["samples"]["mu"]})
    np.testing.assert_array_equal(s.t, np.arange(n))
    np.testing.assert_array_equal(s.segment, np.zeros(n))
    assert s.segment.dtype.kind == "i"


# ------------------------------------------------------------------------------------ atomic write
@pytest.mark.parametrize("exc", [OSError("disk full"), KeyboardInterrupt()])
@pytest.mark.parametrize("where", ["fsync", "replace"])
def test_write_is_atomic(tmp_path, greedy_plan, ompl_plan, monkeypatch, exc, where):
    out = tmp_path / "plan.json"
    assert greedy_plan.write(out) == out
    assert os.listdir(tmp_path) == ["plan.json"]                 # no temporary file left
    before = out.read_bytes()
    assert before == greedy_plan.to_json().encode()

    def boom(*args, **kwargs):
        raise exc

    monkeypatch.setattr(planfile.os, where, boom)
    with pytest.raises(type(exc)):
        ompl_plan.write(out)
    with pytest.raises(type(exc)):
        ompl_plan.write(tmp_path / "new.json")
    assert os.listdir(tmp_path) == ["plan.json"]                 # no temporary file, no new file
    assert out.read_bytes() == before                            # the existing file untouched
    monkeypatch.undo()
    ompl_plan.write(out)
    assert Plan.read(out).to_json() == ompl_plan.to_json()
    assert os.listdir(tmp_path) == ["plan.json"]


def test_write_into_a_missing_folder_is_a_plan_file_error(tmp_path, greedy_plan):
    with pytest.raises(PlanFileError, match="does not exist"):
        greedy_plan.write(tmp_path / "missing" / "p.json")
    assert os.listdir(tmp_path) == []


# ------------------------------------------------------------------------------------ with_samples
def test_with_samples_changes_the_samples_and_stats_of_a_copy(greedy_plan):
    p = greedy_plan
    s = p.samples
    n = len(s)
    seconds = 0.1 * np.arange(n) ** 1.1
    timed_samples = Samples(seconds, s.segment, s.bases, s.platform, s.mu)
    before = p.to_json()
    q = p.with_samples(timed_samples, timed=True, duration_s=float(seconds[-1]), dwell_s=0.0)
    assert q is not p and q.samples is timed_samples
    np.testing.assert_array_equal(q.samples.t, seconds)
    assert q.stats.timed is True and q.timed
    assert q.stats.extra == {"duration_s": float(seconds[-1]), "dwell_s": 0.0}
    # everything else is the plan's
    assert q.stats.mu_min == p.stats.mu_min and q.stats.n_samples == n and q.stats.seed == 0
    assert q.segments == p.segments and q.scene == p.scene and q.planner == p.planner
    # the original is untouched
    assert p.to_json() == before and p.stats.timed is False and p.stats.extra == {}
    np.testing.assert_array_equal(p.samples.t, np.arange(n))
    # and the copy writes and reads back with its seconds
    back = Plan.from_json(q.to_json())
    np.testing.assert_array_equal(back.samples.t, seconds)
    assert back.stats.timed is True and back.stats.extra["duration_s"] == float(seconds[-1])
    # extra statistics accumulate over copies
    r = q.with_samples(q.samples, stop_samples=[0, n - 1])
    assert r.stats.extra == {"duration_s": float(seconds[-1]), "dwell_s": 0.0, "stop_samples": [0, n - 1]}
    assert q.stats.extra == {"duration_s": float(seconds[-1]), "dwell_s": 0.0}
    # a failed plan: no samples
    f = p.with_samples(Samples.empty(), success=False)
    assert len(f.samples) == 0 and f.n_samples == 0 and f.stats.n_samples == 0 and f.stats.success is False
    doc = json.loads(f.to_json())
    assert doc["samples"] == {"t": [], "segment": [], "bases": [], "platform": [], "mu": []}
    g = Plan.from_json(f.to_json())
    assert len(g.samples) == 0 and g.samples.bases.shape == (0, 4, 3) and g.stats.success is False


# --------------------------------------------------------------------------------------- as_plan
def test_as_plan_and_the_module_functions(greedy_plan, tmp_path):
    p = greedy_plan
    assert as_plan(p) is p
    text = p.to_json()
    from_arrays = as_plan(p.to_dict())
    from_json = as_plan(json.loads(text))
    assert isinstance(from_arrays, Plan) and from_arrays is not p
    assert from_arrays.to_json() == from_json.to_json() == text
    with pytest.raises(InputError, match=r"^plan: expected a Plan or a plan-format mapping, got the path 'plan\.json'"):
        as_plan("plan.json")
    with pytest.raises(InputError, match=r"^plan: expected a dict, got int$"):
        as_plan(3)
    # read_plan / write_plan / plan_to_json: the Plan's methods, for a Plan or a mapping
    assert plan_to_json(p) == plan_to_json(json.loads(text)) == text
    out = write_plan(tmp_path / "a.json", json.loads(text))
    assert out == tmp_path / "a.json" and out.read_text() == text
    assert write_plan(tmp_path / "b.json", p).read_text() == text
    assert read_plan(out).to_json() == text
    assert mcdpr_ompl.read_plan is read_plan and mcdpr_ompl.write_plan is write_plan


# ----------------------------------------------------------------------------- a synthetic plan
def test_views_of_a_plan_with_obstacles():
    data = make_plan(80, seed=0)
    p = Plan.from_dict(data)
    assert p.obstacle_names == tuple(o["name"] for o in OBSTACLES)
    np.testing.assert_array_equal(p.obstacle_centers, [o["center"] for o in OBSTACLES])
    np.testing.assert_array_equal(p.obstacle_radii, [o["radius"] for o in OBSTACLES])
    np.testing.assert_array_equal(p.obstacle_heights, [o["height"] for o in OBSTACLES])
    assert p.tasks == TASKS
    np.testing.assert_array_equal(p.floor_bounds(), data["floor"]["bounds"])
    # without a floor: 1 m around the data
    q = Plan.from_dict({k: v for k, v in data.items() if k != "floor"})
    assert q.bounds is None and "floor" not in json.loads(q.to_json())
    xy = np.concatenate([np.array(data["samples"]["bases"])[:, :, :2].reshape(-1, 2),
                         np.array(data["samples"]["platform"])[:, :2], np.array(data["waypoints"])[:, :2],
                         np.array([o["center"] for o in OBSTACLES])])
    np.testing.assert_allclose(q.floor_bounds(), [*(xy.min(axis=0) - 1.0), *(xy.max(axis=0) + 1.0)], rtol=0,
                               atol=1e-12)
    # an obstacle without a height stands 2 m tall; without a name it is named by its index
    r = Plan.from_dict({**data, "obstacles": [{"center": [1.0, 2.0], "radius": 0.4}]})
    assert r.obstacles[0].height == 2.0 and r.obstacle_names == ("obstacle-0",)
    # greedy candidates: K - 1 lists are one per search step (shown from iteration 1)
    for seg, rec in zip(data["segments"], p.segments):
        k = len(seg["history"]["mu"])
        assert len(rec.history.candidates) == k - 1 and rec.history.first_candidate_iteration == 1
        assert rec.history.step_reductions == seg["history"]["step_reductions"]
        assert rec.time_s == seg["time_s"]
        np.testing.assert_array_equal(rec.history.candidates[0][2], seg["history"]["candidates"][0][2])
