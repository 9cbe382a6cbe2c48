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
    for line, seg in zip(curves, data["segments"]):
        assert line.get_label() == f"segment {seg['from']}→{seg['to']}"
        np.testing.assert_array_equal(line.get_ydata(), seg["history"]["mu"])
        np.testing.assert_array_equal(line.get_xdata(), np.arange(len(seg["history"]["mu"])))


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
