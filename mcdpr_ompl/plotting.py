"""Static figures of a plan (matplotlib, headless, imported lazily).

:func:`plot_plan` draws the paper's two summary views side by side:

* a top view like Fig. 4: the floor, the obstacles (labelled with name and height) with their
  footprints inflated by the base radius, the way-points (labelled with number, task and height),
  the four base paths (hollow footprint at the start, filled at the end, headings as arrows) and
  the platform path. Its legend stands to the right of the axes, outside them, and explains every
  symbol; the labels are placed where they cover neither the markers nor each other (a small
  search over positions around each anchor, see :func:`_place_labels`).
* the capacity margin µ [N], in one panel per kind of segment:

  - greedy segments (a :class:`~mcdpr_ompl.plan.GreedyHistory`): µ at each iteration of the
    base search (Algorithm 1) with the platform at the search's current (intermediate) target,
    like Fig. 3(e); the segments one after another on one shared iteration axis;
  - the other segments (OMPL, or no history): µ of the plan's samples, at their sample index in
    the plan (so the segments follow one another on one shared axis).

  A plan with both kinds gets both panels, one above the other. µ = 0 (the limit of wrench
  feasibility) is marked in each.

Only the non-interactive API is used (``matplotlib.figure.Figure`` with the Agg canvas), so no
display and no pyplot state are involved.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError
from .planfile import sibling_temp_path
from .plan import GreedyHistory, OmplHistory, Plan, as_plan
from .recording import BASE_COLORS

__all__ = ["plot_plan", "FIGURE_SUFFIXES"]

#: File name endings of the image formats the Agg canvas writes (checked before anything is drawn).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".eps", ".ps", ".jpg", ".jpeg", ".tif", ".tiff", ".webp")

_TASK_MARKERS = {"pick": ("^", "#00aa00"), "place": ("v", "#005adc"), "via": ("o", "#969696"), None: ("D", "#e68c00")}
_SEGMENT_COLORS = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666"]
_OBSTACLE_FACE, _OBSTACLE_EDGE, _FOOTPRINT_EDGE = "#8c6e5a", "#4d3b30", "#eb8c28"
_NEUTRAL = "#555555"                       # the start / end / heading symbols in the legend
_WAYPOINT_MS = 9.0                         # way-point marker size [pt]
_WAYPOINT_FONT, _OBSTACLE_FONT = 7.0, 6.0  # label font sizes [pt]
_LABEL_BOX = {"boxstyle": "round,pad=0.12", "facecolor": "white", "edgecolor": "none", "alpha": 0.7}
_LEADER = {"arrowstyle": "-", "lw": 0.5, "color": "#777777", "shrinkA": 0.0, "shrinkB": 0.0}
_MU_ZERO_LABEL = "µ = 0 N (wrench-feasibility limit)"

#: µ panel kinds: "greedy" (per search iteration) and "samples" (along the plan's samples).
_GREEDY, _SAMPLES = "greedy", "samples"


# ----------------------------------------------------------------------------------- top view
@dataclass
class _Label:
    """A text label of the top view, to be placed by :func:`_place_labels`.

    artist : the Annotation (anchored at ``anchor``, text offset in points).
    anchor : (x, y) [m].
    clearance : distance kept from the anchor, in points (``radius`` in metres is added).
    radius : [m] radius of the anchor's circle (an obstacle's inflated footprint), 0 for a point.
    """

    artist: object
    anchor: tuple
    clearance: float
    radius: float = 0.0


def _waypoint_groups(pa: Plan, tol: float = 0.05) -> list:
    """Way-point indices grouped by position (way-points closer than ``tol`` [m] in x, y share a label)."""
    groups: list = []
    for i, wp in enumerate(pa.waypoints):
        for g in groups:
            if np.hypot(*(pa.waypoints[g[0], :2] - wp[:2])) < tol:
                g.append(i)
                break
        else:
            groups.append([i])
    return groups


def _waypoint_text(pa: Plan, group: list) -> str:
    def name(i):
        task = pa.tasks[i]
        return f"P{i}" + (f" {task}" if task else "")          # numbered from 0, as the CLI and the plan file
    if len(group) == 1:
        i = group[0]
        return f"{name(i)}\nz={pa.waypoints[i, 2]:.2f} m"
    return "\n".join(f"{name(i)}, z={pa.waypoints[i, 2]:.2f} m" for i in group)


def _legend_circle(legend, orig_handle, xdescent, ydescent, width, height, fontsize):
    from matplotlib.patches import Circle

    return Circle((width / 2 - xdescent, height / 2 - ydescent), 0.42 * min(width, 1.6 * height))


def _legend_arrow(legend, orig_handle, xdescent, ydescent, width, height, fontsize):
    from matplotlib.patches import FancyArrowPatch

    y = height / 2 - ydescent
    return FancyArrowPatch((-xdescent + 0.1 * width, y), (-xdescent + 0.9 * width, y), arrowstyle="->",
                           mutation_scale=fontsize)


def _top_legend(ax, pa: Plan) -> None:
    """The top view's legend, outside the axes on their right: every symbol drawn, explained."""
    from matplotlib.legend_handler import HandlerPatch
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, FancyArrowPatch

    handles = [line for line in ax.lines if line.get_label().startswith(("base ", "platform"))]
    labels = [f"{h.get_label()} path" for h in handles]
    r_base = pa.robot.base_radius
    if pa.n_samples:
        handles += [Circle((0, 0), 1, facecolor="none", edgecolor=_NEUTRAL, lw=1.0),
                    Circle((0, 0), 1, facecolor=_NEUTRAL, edgecolor=_NEUTRAL, lw=1.0, alpha=0.35),
                    FancyArrowPatch((0, 0), (1, 0), color=_NEUTRAL, lw=1.0)]
        labels += ["base at the start\n(hollow footprint)", "base at the end\n(filled footprint)",
                   "base heading\n(at start and end)"]
    if pa.obstacles:
        handles += [Circle((0, 0), 1, facecolor=_OBSTACLE_FACE, edgecolor=_OBSTACLE_EDGE, lw=0.8),
                    Circle((0, 0), 1, facecolor="none", edgecolor=_FOOTPRINT_EDGE, lw=1.0, ls="--")]
        labels += ["obstacle (name, height h)", f"obstacle inflated by\nthe base radius {r_base:.2f} m"]
    for task in dict.fromkeys(pa.tasks):
        marker, color = _TASK_MARKERS.get(task, _TASK_MARKERS[None])
        handles.append(Line2D([], [], marker=marker, color=color, ms=7, mec="black", mew=0.8, ls="none"))
        labels.append(f"way-point: {task}" if task else "way-point")
    if len(pa.waypoints):
        handles.append(Line2D([], [], ls="none"))
        labels.append("Pi: way-point i (from 0),\nz: platform height")
    if not handles:
        return
    leg = ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.03, 1.0), borderaxespad=0.0, fontsize=7,
                    handlelength=2.2, labelspacing=0.7, framealpha=1.0,
                    handler_map={Circle: HandlerPatch(patch_func=_legend_circle),
                                 FancyArrowPatch: HandlerPatch(patch_func=_legend_arrow)})
    leg.set_gid("top-legend")


