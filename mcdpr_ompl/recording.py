"""Rerun recordings of a plan, their replay in the pinned viewer, and a terminal progress bar.

The only module of the package that imports ``rerun`` (rerun-sdk 0.41.0), and only inside the
functions that need it, so ``import mcdpr_ompl.recording`` stays cheap.

Everything is built from a :class:`~mcdpr_ompl.plan.Plan` (``docs/formats.md``). Entity tree of a recording (application id ``"mcdpr_ompl"``):

static (visible at every time)
    ``world`` (right-handed, z up), ``world/floor``, ``world/obstacles/<name>`` (cylinders of real
    height, mid-point centres), ``world/inflated`` (footprints inflated by the base radius, at
    z = 0), ``world/waypoints`` (labels = task names), ``world/paths/{platform,bases}`` (the whole
    planned paths, faint), and the same scene drawn top-down under ``top/...``.
timeline ``sample`` (sample index; plus ``time``, a duration in seconds, when
``plan.stats.timed``)
    ``world/bases/<j>`` (footprint cylinder and mast up to the exit point) with ``.../heading``,
    ``world/cables/<j>`` (exit point (x_j, y_j, exit_height) to the platform, coloured by the tension margin: green in
    the middle of [t_min, c_j], yellow, red at a bound, magenta out of bounds; tensions from
    :func:`mcdpr_ompl.statics.tension_distribution`), ``world/platform``, ``world/trails`` (paths
    so far, refreshed at <= 100 key samples, <= 200 vertices each), ``plots/mu`` (µ [N], one
    value per sample, exactly ``plan.samples.mu``), ``plots/tensions/<j>`` [N]; 2-D twins under
    ``top/``.
    ``log/segments`` (at each segment's first sample: which planner, and which rung of the
    ``auto`` ladder, produced it).
a failed run (``stats.success`` false, its ``stats.extra["failure"]``; static)
    ``failure/message`` (the reason, as text), ``world/failure/start`` and ``top/failure/start`` (the
    bases where the failing segment started, and its target way-point), ``world/failure/<planner>``
    (each planner's path as far as it got, platform and bases) and ``world/failure/<planner>/stopped``
    (the bases where it stopped, red).
timeline ``iteration`` (the search; segments one after the other)
    greedy segments (a :class:`~mcdpr_ompl.plan.GreedyHistory`): ``plots/search_mu`` (µ of configuration k at
    iteration k), ``world/search/bases`` (configuration k, with headings), ``world/search/steps``
    (the chosen step k-1 -> k, shown at iteration k) and ``world/search/candidates`` (every
    candidate of that step: with K - 1 candidate lists, list k-1 at iteration k; with K lists,
    list k at iteration k); OMPL segments (an :class:`~mcdpr_ompl.plan.OmplHistory`):
    ``world/search/tree/<i>`` (the sparse tree, cumulative, at <= 20 snapshots) and
    ``plots/search_cost`` (best cost per recorded improvement). Top-view twins under ``top/search``.

The ``top/...`` tree is drawn in screen coordinates (x, -y): rerun's 2-D views put +y downwards
and ignore view coordinates (rerun issue #1387), so negating y shows the floor plan the right way
up; hovered values read -y.

Everything is logged in bulk with ``send_columns`` (whole arrays, one call per entity).
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Sequence, TextIO

import numpy as np

from .errors import InputError
from .planfile import sibling_temp_path
from .plan import GreedyHistory, OmplHistory, Plan, as_plan

__all__ = [
    "APPLICATION_ID",
    "BASE_COLORS",
    "write_recording",
    "replay",
    "viewer_executable",
    "ProgressBar",
    "progress_bar",
]

#: Application id of every recording (blueprints attach to it).
APPLICATION_ID = "mcdpr_ompl"

#: One colour per base (RGB uint8), shared with :mod:`mcdpr_ompl.plotting`.
BASE_COLORS = np.array([[228, 26, 28], [55, 126, 184], [77, 175, 74], [152, 78, 163]], dtype=np.uint8)
BASE_COLORS.setflags(write=False)
_PLATFORM_COLOR = np.array([20, 20, 20], dtype=np.uint8)
_TASK_COLORS = {"pick": [0, 170, 0], "place": [0, 90, 220], "via": [150, 150, 150], None: [230, 140, 0]}
_TRAIL_KEYS = 100          # key samples at which the trails are refreshed
_TRAIL_VERTICES = 200      # vertices per trail strip (stride-decimated, exact end point)
_TREE_SNAPSHOTS = 20       # cumulative snapshots of an OMPL tree
_TREE_MAX_EDGES = 5000     # larger trees are stride-subsampled
_CIRCLE = 48               # vertices of a drawn circle
_BODY_HEIGHT = 0.2         # drawn height of a base body [m]


# --------------------------------------------------------------------------------------- helpers
def _circles(centers: np.ndarray, radii: np.ndarray, z: float | None = None) -> np.ndarray:
    """Closed polygons approximating circles: (M, _CIRCLE + 1, 2 or 3)."""
    ang = np.linspace(0.0, 2.0 * math.pi, _CIRCLE + 1)
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    pts = centers[:, None, :] + radii[:, None, None] * ring[None]
    if z is None:
        return pts
    return np.concatenate([pts, np.full(pts.shape[:2] + (1,), z)], axis=2)


def _flip(xy: np.ndarray) -> np.ndarray:
    """World (x, y) to top-view screen coordinates (x, -y); any leading shape."""
    out = np.array(xy[..., :2], dtype=np.float32)
    out[..., 1] *= -1.0
    return out


def _margin_colors(tensions: np.ndarray, caps: np.ndarray, tmin: float) -> np.ndarray:
    """Cable colour from the normalised tension margin, shape (..., 4) -> (..., 4, 3) uint8.

    m = min(t - t_min, c - t) / ((c - t_min)/2): 1 in the middle of the bounds (green), 0.5
    yellow, 0 at a bound (red); m < 0 (out of bounds) is magenta.
    """
    half = np.maximum(0.5 * (caps - tmin), 1e-9)
    m = np.minimum(tensions - tmin, caps - tensions) / half
    m1 = np.clip(m, 0.0, 1.0)[..., None]
    red, yellow, green = np.array([215, 25, 28.0]), np.array([240, 200, 0.0]), np.array([26, 150, 65.0])
    col = np.where(m1 < 0.5, red + (yellow - red) * (2 * m1), yellow + (green - yellow) * (2 * m1 - 1))
    col = np.where((m < -1e-6)[..., None], np.array([220, 0, 220.0]), col)
    return col.astype(np.uint8)


def _trail_rows(paths: np.ndarray, n_keys: int, n_vertices: int):
    """Key sample indices and the trails so far at each key.

    paths : (T, S, D) — S trails of dimension D. Returns keys (K,), the strip vertices
    (N, D) ordered key, trail, vertex, and the strip lengths (K*S,): at key k each trail runs
    from sample 0 to sample k, decimated to every ``ceil(T / n_vertices)``-th sample plus k.
    """
    T, S = paths.shape[:2]
    keys = np.unique(np.round(np.linspace(0, T - 1, min(T, n_keys))).astype(np.int64))
    stride = max(1, math.ceil(T / n_vertices))
    chunks, lengths = [], []
    for k in keys:
        idx = np.arange(0, k + 1, stride)
        if idx[-1] != k:
            idx = np.append(idx, k)
        if idx.shape[0] == 1:                      # a strip needs two vertices
            idx = np.array([k, k])
        chunks.append(np.swapaxes(paths[idx], 0, 1).reshape(-1, paths.shape[2]))
        lengths.extend([idx.shape[0]] * S)
    return keys, np.concatenate(chunks), np.asarray(lengths, dtype=np.int64)


def _strips(points: np.ndarray, lengths) -> Any:
    """Arrow array of line strips (the LineStrip2D/3D component type) from flat vertices.

    points : (N, D) with D = 2 or 3; lengths : (n_strips,) summing to N. Bypasses rerun's
    per-strip Python conversion (the array passes through unchanged).
    """
    import pyarrow as pa
    from rerun.components import LineStrip2DBatch, LineStrip3DBatch

    dim = points.shape[-1]
    dtype = (LineStrip3DBatch if dim == 3 else LineStrip2DBatch)._ARROW_DATATYPE
    offsets = np.zeros(len(lengths) + 1, dtype=np.int32)
    np.cumsum(lengths, out=offsets[1:])
    values = pa.FixedSizeListArray.from_arrays(
        pa.array(np.ascontiguousarray(points, dtype=np.float32).reshape(-1)), type=dtype.value_type)
    return pa.ListArray.from_arrays(pa.array(offsets), values, type=dtype)


def _segments(pairs: np.ndarray) -> Any:
    """Arrow line strips from an array of 2-point segments, shape (N, 2, D)."""
    return _strips(pairs.reshape(-1, pairs.shape[-1]), np.full(pairs.shape[0], 2))


def _default_recording_id(pa: Plan) -> str:
    h = hashlib.sha256()
    h.update(f"{pa.scene}\0{pa.planner}\0{pa.stats.seed}\0{pa.n_samples}".encode())
    for a in (pa.samples.t, pa.samples.bases, pa.samples.platform, pa.samples.mu, pa.waypoints):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return "plan-" + h.hexdigest()[:20]


# --------------------------------------------------------------------------------------- logging
class _Writer:
    """Thin wrapper: every call strict (bad input raises instead of writing an empty row)."""

    def __init__(self, rr, rec):
        self.rr = rr
        self.rec = rec

    def static(self, path: str, *archetypes) -> None:
        self.rec.log(path, *archetypes, static=True, strict=True)

    def columns(self, path: str, indexes: list, columns) -> None:
        self.rec.send_columns(path, indexes=indexes, columns=columns, strict=True)


def _entity(rr, *parts: str) -> str:
    return "/".join(rr.escape_entity_path_part(p) for p in parts)


def _blueprint(rrb, pa: Plan, include_search: bool):
    xmin, ymin, xmax, ymax = (float(v) for v in pa.floor_bounds())
    w, h = xmax - xmin, ymax - ymin
    cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
    eye = rrb.EyeControls3D(position=[cx - 0.9 * w, cy - 1.1 * h, 0.9 * max(w, h)], look_target=[cx, cy, 0.5],
                            eye_up=[0.0, 0.0, 1.0])
    m = 0.5
    bounds2d = rrb.VisualBounds2D(x_range=[xmin - m, xmax + m], y_range=[-ymax - m, -ymin + m])
    mu_contents = ["/plots/mu"] + (["/plots/search_mu", "/plots/search_cost"] if include_search else [])
    timeline = "sample" if pa.n_samples else "iteration"
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="3-D scene", origin="/world", eye_controls=eye),
            rrb.Spatial2DView(name="Top view (x, -y)", origin="/top", visual_bounds=bounds2d),
            rrb.Vertical(
                rrb.TimeSeriesView(name="Capacity margin µ [N]", origin="/plots", contents=mu_contents),
                rrb.TimeSeriesView(name="Cable tensions [N]", origin="/plots/tensions"),
                row_shares=[3, 2]),
            column_shares=[3, 2, 2]),
        rrb.TimePanel(timeline=timeline),
        collapse_panels=False,
    )


def _log_scene(wr: _Writer, pa: Plan) -> None:
    rr = wr.rr
    xmin, ymin, xmax, ymax = (float(v) for v in pa.floor_bounds())
    rect = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax], [xmin, ymin]])
    grey = [120, 120, 120]
    wr.static("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP)
    wr.static("world/floor", rr.LineStrips3D([np.column_stack([rect, np.zeros(5)])], colors=[grey], radii=0.02))
    wr.static("top/floor", rr.LineStrips2D([_flip(rect)], colors=[grey], radii=0.02, draw_order=0.0))
    m = len(pa.obstacle_names)
    for i, name in enumerate(pa.obstacle_names):
        c, r, h = pa.obstacle_centers[i], pa.obstacle_radii[i], pa.obstacle_heights[i]
        wr.static(_entity(rr, "world", "obstacles", name),
                  rr.Cylinders3D(lengths=[h], radii=[r], centers=[[c[0], c[1], 0.5 * h]], colors=[[140, 110, 90]],
                                 labels=[name], fill_mode="solid"))
    if m:
        inflated_r = pa.obstacle_radii + pa.robot.base_radius
        labels = list(pa.obstacle_names)
        wr.static("world/inflated", rr.LineStrips3D(_circles(pa.obstacle_centers, inflated_r, 0.01),
                                                    colors=[[235, 140, 40]], radii=0.01))
        wr.static("top/obstacles", rr.Points2D(_flip(pa.obstacle_centers), radii=pa.obstacle_radii,
                                               colors=[[140, 110, 90]], labels=labels, show_labels=True,
                                               draw_order=1.0))
        wr.static("top/inflated", rr.LineStrips2D(_flip(_circles(pa.obstacle_centers, inflated_r)),
                                                  colors=[[235, 140, 40]], radii=0.015, draw_order=2.0))
    if pa.waypoints.shape[0]:
        labels = [tk if tk else f"wp {i}" for i, tk in enumerate(pa.tasks)]
        colors = np.array([_TASK_COLORS.get(tk, _TASK_COLORS[None]) for tk in pa.tasks], dtype=np.uint8)
        wr.static("world/waypoints", rr.Points3D(pa.waypoints, radii=0.07, colors=colors, labels=labels,
                                                 show_labels=True))
        wr.static("top/waypoints", rr.Points2D(_flip(pa.waypoints), radii=0.08, colors=colors, labels=labels,
                                               show_labels=True, draw_order=6.0))
    if pa.n_samples >= 2:
        faint_b = np.concatenate([BASE_COLORS, np.full((4, 1), 90, dtype=np.uint8)], axis=1)
        base_xyz = np.concatenate([pa.samples.bases[:, :, :2], np.full(pa.samples.bases.shape[:2] + (1,), 0.005)], axis=2)
        wr.static("world/paths/platform", rr.LineStrips3D([pa.samples.platform], colors=[[20, 20, 20, 90]], radii=0.008))
        wr.static("world/paths/bases", rr.LineStrips3D([base_xyz[:, j] for j in range(4)], colors=faint_b, radii=0.008))
        wr.static("top/paths/platform", rr.LineStrips2D([_flip(pa.samples.platform)], colors=[[20, 20, 20, 90]], radii=0.01,
                                                        draw_order=3.0))
        wr.static("top/paths/bases", rr.LineStrips2D([_flip(pa.samples.bases[:, j]) for j in range(4)], colors=faint_b,
                                                     radii=0.01, draw_order=3.0))


def _log_motion(wr: _Writer, pa: Plan) -> None:
    from .robot import GRAVITY
    from .statics import tension_distribution

    rr = wr.rr
    T = pa.n_samples
    robot = pa.robot
    sample = np.arange(T, dtype=np.int64)

    def index(rows: np.ndarray) -> list:
        cols = [rr.TimeColumn("sample", sequence=sample[rows])]
        if pa.timed:
            cols.append(rr.TimeColumn("time", duration=pa.samples.t[rows]))
        return cols

    every = index(slice(None))
    xy = pa.samples.bases[:, :, :2]
    yaw = pa.samples.bases[:, :, 2]
    heading = np.stack([np.cos(yaw), np.sin(yaw)], axis=2)                  # (T, 4, 2)
    h = robot.exit_height
    robots = pa.segment_robots()
    seg_mass = np.array([r.platform_mass for r in robots] or [robot.platform_mass])
    mass = seg_mass[np.clip(np.asarray(pa.samples.segment, dtype=np.int64), 0, seg_mass.size - 1)]
    if np.any(mass != robot.platform_mass):         # a payload: each sample balances its segment's weight
        weight = np.zeros((mass.size, 3))
        weight[:, 2] = mass * GRAVITY
        td = tension_distribution(pa.samples.bases, pa.samples.platform, robot, wrench=weight)
    else:
        td = tension_distribution(pa.samples.bases, pa.samples.platform, robot)
    cable_rgb = _margin_colors(td.tensions, td.caps, robot.tension_min)      # (T, 4, 3)
    exits = np.concatenate([xy, np.full((T, 4, 1), h)], axis=2)             # (T, 4, 3)
    plat = pa.samples.platform

    for j in range(4):
        color = BASE_COLORS[j]
        base = f"world/bases/{j}"
        # body (footprint cylinder) and mast up to the exit point: two cylinders per row
        mast_len = max(h - _BODY_HEIGHT, 0.01)
        wr.static(base, rr.Cylinders3D.from_fields(lengths=[_BODY_HEIGHT, mast_len], radii=[robot.base_radius, 0.025],
                                                    colors=[color, color], fill_mode="solid",
                                                    labels=[f"base {j}", ""], show_labels=False))
        centers = np.empty((T, 2, 3))
        centers[:, :, :2] = xy[:, j, None]
        centers[:, 0, 2] = 0.5 * _BODY_HEIGHT
        centers[:, 1, 2] = _BODY_HEIGHT + 0.5 * mast_len
        wr.columns(base, every, rr.Cylinders3D.columns(centers=centers.reshape(-1, 3)).partition(np.full(T, 2)))
        wr.static(base + "/heading", rr.Arrows3D.from_fields(colors=[color], radii=[0.02]))
        wr.columns(base + "/heading", every, rr.Arrows3D.columns(
            origins=np.concatenate([xy[:, j], np.full((T, 1), _BODY_HEIGHT + 0.01)], axis=1),
            vectors=np.concatenate([0.45 * heading[:, j], np.zeros((T, 1))], axis=1)))

        cable = f"world/cables/{j}"
        wr.static(cable, rr.LineStrips3D.from_fields(radii=[0.012]))
        wr.columns(cable, every, rr.LineStrips3D.columns(strips=_segments(np.stack([exits[:, j], plat], axis=1)),
                                                         colors=cable_rgb[:, j]))

        top = f"top/bases/{j}"
        wr.static(top, rr.Points2D.from_fields(radii=[robot.base_radius], colors=[color], labels=[str(j)],
                                               show_labels=False, draw_order=7.0))
        wr.columns(top, every, rr.Points2D.columns(positions=_flip(xy[:, j])))
        wr.static(top + "/heading", rr.Arrows2D.from_fields(colors=[[255, 255, 255]], radii=[0.03], draw_order=8.0))
        hv = 0.9 * robot.base_radius * heading[:, j]
        wr.columns(top + "/heading", every, rr.Arrows2D.columns(origins=_flip(xy[:, j]), vectors=_flip(hv)))

        series = f"plots/tensions/{j}"
        wr.static(series, rr.SeriesLines(colors=[color], names=[f"t{j}"], widths=[1.5]))
        wr.columns(series, every, rr.Scalars.columns(scalars=td.tensions[:, j]))

    # cables in the top view: one entity, four strips per row
    wr.static("top/cables", rr.LineStrips2D.from_fields(radii=[0.012], draw_order=5.0))
    top_strips = np.stack([_flip(xy), np.broadcast_to(_flip(plat)[:, None], (T, 4, 2))], axis=2)   # (T, 4, 2, 2)
    wr.columns("top/cables", every, rr.LineStrips2D.columns(
        strips=_segments(top_strips.reshape(T * 4, 2, 2)), colors=cable_rgb.reshape(T * 4, 3)).partition(np.full(T, 4)))

    ok = pa.samples.mu > 0.0
    plat_rgb = np.where(ok[:, None], _PLATFORM_COLOR, np.array([220, 0, 0], dtype=np.uint8))
    wr.static("world/platform", rr.Points3D.from_fields(radii=[0.06], labels=["platform"]))
    wr.columns("world/platform", every, rr.Points3D.columns(positions=plat, colors=plat_rgb))
    wr.static("top/platform", rr.Points2D.from_fields(radii=[0.07], draw_order=9.0))
    wr.columns("top/platform", every, rr.Points2D.columns(positions=_flip(plat), colors=plat_rgb))

    # trails so far: platform then the four bases, refreshed at key samples
    trail_rgb = np.concatenate([_PLATFORM_COLOR[None], BASE_COLORS])
    base_xyz = np.concatenate([xy, np.full((T, 4, 1), 0.01)], axis=2)
    paths3 = np.concatenate([plat[:, None], base_xyz], axis=1)                # (T, 5, 3)
    keys, verts, lengths = _trail_rows(paths3, _TRAIL_KEYS, _TRAIL_VERTICES)
    n_keys = keys.shape[0]
    wr.static("world/trails", rr.LineStrips3D.from_fields(radii=[0.015]))
    wr.columns("world/trails", index(keys), rr.LineStrips3D.columns(
        strips=_strips(verts, lengths), colors=np.tile(trail_rgb, (n_keys, 1))).partition(np.full(n_keys, 5)))
    wr.static("top/trails", rr.LineStrips2D.from_fields(radii=[0.02], draw_order=4.0))
    wr.columns("top/trails", index(keys), rr.LineStrips2D.columns(
        strips=_strips(_flip(verts), lengths), colors=np.tile(trail_rgb, (n_keys, 1))).partition(np.full(n_keys, 5)))

    wr.static("plots/mu", rr.SeriesLines(colors=[[20, 20, 20]], names=["µ [N]"], widths=[2.0]))
    wr.columns("plots/mu", every, rr.Scalars.columns(scalars=pa.samples.mu))
    if np.any(mass != robot.platform_mass):
        # a payload: µ of each segment is taken with its platform mass, plotted beside it
        wr.static("plots/platform_mass", rr.SeriesLines(colors=[[90, 90, 200]], names=["platform mass [kg]"],
                                                        widths=[2.0]))
        wr.columns("plots/platform_mass", every, rr.Scalars.columns(scalars=mass))


def _log_search(wr: _Writer, pa: Plan) -> None:
    rr = wr.rr
    offset = 0
    mu_it, mu_val = [], []
    cost_it, cost_val = [], []
    cand_it, cand_rows = [], []
    conf_it, conf_rows = [], []
    step_it, step_o, step_v = [], [], []
    for i, seg in enumerate(pa.segments):
        hist = seg.history
        if isinstance(hist, GreedyHistory):
            mu, bases, first = hist.mu, hist.bases, hist.first_candidate_iteration
            k = mu.shape[0]
            its = offset + np.arange(k, dtype=np.int64)
            mu_it.append(its)
            mu_val.append(mu)
            if hist.candidates is not None:
                cand_it.append(its[first:])
                cand_rows.extend(np.concatenate([np.column_stack([a, np.full(a.shape[0], j)])
                                                 for j, a in enumerate(per_base)]) for per_base in hist.candidates)
            if bases is not None:
                conf_it.append(its)
                conf_rows.append(bases)
                if k > 1:
                    step_it.append(its[1:])
                    step_o.append(bases[:-1, :, :2])
                    step_v.append(np.diff(bases[:, :, :2], axis=0))
            offset += k
        elif isinstance(hist, OmplHistory):
            edges = hist.tree_edges
            cost = hist.best_cost if hist.best_cost is not None else np.zeros((0, 2))
            span = max(cost.shape[0], min(_TREE_SNAPSHOTS, edges.shape[0]), 1)
            if cost.shape[0]:
                cost_it.append(offset + np.arange(cost.shape[0], dtype=np.int64))
                cost_val.append(cost[:, 1])
            if edges.shape[0]:
                _log_tree(wr, i, edges, offset, span)
            offset += span

    if mu_it:
        wr.static("plots/search_mu", rr.SeriesLines(colors=[[200, 60, 0]], names=["search µ [N]"], widths=[2.0]))
        wr.static("plots/search_mu", rr.SeriesPoints(colors=[[200, 60, 0]], markers="circle", marker_sizes=[3.0]))
        wr.columns("plots/search_mu", [rr.TimeColumn("iteration", sequence=np.concatenate(mu_it))],
                   rr.Scalars.columns(scalars=np.concatenate(mu_val)))
    if cost_it:
        wr.static("plots/search_cost", rr.SeriesLines(colors=[[0, 110, 200]], names=["best cost"], widths=[2.0]))
        wr.columns("plots/search_cost", [rr.TimeColumn("iteration", sequence=np.concatenate(cost_it))],
                   rr.Scalars.columns(scalars=np.concatenate(cost_val)))
    if cand_rows:
        idx = [rr.TimeColumn("iteration", sequence=np.concatenate(cand_it))]
        allc = np.concatenate(cand_rows)
        lengths = np.array([c.shape[0] for c in cand_rows])
        rgb = BASE_COLORS[allc[:, 2].astype(np.int64)]
        xyz = np.column_stack([allc[:, :2], np.full(allc.shape[0], 0.02)])
        wr.static("world/search/candidates", rr.Points3D.from_fields(radii=[0.04]))
        wr.columns("world/search/candidates", idx,
                   rr.Points3D.columns(positions=xyz, colors=rgb).partition(lengths))
        wr.static("top/search/candidates", rr.Points2D.from_fields(radii=[0.05], draw_order=10.0))
        wr.columns("top/search/candidates", idx,
                   rr.Points2D.columns(positions=_flip(allc[:, :2]), colors=rgb).partition(lengths))
    if conf_rows:
        conf = np.concatenate(conf_rows)                                      # (K, 4, 3)
        k = conf.shape[0]
        idx = [rr.TimeColumn("iteration", sequence=np.concatenate(conf_it))]
        rgb = np.tile(BASE_COLORS, (k, 1))
        xyz = np.concatenate([conf[:, :, :2], np.full((k, 4, 1), 0.03)], axis=2).reshape(-1, 3)
        head = np.stack([np.cos(conf[:, :, 2]), np.sin(conf[:, :, 2])], axis=2).reshape(-1, 2)
        parts = np.full(k, 4)
        wr.static("world/search/bases", rr.Points3D.from_fields(radii=[pa.robot.base_radius]))
        wr.columns("world/search/bases", idx, rr.Points3D.columns(positions=xyz, colors=rgb).partition(parts))
        wr.static("world/search/headings", rr.Arrows3D.from_fields(radii=[0.02]))
        wr.columns("world/search/headings", idx, rr.Arrows3D.columns(
            origins=xyz, vectors=np.column_stack([0.45 * head, np.zeros(k * 4)]), colors=rgb).partition(parts))
        wr.static("top/search/bases", rr.Points2D.from_fields(radii=[pa.robot.base_radius], draw_order=7.0))
        wr.columns("top/search/bases", idx, rr.Points2D.columns(
            positions=_flip(conf[:, :, :2].reshape(-1, 2)), colors=rgb).partition(parts))
    if step_it:
        o = np.concatenate(step_o).reshape(-1, 2)
        v = np.concatenate(step_v).reshape(-1, 2)
        n = o.shape[0] // 4
        idx = [rr.TimeColumn("iteration", sequence=np.concatenate(step_it))]
        rgb = np.tile(BASE_COLORS, (n, 1))
        wr.static("world/search/steps", rr.Arrows3D.from_fields(radii=[0.025]))
        wr.columns("world/search/steps", idx, rr.Arrows3D.columns(
            origins=np.column_stack([o, np.full(4 * n, 0.04)]), vectors=np.column_stack([v, np.zeros(4 * n)]),
            colors=rgb).partition(np.full(n, 4)))
        wr.static("top/search/steps", rr.Arrows2D.from_fields(radii=[0.03], draw_order=11.0))
        wr.columns("top/search/steps", idx, rr.Arrows2D.columns(
            origins=_flip(o), vectors=_flip(v), colors=rgb).partition(np.full(n, 4)))


def _log_tree(wr: _Writer, i: int, edges: np.ndarray, offset: int, span: int) -> None:
    """Cumulative snapshots of a sparse OMPL tree on the iteration timeline."""
    rr = wr.rr
    if edges.shape[0] > _TREE_MAX_EDGES:
        edges = edges[:: math.ceil(edges.shape[0] / _TREE_MAX_EDGES)]
    e = edges.shape[0]
    n_snap = min(_TREE_SNAPSHOTS, e)
    counts = np.ceil(np.arange(1, n_snap + 1) * e / n_snap).astype(np.int64)
    its = offset + np.round(np.arange(1, n_snap + 1) * span / n_snap).astype(np.int64) - 1
    strips = np.concatenate([edges[:c] for c in counts])                       # (sum counts, 2, 3)
    idx = [rr.TimeColumn("iteration", sequence=its)]
    color = [[0, 110, 200, 160]]
    wr.static(f"world/search/tree/{i}", rr.LineStrips3D.from_fields(radii=[0.006], colors=color))
    wr.columns(f"world/search/tree/{i}", idx, rr.LineStrips3D.columns(strips=_segments(strips)).partition(counts))
    wr.static(f"top/search/tree/{i}", rr.LineStrips2D.from_fields(radii=[0.008], colors=color, draw_order=4.5))
    wr.columns(f"top/search/tree/{i}", idx, rr.LineStrips2D.columns(strips=_segments(_flip(strips))).partition(counts))


def _log_segments(wr: _Writer, pa: Plan) -> None:
    """Which planner (and rung of the ``auto`` ladder) produced each segment, at its first sample."""
    rr = wr.rr
    if not pa.segments or not pa.n_samples:
        return
    rows = np.array([min(s.sample_start, pa.n_samples - 1) for s in pa.segments], dtype=np.int64)
    text = [f"segment {s.index}->{s.to}: {s.planner}" + (f" (ladder rung {s.details['rung']!r})"
                                                         if "rung" in s.details else "")
            + f", µ min {s.mu_min:.2f} N" for s in pa.segments]
    cols = [rr.TimeColumn("sample", sequence=rows)]
    if pa.timed:
        cols.append(rr.TimeColumn("time", duration=pa.samples.t[rows]))
    wr.columns("log/segments", cols, rr.TextLog.columns(text=text, level=["INFO"] * len(text)))


def _log_failure(wr: _Writer, pa: Plan) -> None:
    """Where a failed run stopped: its message, the failing segment's start, each planner's reach."""
    rr = wr.rr
    f = pa.stats.extra.get("failure")
    if not isinstance(f, dict):
        return
    red = [220, 30, 30]
    wr.static("failure/message", rr.TextDocument(str(f.get("message", "planning failed"))))
    start = np.asarray(f.get("start_bases", np.zeros((0, 3))), dtype=np.float64).reshape(-1, 3)
    to = int(f.get("to", -1))
    target = pa.waypoints[to][None] if 0 <= to < pa.waypoints.shape[0] else np.zeros((0, 3))
    if start.size:
        pts = np.vstack([np.column_stack([start[:, :2], np.full(len(start), 0.05)]), target])
        labels = [f"start base {j}" for j in range(len(start))] + ["target"] * len(target)
        wr.static("world/failure/start", rr.Points3D(pts, radii=0.09, colors=[[250, 160, 0]], labels=labels))
        wr.static("top/failure/start", rr.Points2D(_flip(pts), radii=0.1, colors=[[250, 160, 0]], draw_order=7.0))
    for k, entry in enumerate(f.get("planners", [])):
        if not isinstance(entry, dict):
            continue
        name = _entity(rr, "world", "failure", f"{k}-{entry.get('planner', 'planner')}")
        reached = entry.get("reached")
        if isinstance(reached, dict):
            b = np.asarray(reached.get("bases"), dtype=np.float64).reshape(-1, 4, 3)
            pl = np.asarray(reached.get("platform"), dtype=np.float64).reshape(-1, 3)
            base_xyz = np.concatenate([b[:, :, :2], np.full(b.shape[:2] + (1,), 0.01)], axis=2)
            wr.static(name, rr.LineStrips3D([pl] + [base_xyz[:, j] for j in range(4)], colors=[red], radii=0.012))
        stop = entry.get("stopped_at")
        if isinstance(stop, dict) and stop.get("bases") is not None:
            b = np.asarray(stop["bases"], dtype=np.float64).reshape(-1, 3)
            wr.static(name + "/stopped", rr.Points3D(np.column_stack([b[:, :2], np.full(len(b), 0.05)]),
                                                      radii=0.1, colors=[red],
                                                      labels=[f"{entry.get('planner')} stopped"] * len(b)))


def _log_properties(wr: _Writer, pa: Plan) -> None:
    rr = wr.rr
    name = " · ".join(s for s in (pa.scene, pa.planner) if s) or "mcdpr plan"
    wr.rec.send_recording_name(name)
    values: dict[str, Any] = {"scene": pa.scene, "planner": pa.planner, "n_samples": pa.n_samples}
    for key in ("success", "mu_min", "mu_mean", "plan_time_s", "platform_path_length", "seed", "timed"):
        v = getattr(pa.stats, key)
        if isinstance(v, (bool, int, float, str)) and not (isinstance(v, float) and not math.isfinite(v)):
            values[key] = v
    wr.rec.send_property("plan", rr.AnyValues(**values))


# --------------------------------------------------------------------------------------- public API
def _check_output_path(path) -> Path:
    try:
        p = Path(path)
    except TypeError:
        raise InputError(f"recording path: expected a file path, got a {type(path).__name__}"
                         + (" (write_recording(path, plan): the path comes first)" if isinstance(path, (Plan, dict))
                            else "")) from None
    if p.suffix.lower() != ".rrd":
        raise InputError(f"recording path {str(p)!r}: the file name must end in .rrd")
    if p.is_dir():
        raise InputError(f"recording path {str(p)!r} is a directory")
    if not p.parent.is_dir():
        raise InputError(f"recording path {str(p)!r}: directory {str(p.parent)!r} does not exist")
    return p


def write_recording(path, plan: Plan | dict, *, include_search: bool = True, recording_id: str | None = None) -> Path:
    """Write a rerun recording of a plan straight to a file, atomically.

    The file holds the recording (entity tree in the module docstring) and a default blueprint
    (3-D view, top view, µ and tension plots side by side). It is written to a temporary file in
    the same directory, closed (which writes the footer) and moved onto ``path``; on any error the
    temporary file is removed and an existing file at ``path`` is left untouched.

    Parameters
    ----------
    path : str or Path
        Output file, ``*.rrd``, in an existing directory.
    plan : Plan
        (or a plan-format mapping, read with :meth:`Plan.from_dict <mcdpr_ompl.plan.Plan.from_dict>`).
    include_search : bool
        Also log the search histories on the ``iteration`` timeline.
    recording_id : str, optional
        Default: derived from the plan's content (same plan, same id).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InputError
        Bad path or plan (see :meth:`Plan.from_dict <mcdpr_ompl.plan.Plan.from_dict>`), or rerun logging disabled (``RERUN=off``).
    """
    out = _check_output_path(path)
    pa = as_plan(plan)
    if recording_id is None:
        recording_id = _default_recording_id(pa)
    elif not isinstance(recording_id, str) or not recording_id:
        raise InputError(f"recording_id: expected a non-empty string, got {recording_id!r}")

    import rerun as rr
    import rerun.blueprint as rrb

    tmp = sibling_temp_path(out, ".tmp")
    rec = None
    try:
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id, send_properties=False)
        rec.set_log_time_enabled(False)
        rec.save(tmp, default_blueprint=_blueprint(rrb, pa, include_search))
        wr = _Writer(rr, rec)
        _log_properties(wr, pa)
        _log_scene(wr, pa)
        if pa.n_samples:
            _log_motion(wr, pa)
            _log_segments(wr, pa)
        _log_failure(wr, pa)
        if include_search:
            _log_search(wr, pa)
        rec.disconnect()
        rec = None
        magic = b""
        if tmp.is_file():
            with open(tmp, "rb") as fh:
                magic = fh.read(4)
        if magic != b"RRF2":
            raise InputError("rerun wrote no recording (is RERUN=off set in the environment?)")
        os.replace(tmp, out)
    except BaseException:
        if rec is not None:
            try:
                rec.disconnect()
            except Exception:  # noqa: BLE001 - the original error matters, not this one
                pass
        tmp.unlink(missing_ok=True)
        raise
    return out


def _check_rrd(path) -> Path:
    try:
        p = Path(path)
    except TypeError:
        raise InputError(f"recording: expected a file path, got {path!r}") from None
    if not p.exists():
        raise InputError(f"recording {str(p)!r} does not exist")
    if not p.is_file():
        raise InputError(f"recording {str(p)!r} is not a file")
    if p.suffix.lower() != ".rrd":
        raise InputError(f"recording {str(p)!r}: expected an .rrd file")
    with open(p, "rb") as fh:
        magic = fh.read(4)
    if not magic.startswith(b"RRF"):
        raise InputError(f"recording {str(p)!r} is not a rerun recording (.rrd)")
    return p


def _has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def viewer_executable() -> str | None:
    """The ``rerun`` viewer of this environment: next to ``sys.executable``, else on PATH, else None."""
    name = "rerun.exe" if sys.platform == "win32" else "rerun"
    local = Path(sys.executable).parent / name
    if local.is_file() and os.access(local, os.X_OK):
        return str(local)
    return shutil.which("rerun")


def _run(cmd: Sequence[str]) -> int:
    """Run the viewer in the foreground until it ends; Ctrl-C, SIGTERM and SIGHUP stop it (and count as
    success): the viewer is terminated with this process, never left serving on its own."""
    import signal

    # its own process group: the `rerun` entry point is a Python script that starts the viewer binary,
    # and the whole group must go when this process is stopped
    child = subprocess.Popen(list(cmd), start_new_session=True)

    def forward(signum, frame):
        raise KeyboardInterrupt

    caught = [s for s in (signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None]
    previous = {s: signal.signal(s, forward) for s in caught}
    try:
        return child.wait()
    except KeyboardInterrupt:
        return 0
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        _stop_group(child)


def _stop_group(child: subprocess.Popen) -> None:
    """SIGTERM to the child's process group, SIGKILL after 5 s; waits for the child."""
    import signal

    for sig, wait in ((signal.SIGTERM, 5.0), (signal.SIGKILL, None)):
        try:
            os.killpg(child.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            child.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def _check_ports_free(*ports: int) -> None:
    """InputError when a port on 127.0.0.1 is already taken (the web viewer needs ``port`` and ``port + 1``)."""
    import socket

    for port in ports:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
            try:
                sock.bind(("127.0.0.1", port))
            except OSError:
                raise InputError(f"port {port} is busy on 127.0.0.1; choose another with --port (the web viewer "
                                 f"uses --port and --port + 1)") from None


def replay(path, *, web: bool = False, port: int = 9090) -> int:
    """Open a recording in the viewer of the pinned rerun version (a CLI helper; it prints).

    Parameters
    ----------
    path : str or Path
        An ``.rrd`` file.
    web : bool
        Serve the web viewer on http://127.0.0.1:``port`` (bound to 127.0.0.1 only; the data
        proxy uses ``port + 1``) instead of opening a native window; runs until Ctrl-C.
    port : int
        Web viewer port, 1..65534.

    Returns
    -------
    int
        The viewer's exit status (0 after Ctrl-C); 2 without a display (and not ``web``) or
        without a ``rerun`` executable, after a message on stderr.

    Raises
    ------
    InputError
        Missing file, not an ``.rrd``, a bad port, or (``web``) ``port`` or ``port + 1`` already in use.
    """
    rrd = _check_rrd(path)
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65534:
        raise InputError(f"port: expected an integer in 1..65534, got {port!r}")
    if not web and not _has_display():
        print("mcdpr: no display (neither DISPLAY nor WAYLAND_DISPLAY is set), so the rerun viewer cannot open a "
              f"window. Use --web to serve the web viewer on http://127.0.0.1:{port} and open it in a browser "
              f"(through an SSH tunnel: ssh -L {port}:127.0.0.1:{port} -L {port + 1}:127.0.0.1:{port + 1} ...).",
              file=sys.stderr)
        return 2
    exe = viewer_executable()
    if exe is None:
        print("mcdpr: the rerun viewer was not found next to this Python nor on PATH; "
              "install it with `pip install rerun-sdk==0.41.0`.", file=sys.stderr)
        return 2
    if not web:
        return _run([exe, str(rrd)])
    grpc = port + 1
    _check_ports_free(port, grpc)
    cmd = [exe, str(rrd), "--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", str(port), "--port", str(grpc)]
    url = f"http://127.0.0.1:{port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy"
    print(f"Serving the rerun web viewer at {url}  (bound to 127.0.0.1 only; Ctrl-C to stop)", flush=True)
    return _run(cmd)


# --------------------------------------------------------------------------------------- progress
class ProgressBar:
    """A one-line progress bar on a terminal, no dependency; silent unless enabled and on a TTY.

    Drive it from a planner's progress callback: ``bar(done)`` or ``bar(done, total)`` sets the
    progress, ``bar.update(n)`` advances it, ``bar.note`` is shown after it (e.g. the step inside
    the current segment, elapsed time and ETA), ``bar.close()`` (or leaving a ``with`` block)
    finishes the line. Redraws at most every ``min_interval`` seconds (and at the end).
    """

    def __init__(self, total: int | None, *, label: str = "", enabled: bool = True, stream: TextIO | None = None,
                 width: int = 30, min_interval: float = 0.1, clock: Callable[[], float] = time.monotonic):
        self.total = _check_total(total)
        self.label = str(label)
        self.stream = sys.stderr if stream is None else stream
        isatty = getattr(self.stream, "isatty", None)
        self.active = bool(enabled) and callable(isatty) and bool(isatty())
        self.width = int(width)
        self.min_interval = float(min_interval)
        self.clock = clock
        self.done = 0
        self.note = ""
        self._last = -math.inf
        self._drawn = False
        self._closed = False
        self._shown = 0          # length of the line on screen (a shorter one is padded over it)

    def __call__(self, done: int, total: int | None = None) -> None:
        if total is not None:
            self.total = _check_total(total)
        self.done = max(0, int(done))
        self._draw(final=False)

    def update(self, n: int = 1) -> None:
        self(self.done + int(n))

    def render(self) -> str:
        """The current line (without the carriage return)."""
        head = f"{self.label} " if self.label else ""
        tail = f"  {self.note}" if self.note else ""
        if not self.total:
            return f"{head}{self.done}{tail}"
        frac = min(1.0, self.done / self.total)
        fill = int(round(frac * self.width))
        return f"{head}[{'#' * fill}{'.' * (self.width - fill)}] {self.done}/{self.total} {int(frac * 100):3d}%{tail}"

    def _draw(self, *, final: bool) -> None:
        if not self.active or self._closed:
            return
        now = self.clock()
        if not final and now - self._last < self.min_interval:
            return
        self._last = now
        line = self.render()
        self.stream.write("\r" + line.ljust(self._shown))
        self._shown = len(line)
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        if self._closed:
            return
        self._draw(final=True)
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
        self._closed = True

    def __enter__(self) -> "ProgressBar":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _check_total(total) -> int | None:
    if total is None:
        return None
    if isinstance(total, bool) or not isinstance(total, (int, np.integer)) or total < 0:
        raise InputError(f"progress total: expected a non-negative integer or None, got {total!r}")
    return int(total)


def progress_bar(total: int | None, *, label: str = "", enabled: bool = True,
                 stream: TextIO | None = None) -> ProgressBar:
    """A :class:`ProgressBar` on ``stream`` (default stderr), drawn only if ``enabled`` and a TTY."""
    return ProgressBar(total, label=label, enabled=enabled, stream=stream)
