"""Static figures of a plan (matplotlib, headless, imported lazily).

:func:`plot_plan` draws the paper's two summary views side by side: a top view like Fig. 4 (floor,
obstacles with their footprints inflated by the base radius, way-points, the four base paths and
the platform path) and the capacity margin µ per search iteration of every segment like
Fig. 3(e) (from each greedy segment's :class:`~mcdpr_ompl.plan.GreedyHistory`; µ along the
segment's samples for the others). Only the non-interactive API is used (``matplotlib.figure.Figure`` with the Agg
canvas), so no display and no pyplot state are involved.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from .errors import InputError
from .planfile import sibling_temp_path
from .plan import GreedyHistory, Plan, as_plan
from .recording import BASE_COLORS

__all__ = ["plot_plan", "FIGURE_SUFFIXES"]

#: File name endings of the image formats the Agg canvas writes (checked before anything is drawn).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".eps", ".ps", ".jpg", ".jpeg", ".tif", ".tiff", ".webp")

_TASK_MARKERS = {"pick": ("^", "#00aa00"), "place": ("v", "#005adc"), "via": ("o", "#969696"), None: ("D", "#e68c00")}


def _draw_top(ax, pa: Plan) -> None:
    from matplotlib.patches import Circle, Rectangle

    xmin, ymin, xmax, ymax = (float(v) for v in pa.floor_bounds())
    ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, facecolor="#f7f7f2", edgecolor="#555555", lw=1.2))
    r_base = pa.robot.base_radius
    for name, c, r, h in zip(pa.obstacle_names, pa.obstacle_centers, pa.obstacle_radii, pa.obstacle_heights):
        ax.add_patch(Circle(c, r + r_base, facecolor="none", edgecolor="#eb8c28", lw=1.0, ls="--"))
        ax.add_patch(Circle(c, r, facecolor="#8c6e5a", edgecolor="#4d3b30", lw=0.8, alpha=0.9))
        ax.annotate(f"{name} (h={h:.2f} m)", (c[0], c[1] - r - r_base), xytext=(0, -3), textcoords="offset points",
                    ha="center", va="top", fontsize=7, color="#4d3b30")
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
        ax.plot(wp[0], wp[1], marker=marker, color=color, ms=9, mec="black", mew=0.8, ls="none", zorder=5)
        ax.annotate(f"P{i + 1}" + (f" {task}" if task else "") + f"\nz={wp[2]:.2f}", (wp[0], wp[1]),
                    xytext=(7, 6), textcoords="offset points", fontsize=7.5, zorder=6)
    m = 0.3
    ax.set_xlim(xmin - m, xmax + m)
    ax.set_ylim(ymin - m, ymax + m)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Top view")
    ax.grid(True, lw=0.3, alpha=0.6)
    if pa.n_samples:
        ax.legend(loc="upper left", fontsize=7, framealpha=0.85)


def _draw_mu(ax, pa: Plan) -> None:
    cmap_colors = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666"]
    x_kinds = set()
    for i, seg in enumerate(pa.segments):
        hist = seg.history
        label = f"segment {seg.index}→{seg.to}"
        color = cmap_colors[i % len(cmap_colors)]
        if isinstance(hist, GreedyHistory):
            mu = hist.mu
            ax.plot(np.arange(mu.shape[0]), mu, marker="o", ms=3, lw=1.4, color=color, label=label)
            x_kinds.add("iteration")
            continue
        rows = pa.samples.segment == i
        if not rows.any() and seg.sample_stop > seg.sample_start:
            rows = np.zeros(pa.n_samples, dtype=bool)
            rows[seg.sample_start:seg.sample_stop] = True
        if rows.any():
            ax.plot(np.arange(int(rows.sum())), pa.samples.mu[rows], lw=1.4, color=color, ls="--", label=f"{label} (samples)")
            x_kinds.add("sample")
    if not pa.segments and pa.n_samples:
        ax.plot(np.arange(pa.n_samples), pa.samples.mu, lw=1.4, color="black", label="µ along the samples")
        x_kinds.add("sample")
    ax.axhline(0.0, color="#aa0000", lw=0.8, ls=":")
    ax.set_xlabel(" / ".join(sorted(x_kinds)) or "iteration")
    ax.set_ylabel("capacity margin µ [N]")
    ax.set_title("µ per iteration" if "iteration" in x_kinds else "µ along the path")
    ax.grid(True, lw=0.3, alpha=0.6)
    if any(not line.get_label().startswith("_") for line in ax.lines):
        ax.legend(fontsize=7, framealpha=0.85)


def plot_plan(plan: Plan | dict, out_path, *, dpi: float = 150) -> Path:
    """Draw a plan's top view (Fig. 4 style) and µ per iteration (Fig. 3(e) style) to a file.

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
    from matplotlib.figure import Figure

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

    fig = Figure(figsize=(13.0, 5.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax_top, ax_mu = fig.subplots(1, 2, width_ratios=[1.25, 1.0])
    _draw_top(ax_top, pa)
    _draw_mu(ax_mu, pa)
    title = " · ".join(s for s in (pa.scene, pa.planner) if s)
    mu_min = pa.stats.mu_min if math.isfinite(pa.stats.mu_min) else (float(pa.samples.mu.min()) if pa.n_samples
                                                                     else None)
    if mu_min is not None:
        title += f"   (µ_min = {mu_min:.2f} N, {pa.n_samples} samples)"
    fig.suptitle(title or "plan", fontsize=11)

    tmp = sibling_temp_path(out, out.suffix)
    try:
        fig.savefig(tmp, dpi=dpi, format=fmt)
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out