def _draw_top(ax, pa: Plan) -> list:
    """Draw the top view on ``ax``; returns the labels (:class:`_Label`) for :func:`_place_labels`."""
    from matplotlib.patches import Circle, Rectangle

    ax.set_gid("top-view")
    xmin, ymin, xmax, ymax = (float(v) for v in pa.floor_bounds())
    ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, facecolor="#f7f7f2", edgecolor="#555555", lw=1.2))
    r_base = pa.robot.base_radius
    labels = []
    for name, c, r, h in zip(pa.obstacle_names, pa.obstacle_centers, pa.obstacle_radii, pa.obstacle_heights):
        ax.add_patch(Circle(c, r + r_base, facecolor="none", edgecolor=_FOOTPRINT_EDGE, lw=1.0, ls="--"))
        ax.add_patch(Circle(c, r, facecolor=_OBSTACLE_FACE, edgecolor=_OBSTACLE_EDGE, lw=0.8, alpha=0.9))
        text = ax.annotate(f"{name}\nh={h:.2f} m", (c[0], c[1]), xytext=(0, 0), textcoords="offset points",
                           ha="center", va="center", fontsize=_OBSTACLE_FONT, color=_OBSTACLE_EDGE,
                           linespacing=1.0, bbox=_LABEL_BOX, arrowprops=_LEADER, zorder=7)
        labels.append(_Label(text, (float(c[0]), float(c[1])), 1.0, float(r + r_base)))
    colors = BASE_COLORS / 255.0
    if pa.n_samples:
        for j in range(4):
            xy = pa.samples.bases[:, j, :2]
            ax.plot(xy[:, 0], xy[:, 1], color=colors[j], lw=1.6, label=f"base {j + 1}")
            ax.add_patch(Circle(xy[0], r_base, facecolor="none", edgecolor=colors[j], lw=1.0))
            ax.add_patch(Circle(xy[-1], r_base, facecolor=colors[j], edgecolor=colors[j], lw=1.0, alpha=0.35))
            for k in (0, -1):                     # headings at the start and at the end
                yaw = pa.samples.bases[k, j, 2]
                ax.annotate("", xy[k] + 1.6 * r_base * np.array([math.cos(yaw), math.sin(yaw)]), xy[k],
                            arrowprops={"arrowstyle": "->", "color": colors[j], "lw": 1.0})
        ax.plot(pa.samples.platform[:, 0], pa.samples.platform[:, 1], color="black", lw=1.8, label="platform")
    for i, (wp, task) in enumerate(zip(pa.waypoints, pa.tasks)):
        marker, color = _TASK_MARKERS.get(task, _TASK_MARKERS[None])
        ax.plot(wp[0], wp[1], marker=marker, color=color, ms=_WAYPOINT_MS, mec="black", mew=0.8, ls="none",
                zorder=5, label=f"_way-point {i + 1}")
    for group in _waypoint_groups(pa):
        wp = pa.waypoints[group[0]]
        text = ax.annotate(_waypoint_text(pa, group), (wp[0], wp[1]), xytext=(0, 0), textcoords="offset points",
                           ha="center", va="center", fontsize=_WAYPOINT_FONT, linespacing=1.0, bbox=_LABEL_BOX,
                           arrowprops=_LEADER, zorder=8)
        labels.append(_Label(text, (float(wp[0]), float(wp[1])), _WAYPOINT_MS / 2 + 2.0))
    for lab in labels:
        lab.artist.set_in_layout(False)          # placed after the layout, inside the axes
        lab.artist.arrow_patch.set_visible(False)  # the leader line: only for a label placed farther away
    m = 0.3
    ax.set_xlim(xmin - m, xmax + m)
    ax.set_ylim(ymin - m, ymax + m)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Top view of the floor (x–y plane)", fontsize=10)
    ax.grid(True, lw=0.3, alpha=0.6)
    _top_legend(ax, pa)
    # labels go first to the right of their anchors until _place_labels finds better places
    for lab in labels:
        lab.artist.xyann = (lab.clearance + 20.0, 0.0)
    return labels


