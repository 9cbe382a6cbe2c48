"""Static plan figure: rendered headless, checked on the pixels and on the drawn data.

The figures are drawn from a typed :class:`~mcdpr_ompl.plan.Plan`; the expected values come from
the plan-format dict it was read from (``plan_factory``). Mappings are still accepted.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from plan_factory import make_plan  # noqa: E402

from mcdpr_ompl import plotting  # noqa: E402
from mcdpr_ompl.errors import InputError  # noqa: E402
from mcdpr_ompl.plan import GreedyHistory, Plan, Samples, as_plan  # noqa: E402
from mcdpr_ompl.plotting import plot_plan  # noqa: E402

# the four base colours of the figure (ColorBrewer Set1), RGB 0..255
SET1 = np.array([[228, 26, 28], [55, 126, 184], [77, 175, 74], [152, 78, 163]])


@pytest.fixture(scope="module")
def data():
    """The plan-format dict (plain JSON data): the oracle."""
    return make_plan(400, seed=0)


@pytest.fixture(scope="module")
def plan(data):
    """The typed plan read from ``data``: what the figures are drawn from."""
    return Plan.from_dict(data)


def _lines(ax):
    return {line.get_label(): np.column_stack([line.get_xdata(), line.get_ydata()]) for line in ax.lines}


@pytest.fixture(scope="module")
def png(plan, tmp_path_factory):
    path = tmp_path_factory.mktemp("fig") / "plan.png"
    assert plot_plan(plan, path, dpi=100) == path
    return path


def test_png_has_the_expected_size_and_is_not_blank(png):
    from matplotlib.image import imread

    img = imread(png)
    assert img.shape[:2] == (550, 1300)                       # 13 x 5.5 in at 100 dpi
    assert png.stat().st_size > 20_000
    rgb = (img[..., :3] * 255).round().astype(np.int64)
    assert rgb.std() > 10.0
    distinct = np.unique(rgb[..., 0] * 65536 + rgb[..., 1] * 256 + rgb[..., 2])
    assert len(distinct) > 50
    # every base path is drawn in its own colour
    for color in SET1:
        close = np.abs(rgb - color).max(axis=2) <= 12
        assert close.sum() > 100, f"base colour {color} hardly present"


def test_top_view_draws_the_plan_paths(data, plan):
    from matplotlib.figure import Figure

    ax = Figure().subplots()
    plotting._draw_top(ax, plan)
    bases = np.array(data["samples"]["bases"])
    platform = np.array(data["samples"]["platform"])
    lines = _lines(ax)
    for j in range(4):
        np.testing.assert_array_equal(lines[f"base {j + 1}"], bases[:, j, :2])
    np.testing.assert_array_equal(lines["platform"], platform[:, :2])
    # obstacles and their inflated footprints: two circles per obstacle (+ footprints of the bases)
    radii = sorted(round(p.get_radius(), 6) for p in ax.patches if hasattr(p, "get_radius"))
    r_base = data["robot"]["base_radius"]
    for ob in data["obstacles"]:
        assert round(ob["radius"], 6) in radii and round(ob["radius"] + r_base, 6) in radii
    # the floor rectangle is the plan's floor
    (floor,) = [p for p in ax.patches if type(p).__name__ == "Rectangle" and p.get_width() > 1.0]
    xmin, ymin, xmax, ymax = data["floor"]["bounds"]
    assert (floor.get_x(), floor.get_y(), floor.get_width(), floor.get_height()) == (xmin, ymin, xmax - xmin,
                                                                                     ymax - ymin)


def test_top_view_of_a_plan_without_floor_spans_its_data(data):
    """No floor in the plan: the drawn floor is the extent of bases, platform, way-points and
    obstacles, 1 m around them."""
    from matplotlib.figure import Figure

    ax = Figure().subplots()
    plotting._draw_top(ax, as_plan({k: v for k, v in data.items() if k != "floor"}))
    xy = np.concatenate([np.array(data["samples"]["bases"])[:, :, :2].reshape(-1, 2),
                         np.array(data["samples"]["platform"])[:, :2], np.array(data["waypoints"])[:, :2],
                         np.array([o["center"] for o in data["obstacles"]])])
    lo, hi = xy.min(axis=0) - 1.0, xy.max(axis=0) + 1.0
    (floor,) = [p for p in ax.patches if type(p).__name__ == "Rectangle" and p.get_width() > 1.0]
    np.testing.assert_allclose([floor.get_x(), floor.get_y(), floor.get_width(), floor.get_height()],
                               [lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1]], rtol=0, atol=1e-12)
    assert (lo[0], hi[0]) != (0.0, 8.0)                 # not the factory's floor


def test_mu_panel_plots_the_history_of_each_segment(data, plan):
    from matplotlib.figure import Figure

    assert all(isinstance(s.history, GreedyHistory) for s in plan.segments)
    ax = Figure().subplots()
    plotting._draw_mu(ax, plan)
    curves = [line for line in ax.lines if line.get_label().startswith("segment")]
    assert len(curves) == len(data["segments"])
    first = 0                       # the segments one after another on one iteration axis
    for line, seg in zip(curves, data["segments"]):
        assert line.get_label() == f"segment {seg['from']}→{seg['to']}"
        np.testing.assert_array_equal(line.get_ydata(), seg["history"]["mu"])
        np.testing.assert_array_equal(line.get_xdata(), first + np.arange(len(seg["history"]["mu"])))
        first += len(seg["history"]["mu"])


@pytest.mark.parametrize("history", ["ompl", "none"])
def test_mu_panel_falls_back_to_the_samples_without_a_greedy_history(history):
    from matplotlib.figure import Figure

    data = make_plan(200, seed=4, history=history)
    ax = Figure().subplots()
    plotting._draw_mu(ax, Plan.from_dict(data))
    curves = [line for line in ax.lines if line.get_label().startswith("segment")]
    mu = np.array(data["samples"]["mu"])
    seg = np.array(data["samples"]["segment"])
    assert len(curves) == 2
    for i, line in enumerate(curves):
        assert line.get_label() == f"segment {i}→{i + 1} (samples)"
        np.testing.assert_array_equal(line.get_ydata(), mu[seg == i])
        np.testing.assert_array_equal(line.get_xdata(), np.flatnonzero(seg == i))   # sample index of the plan


def test_mu_panel_of_a_legacy_plan_dict_reads_the_greedy_history(data):
    """Without the segments' "planner" and the histories' "kind", the plan's planner ("greedy")
    says the histories are greedy ones: the panel shows µ per iteration, as for the new format."""
    from matplotlib.figure import Figure

    legacy = make_plan(400, seed=0, legacy=True)
    assert all("kind" not in s["history"] and "planner" not in s for s in legacy["segments"])
    ax = Figure().subplots()
    plotting._draw_mu(ax, as_plan(legacy))
    curves = [line for line in ax.lines if line.get_label().startswith("segment")]
    assert [line.get_label() for line in curves] == ["segment 0→1", "segment 1→2"]
    for line, seg in zip(curves, data["segments"]):
        np.testing.assert_array_equal(line.get_ydata(), seg["history"]["mu"])


def test_a_plan_and_its_mapping_draw_the_same_figure(tmp_path, data, plan):
    from_plan = plot_plan(plan, tmp_path / "p.png", dpi=40).read_bytes()
    from_dict = plot_plan(data, tmp_path / "d.png", dpi=40).read_bytes()
    from_numpy = plot_plan(plan.to_dict(), tmp_path / "n.png", dpi=40).read_bytes()
    assert from_plan == from_dict == from_numpy
    assert plot_plan(make_plan(400, seed=1), tmp_path / "o.png", dpi=40).read_bytes() != from_plan


def test_svg_output_and_a_plan_without_samples(tmp_path, data, plan):
    out = plot_plan(plan, tmp_path / "plan.svg")
    assert out.read_text()[:200].lstrip().startswith("<?xml")
    failed = {k: v for k, v in data.items() if k != "samples"}
    png = plot_plan(failed, tmp_path / "failed.png", dpi=50)
    assert png.stat().st_size > 5_000
    typed = plot_plan(plan.with_samples(Samples.empty(), success=False), tmp_path / "typed.png", dpi=50)
    assert typed.stat().st_size > 5_000
    from matplotlib.figure import Figure

    ax = Figure().subplots()
    plotting._draw_top(ax, as_plan(failed))
    assert not [line for line in ax.lines if line.get_label().startswith(("base", "platform"))]


def test_interrupted_write_leaves_no_file_and_no_temp(tmp_path, plan, monkeypatch):
    from matplotlib.figure import Figure

    out = tmp_path / "plan.png"
    out.write_bytes(b"old figure")

    def broken_savefig(self, fname, **kw):
        Path(fname).write_bytes(b"partial")
        raise RuntimeError("disk full")

    monkeypatch.setattr(Figure, "savefig", broken_savefig)
    with pytest.raises(RuntimeError, match="disk full"):
        plot_plan(plan, out)
    assert os.listdir(tmp_path) == ["plan.png"]
    assert out.read_bytes() == b"old figure"


def test_output_file_mode_follows_the_umask(tmp_path, plan):
    old = os.umask(0o022)
    try:
        out = plot_plan(plan, tmp_path / "m.png", dpi=30)
    finally:
        os.umask(old)
    assert out.stat().st_mode & 0o777 == 0o644


def test_bad_plan_mapping_raises_input_error_and_writes_nothing(tmp_path, data):
    bad = {**data, "samples": {**data["samples"], "bases": np.zeros((400, 3, 3))}}
    with pytest.raises(InputError, match=r"^plan\.samples\.bases: expected shape \(400, 4, 3\), got \(400, 3, 3\)$"):
        plot_plan(bad, tmp_path / "bad.png")
    with pytest.raises(InputError, match="plan: expected a dict"):
        plot_plan([1, 2], tmp_path / "bad.png")
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("name, dpi, match", [
    ("plan.docx", 150, "unsupported image format"),
    ("missing/plan.png", 150, "does not exist"),
    ("plan.png", 0, "dpi"),
    ("plan.png", float("nan"), "dpi"),
])
def test_bad_arguments_raise_input_error(tmp_path, plan, name, dpi, match):
    with pytest.raises(InputError, match=match):
        plot_plan(plan, tmp_path / name, dpi=dpi)
    assert os.listdir(tmp_path) == []


def test_headless_and_lazy_imports(tmp_path):
    """No display, no MPLBACKEND: importing does not load matplotlib or rerun; plotting never loads pyplot."""
    code = (
        "import sys\n"
        f"sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "import mcdpr_ompl.plotting, mcdpr_ompl.recording\n"
        "lazy = 'matplotlib' not in sys.modules and 'rerun' not in sys.modules\n"
        "from plan_factory import make_plan\n"
        f"mcdpr_ompl.plotting.plot_plan(make_plan(60), {str(tmp_path / 'h.png')!r}, dpi=40)\n"
        "print(lazy, 'matplotlib.pyplot' in sys.modules)\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MPLBACKEND")}
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["True", "False"]
    assert (tmp_path / "h.png").stat().st_size > 1000


# ------------------------------------------------------------------- layout, legends and labels
def _crowded(data):
    """The factory plan with a row of posts 0.6 m apart along the path and way-points 0.35 m
    apart: labels that would collide where they were simply put to the upper right."""
    d = dict(data)
    d["obstacles"] = [{"name": f"post-{k + 1}", "center": [1.0 + 0.6 * k, 2.6], "radius": 0.08, "height": 2.5}
                      for k in range(11)] + [dict(o) for o in data["obstacles"]]
    wps = np.array(data["waypoints"], dtype=float)
    wps[1, :2] = wps[0, :2] + [0.35, 0.1]
    d["waypoints"] = wps.tolist()
    return d


def _mixed(data):
    """The factory plan with its second segment planned by OMPL (as an "auto" planner would)."""
    ompl = make_plan(400, seed=0, history="ompl")
    segs = [dict(s) for s in data["segments"]]
    segs[1] = {**segs[1], "planner": "ompl:RRTstar", "history": ompl["segments"][1]["history"]}
    return {**data, "planner": "auto", "segments": segs}


def _drawn(plan, dpi=100):
    fig = plotting._figure(as_plan(plan), dpi)
    fig.canvas.draw()                         # a real Agg render, after which positions are final
    return fig, fig.canvas.get_renderer()


def _axes(fig, gid):
    found = [ax for ax in fig.get_axes() if ax.get_gid() == gid]
    return found[0] if found else None


def _all_legends(fig):
    out = [ax.get_legend() for ax in fig.get_axes() if ax.get_legend() is not None]
    stack = [fig]
    while stack:
        f = stack.pop()
        out += list(f.legends)
        stack += list(f.subfigs)
    return out


PLANS = {"greedy": lambda d: d, "ompl": lambda d: make_plan(400, seed=0, history="ompl"), "mixed": _mixed,
         "crowded": _crowded, "no history": lambda d: make_plan(200, seed=4, history="none")}


@pytest.mark.parametrize("kind", sorted(PLANS))
def test_no_legend_covers_a_data_area_and_all_stay_in_the_figure(data, kind):
    fig, r = _drawn(PLANS[kind](data))
    top = _axes(fig, "top-view")
    legends = _all_legends(fig)
    assert top.get_legend() is not None and top.get_legend().get_gid() == "top-legend"
    assert len(legends) == len(fig.get_axes())                    # one per panel
    page = fig.bbox
    for leg in legends:
        bb = leg.get_window_extent(r)
        assert page.x0 <= bb.x0 and bb.x1 <= page.x1 and page.y0 <= bb.y0 and bb.y1 <= page.y1, leg.get_gid()
        for ax in fig.get_axes():
            assert not bb.overlaps(ax.get_window_extent(r)), (leg.get_gid(), ax.get_gid())
    # the top view's legend is to its right: beside the paths, never on them
    assert top.get_legend().get_window_extent(r).x0 > top.get_window_extent(r).x1


def test_the_top_legend_explains_start_end_and_heading_markers(plan):
    from matplotlib.patches import Circle, FancyArrowPatch

    fig, r = _drawn(plan)
    leg = _axes(fig, "top-view").get_legend()
    texts = [t.get_text() for t in leg.get_texts()]
    entries = dict(zip(texts, leg.legend_handles))

    def entry(word):
        (key,) = [t for t in texts if word in t]
        return entries[key]

    start, end, heading = entry("at the start"), entry("at the end"), entry("heading")
    assert isinstance(start, Circle) and start.get_facecolor()[3] == 0.0 and start.get_edgecolor()[3] > 0.0
    assert isinstance(end, Circle) and 0.0 < end.get_facecolor()[3] < 1.0                 # filled, translucent
    assert isinstance(heading, FancyArrowPatch)
    for word in ("base 1 path", "base 4 path", "platform path", "obstacle (name, height h)", "inflated",
                 "way-point: pick", "way-point: via", "way-point: place"):
        assert any(word in t for t in texts), word
    # the top view draws what the legend explains: hollow and filled footprints in the base colours
    top = _axes(fig, "top-view")
    footprints = [p for p in top.patches if isinstance(p, Circle) and round(p.get_radius(), 6) == 0.25]
    assert sum(p.get_facecolor()[3] == 0.0 for p in footprints) == 4
    assert sum(0.0 < p.get_facecolor()[3] < 1.0 for p in footprints) == 4


def _label_boxes(ax, r):
    from matplotlib.text import Annotation, Text

    return [(a.get_text(), Text.get_window_extent(a, r)) for a in ax.texts
            if isinstance(a, Annotation) and a.get_text()]


@pytest.mark.parametrize("kind", ["greedy", "crowded"])
def test_labels_cover_neither_each_other_nor_markers_nor_leave_the_axes(data, kind):
    plan = as_plan(PLANS[kind](data))
    fig, r = _drawn(plan)
    top = _axes(fig, "top-view")
    boxes = _label_boxes(top, r)
    assert len(boxes) == len(plan.obstacles) + len(plan.waypoints)
    frame = top.get_window_extent(r)
    for i, (text, bb) in enumerate(boxes):
        assert frame.x0 <= bb.x0 and bb.x1 <= frame.x1 and frame.y0 <= bb.y0 and bb.y1 <= frame.y1, text
        for other, bb2 in boxes[i + 1:]:
            assert not bb.overlaps(bb2), (text, other)
    markers = [line for line in top.lines if line.get_label().startswith("_way-point")]
    assert len(markers) == len(plan.waypoints)
    for line in markers:
        x, y = top.transData.transform((line.get_xdata()[0], line.get_ydata()[0]))
        half = line.get_markersize() / 2 * fig.dpi / 72
        for text, bb in boxes:
            assert bb.x1 < x - half or bb.x0 > x + half or bb.y1 < y - half or bb.y0 > y + half, \
                (text, line.get_label())
    # obstacle labels stay off the obstacles
    for c, rad in zip(plan.obstacle_centers, plan.obstacle_radii):
        cx, cy = top.transData.transform(c)
        rpx = rad * abs(top.transData.transform((1, 0))[0] - top.transData.transform((0, 0))[0])
        for text, bb in boxes:
            if not text.startswith("P"):
                dx = cx - min(max(cx, bb.x0), bb.x1)
                dy = cy - min(max(cy, bb.y0), bb.y1)
                assert dx * dx + dy * dy >= rpx * rpx, text


def test_labels_name_way_points_and_obstacles_with_units(plan):
    fig, r = _drawn(plan)
    texts = [t for t, _ in _label_boxes(_axes(fig, "top-view"), r)]
    assert "P0 pick\nz=0.80 m" in texts
    assert "table-1\nh=0.75 m" in texts and "pillar\nh=2.00 m" in texts


def test_coincident_way_points_share_one_label(data):
    d = dict(data)
    wps = np.array(data["waypoints"], dtype=float)
    wps[2, :2] = wps[0, :2]
    d["waypoints"] = wps.tolist()
    fig, r = _drawn(d)
    texts = [t for t, _ in _label_boxes(_axes(fig, "top-view"), r)]
    assert f"P0 pick, z={wps[0, 2]:.2f} m\nP2 place, z={wps[2, 2]:.2f} m" in texts
    assert not any(t.startswith("P2") for t in texts)


def _zero_line(ax):
    (zero,) = [line for line in ax.lines if line.get_label().startswith("µ = 0")]
    assert list(zero.get_ydata()) == [0.0, 0.0]
    return zero


def test_the_greedy_mu_panel_says_what_it_shows(plan):
    fig, _ = _drawn(plan)
    ax = _axes(fig, "mu-greedy")
    assert _axes(fig, "mu-samples") is None
    assert "iteration" in ax.get_xlabel() and "segments one after another" in ax.get_xlabel()
    assert ax.get_xlabel().endswith("[iterations]")
    assert ax.get_ylabel() == "capacity margin µ [N]"
    title = ax.get_title()
    assert "Greedy base search" in title and "iteration" in title and "intermediate target" in title
    _zero_line(ax)
    (leg,) = [lg for lg in _all_legends(fig) if lg.get_gid() == "mu-greedy-legend"]
    assert [t.get_text() for t in leg.get_texts()] == ["P0→P1", "P1→P2", "µ = 0 N (wrench-feasibility limit)"]
    lo, hi = ax.get_ylim()
    assert lo < 0.0 < hi


def test_the_ompl_mu_panel_says_what_it_shows():
    data = make_plan(300, seed=2, history="ompl")
    fig, _ = _drawn(data)
    ax = _axes(fig, "mu-samples")
    assert _axes(fig, "mu-greedy") is None
    assert ax.get_xlabel() == "sample index of the plan [samples]"
    assert ax.get_ylabel() == "capacity margin µ [N]"
    assert "along the planned path" in ax.get_title() and "OMPL RRTstar" in ax.get_title()
    _zero_line(ax)
    lo, hi = ax.get_ylim()
    assert lo < 0.0 < hi                         # µ = 0 is in view even when every µ is positive
    assert min(np.asarray(line.get_ydata()).min() for line in ax.lines
               if line.get_label().startswith("segment")) > 0.0
    # the segments follow one another on the plan's sample axis
    seg = np.array(data["samples"]["segment"])
    curves = [line for line in ax.lines if line.get_label().startswith("segment")]
    assert [int(c.get_xdata()[0]) for c in curves] == [int(np.flatnonzero(seg == i)[0]) for i in range(2)]


def test_a_mixed_plan_gets_one_mu_panel_per_kind(tmp_path, data):
    mixed = _mixed(data)
    fig, r = _drawn(mixed)
    greedy, samples = _axes(fig, "mu-greedy"), _axes(fig, "mu-samples")
    assert greedy is not None and samples is not None
    g_curves = [line for line in greedy.lines if line.get_label().startswith("segment")]
    s_curves = [line for line in samples.lines if line.get_label().startswith("segment")]
    assert [c.get_label() for c in g_curves] == ["segment 0→1"]
    assert [c.get_label() for c in s_curves] == ["segment 1→2 (samples)"]
    seg = np.array(data["samples"]["segment"])
    np.testing.assert_array_equal(s_curves[0].get_xdata(), np.flatnonzero(seg == 1))
    np.testing.assert_array_equal(g_curves[0].get_ydata(), data["segments"][0]["history"]["mu"])
    assert "iteration" in greedy.get_xlabel() and "sample index" in samples.get_xlabel()
    assert "OMPL RRTstar" in samples.get_title()
    _zero_line(greedy), _zero_line(samples)
    # one above the other, not overlapping
    bg, bs = greedy.get_window_extent(r), samples.get_window_extent(r)
    assert bg.y0 > bs.y1
    from matplotlib.image import imread

    assert imread(plot_plan(mixed, tmp_path / "mixed.png", dpi=100)).shape[:2] == (550, 1300)


def test_a_plan_without_segments_shows_mu_along_its_samples(data):
    fig, _ = _drawn({**data, "segments": []})
    ax = _axes(fig, "mu-samples")
    (line,) = [line for line in ax.lines if line.get_label() == "µ along the samples"]
    np.testing.assert_array_equal(line.get_ydata(), data["samples"]["mu"])
    assert ax.get_xlabel() == "sample index of the plan [samples]"


def test_swapped_arguments_of_the_writers_get_a_message_that_says_so(plan, tmp_path):
    from mcdpr_ompl import write_plan
    from mcdpr_ompl.recording import write_recording
    with pytest.raises(InputError, match="the plan comes first"):
        plot_plan(str(tmp_path / "x.png"), plan)
    with pytest.raises(InputError, match="the path comes first"):
        write_plan(plan, str(tmp_path / "x.json"))
    with pytest.raises(InputError, match="the path comes first") as exc:
        write_recording(plan, tmp_path / "x.rrd")
    assert len(str(exc.value)) < 200                      # not the whole plan in the message
    assert not any(tmp_path.iterdir())