# ------------------------------------------------------------------------------ label placing
def _circle_hits_box(cx, cy, r, box) -> bool:
    x0, y0, x1, y1 = box
    dx = cx - min(max(cx, x0), x1)
    dy = cy - min(max(cy, y0), y1)
    return dx * dx + dy * dy < r * r


def _boxes_overlap(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _resampled(pts: np.ndarray, spacing: float) -> np.ndarray:
    """Points of a polyline (display coordinates) about ``spacing`` apart."""
    if len(pts) < 2:
        return pts
    d = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    n = max(2, int(d[-1] / spacing) + 1)
    s = np.linspace(0.0, d[-1], n)
    return np.column_stack([np.interp(s, d, pts[:, 0]), np.interp(s, d, pts[:, 1])])


def _place_labels(ax, labels: list, pa: Plan, renderer) -> None:
    """Move each label to the candidate position around its anchor that covers least.

    Candidates: the four sides (centred and slid along them) and the four corners around the
    anchor, at three distances (the farther ones get a thin leader line). Cost: leaving the
    axes, covering a label placed before or a way-point marker (prohibitive), an obstacle or a base footprint (high), a dashed inflated footprint
    (low), the paths (per point covered), and the distance. Deterministic; runs on the figure
    after its layout (display coordinates of the final figure).
    """
    from matplotlib.text import Text

    if not labels:
        return
    fig = ax.figure
    px_per_pt = fig.dpi / 72.0
    ax.apply_aspect()
    trans = ax.transData
    frame = ax.get_window_extent(renderer)
    inner = (frame.x0 + 2, frame.y0 + 2, frame.x1 - 2, frame.y1 - 2)
    px_per_m = abs(trans.transform((1.0, 0.0))[0] - trans.transform((0.0, 0.0))[0])
    r_base = pa.robot.base_radius

    def disk(c, r):
        x, y = trans.transform(c)
        return float(x), float(y), float(r * px_per_m)

    bodies = [disk(c, r) for c, r in zip(pa.obstacle_centers, pa.obstacle_radii)]
    footprints = [disk(c, r + r_base) for c, r in zip(pa.obstacle_centers, pa.obstacle_radii)]
    markers = [(*trans.transform(wp[:2]), (_WAYPOINT_MS / 2 + 1.0) * px_per_pt) for wp in pa.waypoints]
    bases, path_pts = [], [np.zeros((0, 2))]
    if pa.n_samples:
        for j in range(4):
            for k in (0, -1):
                bases.append(disk(pa.samples.bases[k, j, :2], r_base))
                yaw = pa.samples.bases[k, j, 2]
                tip = pa.samples.bases[k, j, :2] + 1.6 * r_base * np.array([math.cos(yaw), math.sin(yaw)])
                path_pts.append(_resampled(trans.transform(np.vstack([pa.samples.bases[k, j, :2], tip])), 3.0))
            path_pts.append(_resampled(trans.transform(pa.samples.bases[:, j, :2]), 3.0))
        path_pts.append(_resampled(trans.transform(pa.samples.platform[:, :2]), 3.0))
    path_pts = np.concatenate(path_pts)

    # where the box goes: (sx, sy) side of the anchor, t the slide along that side (in half box sizes)
    slots = [(1, 0, 0.0), (0, 1, 0.0), (-1, 0, 0.0), (0, -1, 0.0), (1, 1, 0.0), (-1, 1, 0.0), (-1, -1, 0.0),
             (1, -1, 0.0), (0, 1, 0.5), (0, 1, -0.5), (0, -1, 0.5), (0, -1, -0.5), (1, 0, 0.6), (1, 0, -0.6),
             (-1, 0, 0.6), (-1, 0, -0.6)]
    placed = []
    for lab in labels:
        art = lab.artist
        art.xyann = (0.0, 0.0)
        art.update_positions(renderer)
        ext = Text.get_window_extent(art, renderer)
        w, h = ext.width + 3.0 * px_per_pt, ext.height + 2.0 * px_per_pt
        ax0, ay0 = trans.transform(lab.anchor)
        base_c = lab.clearance * px_per_pt + lab.radius * px_per_m
        best = None
        for level, extra in enumerate((0.0, 8.0, 18.0)):
            c = base_c + extra * px_per_pt
            for rank, (sx, sy, t) in enumerate(slots):
                if sx and sy:                   # a corner of the box on the clearance circle
                    cd = c / math.sqrt(2.0)
                    cx, cy = ax0 + sx * (cd + w / 2), ay0 + sy * (cd + h / 2)
                elif sx:
                    cx, cy = ax0 + sx * (c + w / 2), ay0 + t * h / 2
                else:
                    cx, cy = ax0 + t * w / 2, ay0 + sy * (c + h / 2)
                box = (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
                cost = 40.0 * level + 1.0 * rank
                if not (box[0] >= inner[0] and box[1] >= inner[1] and box[2] <= inner[2] and box[3] <= inner[3]):
                    cost += 1e5
                cost += 1e4 * sum(_boxes_overlap(box, b) for b in placed)
                cost += 1e4 * sum(_circle_hits_box(*m, box) for m in markers)
                cost += 500.0 * sum(_circle_hits_box(*b, box) for b in bodies)
                cost += 200.0 * sum(_circle_hits_box(*b, box) for b in bases)
                cost += 25.0 * sum(_circle_hits_box(*f, box) for f in footprints)
                if len(path_pts):
                    inside = ((path_pts[:, 0] > box[0]) & (path_pts[:, 0] < box[2]) & (path_pts[:, 1] > box[1])
                              & (path_pts[:, 1] < box[3]))
                    cost += 6.0 * float(inside.sum())
                if best is None or cost < best[0]:
                    best = (cost, level, cx - ax0, cy - ay0, box)
        _, level, dx, dy, box = best
        art.xyann = (dx / px_per_pt, dy / px_per_pt)
        if level > 0:                           # a leader line from the label to its anchor
            art.arrow_patch.shrinkB = lab.clearance + lab.radius * px_per_m / px_per_pt
            art.arrow_patch.set_visible(True)
        placed.append(box)


# ---------------------------------------------------------------------------------- µ panels
def _greedy_segment(seg) -> bool:
    return isinstance(seg.history, GreedyHistory) and seg.history.mu.shape[0] > 0


def _mu_kinds(pa: Plan) -> list:
    """The µ panels a plan needs: ``"greedy"`` and/or ``"samples"`` (at least one)."""
    kinds = []
    if any(_greedy_segment(s) for s in pa.segments):
        kinds.append(_GREEDY)
    if (not pa.segments and pa.n_samples) or any(not _greedy_segment(s) for s in pa.segments):
        kinds.append(_SAMPLES)
    return kinds or [_GREEDY if pa.planner == "greedy" else _SAMPLES]


def _segment_rows(pa: Plan, i: int, seg) -> np.ndarray:
    """Sample indices of segment ``i`` (by ``samples.segment``, else by the record's sample range)."""
    rows = np.flatnonzero(pa.samples.segment == i)
    if not len(rows) and seg.sample_stop > seg.sample_start:
        rows = np.arange(seg.sample_start, min(seg.sample_stop, pa.n_samples))
    return rows


def _segment_name(seg) -> str:
    """"P0→P1" (way-points numbered from 0, as the CLI's "segment 0->1"), with the platform mass when the
    segment carried a payload ("P0→P1, 1.5 kg")."""
    m = seg.details.get("platform_mass") if isinstance(seg.details, dict) else None
    mass = f", {float(m):g} kg" if isinstance(m, (int, float)) and not isinstance(m, bool) else ""
    return f"P{seg.index}→P{seg.to}{mass}"


def _planner_names(segs) -> str:
    names = []
    for seg in segs:
        if isinstance(seg.history, OmplHistory) or seg.kind == "ompl":
            algo = seg.planner.split(":", 1)[1] if ":" in seg.planner else (
                seg.history.planner if isinstance(seg.history, OmplHistory) and seg.history.planner else "")
            names.append(f"OMPL {algo}".strip())
    return ", ".join(dict.fromkeys(names))


def _finish_mu_axes(ax, spans: list, names: dict, title: str, xlabel: str, legend_title: str) -> None:
    """µ = 0 line, shaded µ < 0, segment bands, axis labels, title and the legend (below, outside the axes)."""
    ax.axhline(0.0, color="#aa0000", lw=1.0, ls=":", label=_MU_ZERO_LABEL, zorder=1)
    ys = [line.get_ydata() for line in ax.lines if not line.get_label().startswith(("_", "µ = 0"))]
    ys = np.concatenate([np.asarray(y, dtype=float) for y in ys]) if ys else np.zeros(1)
    lo, hi = min(float(ys.min()), 0.0), max(float(ys.max()), 0.0)
    pad = 0.06 * (hi - lo) if hi > lo else 1.0
    ax.set_ylim(lo - pad, hi + pad)
    ax.axhspan(lo - pad, 0.0, facecolor="#aa0000", alpha=0.06, lw=0, label="_µ < 0", zorder=0)
    for k, (x0, x1) in enumerate(spans):
        if k % 2:
            ax.axvspan(x0, x1, facecolor="#000000", alpha=0.045, lw=0, label="_segment band", zorder=0)
        if k:
            ax.axvline(x0, color="#999999", lw=0.6, ls="-", label="_segment boundary", zorder=0)
    if spans:
        ax.set_xlim(spans[0][0], spans[-1][1])
    ax.set_xlabel(xlabel)
    ax.set_ylabel("capacity margin µ [N]")
    ax.set_title(title, fontsize=10)
    ax.grid(True, lw=0.3, alpha=0.6)
    handles = [line for line in ax.lines if not line.get_label().startswith("_")]
    if handles:
        texts = [names.get(h, h.get_label()) for h in handles]
        # below the axes, outside them (in a figure laid out by constrained layout)
        leg = ax.get_figure(root=False).legend(handles, texts, loc="outside lower center", fontsize=7,
                                               ncols=min(len(handles), 4), title=legend_title, title_fontsize=7,
                                               framealpha=1.0, columnspacing=1.2, handlelength=1.8)
        leg.set_gid(f"{ax.get_gid()}-legend")


def _draw_mu(ax, pa: Plan, kind: str | None = None) -> None:
    """One µ panel on ``ax``: ``kind`` "greedy" (µ per search iteration of the greedy segments, one
    after another) or "samples" (µ of the other segments' samples at their sample index in the
    plan); by default the plan's first kind of :func:`_mu_kinds`."""
    kind = kind or _mu_kinds(pa)[0]
    spans, names = [], {}          # x range of each segment; legend text of each curve
    if kind == _GREEDY:
        ax.set_gid("mu-greedy")
        x0 = 0
        for i, seg in enumerate(pa.segments):
            if not _greedy_segment(seg):
                continue
            mu = seg.history.mu
            x = x0 + np.arange(mu.shape[0])
            line, = ax.plot(x, mu, marker="o", ms=2.5, lw=1.3, color=_SEGMENT_COLORS[i % len(_SEGMENT_COLORS)],
                            label=f"segment {seg.index}→{seg.to}")
            names[line] = _segment_name(seg)
            spans.append((x0 - 0.5, x0 + mu.shape[0] - 0.5))
            x0 += mu.shape[0]
        _finish_mu_axes(ax, spans, names, "Greedy base search: µ at each iteration\n"
                        "(platform at the search's current intermediate target)",
                        "search iteration, segments one after another [iterations]", "segment")
        return
    ax.set_gid("mu-samples")
    others = [(i, s) for i, s in enumerate(pa.segments) if not _greedy_segment(s)]
    for i, seg in others:
        rows = _segment_rows(pa, i, seg)
        if not len(rows):
            continue
        line, = ax.plot(rows, pa.samples.mu[rows], lw=1.3, color=_SEGMENT_COLORS[i % len(_SEGMENT_COLORS)],
                        label=f"segment {seg.index}→{seg.to} (samples)")
        names[line] = _segment_name(seg)
        spans.append((rows[0] - 0.5, rows[-1] + 0.5))
    if not pa.segments and pa.n_samples:
        ax.plot(np.arange(pa.n_samples), pa.samples.mu, lw=1.3, color="black", label="µ along the samples")
        spans.append((-0.5, pa.n_samples - 0.5))
    algo = _planner_names(s for _, s in others)
    title = "µ along the planned path, per segment\n" + (f"({algo} segments, at the plan's samples)" if algo
                                                          else "(at the plan's samples)")
    _finish_mu_axes(ax, spans, names, title,
                    "sample index of the plan [samples]", "segment")


# ------------------------------------------------------------------------------------ figure
def _figure(pa: Plan, dpi: float = 150):
    """The laid-out figure of a plan (Agg canvas): top view, legend, labels placed, µ panel(s)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13.0, 5.5), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    kinds = _mu_kinds(pa)
    sf_top, sf_mu = fig.subfigures(1, 2, width_ratios=[1.55, 1.0])
    ax_top = sf_top.subplots()
    labels = _draw_top(ax_top, pa)
    panels = [sf_mu] if len(kinds) == 1 else list(sf_mu.subfigures(len(kinds), 1))
    for sf, kind in zip(panels, kinds):        # one subfigure each: its legend goes below its axes
        _draw_mu(sf.subplots(), pa, kind)
    title = " · ".join(s for s in (pa.scene, pa.planner) if s)
    mu_min = pa.stats.mu_min if math.isfinite(pa.stats.mu_min) else (float(pa.samples.mu.min()) if pa.n_samples
                                                                     else None)
    if not pa.n_samples:
        title += "   (no path: the plan has no samples)"
    elif mu_min is not None:
        title += f"   (smallest µ along the path: {mu_min:.2f} N, {pa.n_samples} samples)"
    if not pa.stats.success:
        title += "   [partial plan: planning failed]"
    q = pa.stats.extra.get("quality")
    if isinstance(q, dict):                       # the quality figures `mcdpr plan` stores
        parts = []
        if isinstance(q.get("mu_min_fraction"), (int, float)):
            parts.append(f"µ min {q['mu_min_fraction']:.0%} of the bound {q.get('mu_bound', math.nan):.2f} N")
        for key, fmt in (("drive_reversals", "{} drive reversals"), ("platform_detour", "platform detour {:.2f}"),
                         ("task_duration", "task duration {:.0f} s")):
            if isinstance(q.get(key), (int, float)):
                parts.append(fmt.format(q[key]))
        if parts:
            title += "\n" + ", ".join(parts)
    fig.suptitle(title or "plan", fontsize=11)
    fig.draw_without_rendering()                # the layout: final axes positions
    _place_labels(ax_top, labels, pa, fig.canvas.get_renderer())
    return fig


def plot_plan(plan: Plan | dict, out_path, *, dpi: float = 150) -> Path:
    """Draw a plan's top view (Fig. 4 style) and its µ panel(s) (Fig. 3(e) style) to a file.

    Parameters
    ----------
    plan : Plan
        (or a plan-format mapping, read with :meth:`Plan.from_dict <mcdpr_ompl.plan.Plan.from_dict>`).
    out_path : str or Path
        Image file in an existing directory; the suffix picks the format (png, pdf, svg, ...).
        Written atomically (temporary file in the same directory, then renamed).
    dpi : float
        Resolution; the figure is 13 × 5.5 inches (1950 × 825 pixels at 150 dpi).

    Returns
    -------
    Path
        ``out_path``.

    Raises
    ------
    InputError
        Bad plan, unknown image format, missing directory or a bad ``dpi``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if not isinstance(out_path, (str, os.PathLike)):
        raise InputError(f"plot_plan: expected an image file name, got a {type(out_path).__name__}"
                         + (" (plot_plan(plan, out_path): the plan comes first)" if isinstance(out_path, (Plan, dict))
                            else ""))
    out = Path(out_path)
    fmt = out.suffix.lower().lstrip(".")
    canvas_types = FigureCanvasAgg.get_supported_filetypes()
    if fmt not in canvas_types:
        raise InputError(f"figure path {str(out)!r}: unsupported image format {fmt!r} "
                         f"(use one of {', '.join(sorted(canvas_types))})")
    if not out.parent.is_dir():
        raise InputError(f"figure path {str(out)!r}: directory {str(out.parent)!r} does not exist")
    if isinstance(dpi, bool) or not isinstance(dpi, (int, float)) or not math.isfinite(dpi) or not 10 <= dpi <= 1200:
        raise InputError(f"dpi: expected a number in 10..1200, got {dpi!r}")
    pa = as_plan(plan)
    fig = _figure(pa, dpi)

    tmp = sibling_temp_path(out, out.suffix)
    try:
        fig.savefig(tmp, dpi=dpi, format=fmt)
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out
