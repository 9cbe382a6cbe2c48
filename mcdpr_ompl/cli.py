"""Command line: ``mcdpr <command> ...``.

Exit codes: 0 success, 1 no feasible plan (the message names the segment and the reason),
2 invalid input (a clear one-line message, never a traceback).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from . import __version__
from .errors import InputError, McdprError, PlanningFailed
from .options import MAX_SEED

EXIT_OK, EXIT_INFEASIBLE, EXIT_INVALID = 0, 1, 2
PLANNERS = ("greedy", "ompl", "auto")


class _HelpFormatter(argparse.HelpFormatter):
    """Appends "(default: X)" to an option's help where it has a default worth showing."""

    def _get_help_string(self, action):
        text = action.help or ""
        shown = not (action.default is None or action.default is False or action.default == argparse.SUPPRESS)
        if "default" not in text and shown and action.option_strings:
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: exit 2 with a one-line message
        self.print_usage(sys.stderr)
        self.exit(EXIT_INVALID, f"{self.prog}: error: {message}\n")


def _number(text: str, what: str, ok) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v) or not ok(v):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return v


def _positive_float(text: str) -> float:
    return _number(text, "a finite number > 0", lambda v: v > 0)


def _nonnegative_float(text: str) -> float:
    return _number(text, "a finite number >= 0", lambda v: v >= 0)


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return v


def _floor(text: str) -> float:
    if text.strip().lower() == "off":
        return -math.inf
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of newtons or 'off', got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number of newtons or 'off', got {text!r}")
    return v


def _seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer seed, got {text!r}") from None
    if not 0 <= v <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"expected a seed in [0, {MAX_SEED}], got {text!r}")
    return v



# ------------------------------------------------------------------------------------- commands
def _cmd_check(args) -> int:
    import numpy as np

    from dataclasses import replace

    from .geometry import CollisionChecker
    from .options import PlanOptions
    from .placement import reach_margins, waypoint_placement
    from .scene import load_scene

    scene = load_scene(args.scene)
    opts = PlanOptions.from_scene(scene)   # the [planner.*] tables, checked as `mcdpr plan` checks them
    checker = CollisionChecker.from_scene(scene)
    rng = np.random.default_rng(args.seed)
    xmin, ymin, xmax, ymax = scene.bounds
    print(f"scene {scene.name!r} ({args.scene})")
    print(f"  floor      [{xmin:g}, {ymin:g}] – [{xmax:g}, {ymax:g}] m ({xmax - xmin:g} m × {ymax - ymin:g} m)")
    tall = sum(o.height >= scene.robot.exit_height for o in scene.obstacles)
    print(f"  obstacles  {len(scene.obstacles)} ({tall} at or above the exit height {scene.robot.exit_height:g} m)")
    outside = [o.name for o in scene.obstacles
               if o.center[0] + o.radius <= xmin or o.center[0] - o.radius >= xmax
               or o.center[1] + o.radius <= ymin or o.center[1] - o.radius >= ymax]
    if outside:
        print(f"             entirely outside the floor, so without effect: {', '.join(outside)}")
    print(f"  way-points {len(scene.waypoints)}")
    unreachable = []
    loaded = set()                 # way-points held empty but not with a payload
    best = []
    robots = scene.segment_robots()
    found = []
    for i, w in enumerate(scene.waypoints):
        p = np.asarray(w.position)
        bases, mu, how = waypoint_placement(scene, checker, i, rng, samples=args.samples)
        found.append((bases, mu))
        best.append(mu)
        pv = int(checker.platform_violations(p))
        flag = "ok" if mu > 0 else "UNREACHABLE"
        if mu <= 0:
            unreachable.append(i)
        extra = " (platform inside an obstacle or out of bounds)" if pv else ""
        mu_txt = f"{mu:7.2f} N" if math.isfinite(mu) else "   none  "
        print(f"  {i:2d} {w.task or '-':5s} ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f})  best µ {mu_txt} ({how})  {flag}{extra}")
        # a payload: the way-points of loaded segments must hold the platform with its load too
        for r in sorted({robots[k] for k in (i - 1, i) if 0 <= k < len(robots)} - {scene.robot},
                        key=lambda r: r.platform_mass):
            sc_r = replace(scene, robot=r)
            _, mu_r, how_r = waypoint_placement(sc_r, CollisionChecker.from_scene(sc_r), i, rng, samples=args.samples)
            best[-1] = min(best[-1], mu_r)          # the bound: what the way-point holds with every mass
            if mu_r <= 0 and i not in unreachable:
                unreachable.append(i)
                loaded.add(i)
            mu_r_txt = f"{mu_r:7.2f} N" if math.isfinite(mu_r) else "   none  "
            print(f"     with its payload (platform and load {r.platform_mass:g} kg)   best µ {mu_r_txt} ({how_r})  "
                  f"{'ok' if mu_r > 0 else 'UNREACHABLE'}")
    from .waypoints import line_blockers, sealed_off, within_clearance

    # parts of the floor closed off from the start: a verdict with the scene's [start]; without one, the
    # placement found here at way-point 0 stands in for the one `plan` chooses (it may differ)
    cut_off = []
    start = found[0][0]
    reach = reach_margins(scene, checker, start, seed=args.seed, found=found) if best[0] > 0 else None
    if reach is not None:
        which = "the [start] placement" if scene.start is not None else "the way-point 0 placement found here"
        print(f"  floor      {len(reach[1])} part(s) closed off by obstacles and walls from {which} (the largest "
              f"{reach[1][0]:.3g} m² of room for a base centre): no base drives in or out")
        for i in range(1, len(scene.waypoints)):
            if reach[0][i] <= 0 and i not in unreachable:
                mu_txt = f"{reach[0][i]:.2f} N" if math.isfinite(reach[0][i]) else "none"
                if scene.start is not None:
                    cut_off.append(i)
                    print(f"  {i:2d} UNREACHABLE from the start: every placement found needs a base in such a part "
                          f"(best µ with every base outside them: {mu_txt})")
                else:
                    print(f"  {i:2d} warning: every placement found needs a base in such a part (best µ with every "
                          f"base outside them: {mu_txt}); `mcdpr plan` fails here unless the start placement it "
                          f"chooses puts a base in one (a [start] with a base there may)")
    wps = scene.waypoint_array
    k = int(np.argmin(best))
    if math.isfinite(best[k]) and best[k] > 0:
        load = " with its payload" if scene.has_payload and any(robots[j] != scene.robot for j in (k - 1, k)
                                                                  if 0 <= j < len(robots)) else ""
        print(f"  µ bound    {best[k]:.2f} N (the smallest best µ, at way-point {k}{load}: what µ as the objective "
              f"aims at)")
    sealed = []
    print(f"  segments (straight platform line; obstacles taller than the exits, {scene.robot.exit_height:g} m, "
          f"stop the platform and its cables)")
    for i in range(len(wps) - 1):
        wall = sealed_off(scene, wps[i], wps[i + 1])
        line = line_blockers(scene, wps[i], wps[i + 1])
        if wall:
            sealed.append(i)
            flag = f"SEALED: no route, tall obstacles close it ({_short(wall)})"
        elif line:
            flag = f"straight line blocked for cables by {_short(line)}: the plan must go round"
        else:
            flag = "straight line clear of tall obstacles"
        print(f"  {i:2d}->{i + 1:<2d} {float(np.linalg.norm(wps[i + 1] - wps[i])):5.2f} m  {flag}")
    # a clearance the scene requires: no cable can keep it from a way-point inside an obstacle's grown cylinder
    near = []
    if opts.clearance_required and opts.clearance > 0:
        for i in range(len(wps)):
            name = within_clearance(scene, wps[i], opts.clearance)
            if name:
                near.append(i)
                print(f"  {i:2d} within the required clearance {opts.clearance:g} m of obstacle {name!r}: no cable "
                      f"can keep it there")
    if unreachable or sealed or cut_off or near:
        given = [i for i in unreachable if i == 0 and scene.start is not None]
        if given and 0 in loaded:
            print("not plannable: the scene's [start] placement holds the empty platform at way-point 0 but not "
                  "with its payload (µ <= 0)")
        elif given:
            print("not plannable: the scene's [start] placement does not hold the platform at way-point 0 "
                  "(collision or µ <= 0)")
        searched = [i for i in unreachable if i not in given]
        if searched:
            print(f"not plannable: no wrench-feasible, collision-free base placement found for way-point(s) "
                  f"{', '.join(map(str, searched))}")
        if near:
            print(f"not plannable: way-point(s) {', '.join(map(str, near))} within the scene's required clearance "
                  f"{opts.clearance:g} m of an obstacle (plan with a smaller clearance)")
        if cut_off:
            print(f"not plannable: way-point(s) {', '.join(map(str, cut_off))} cannot be held with the bases where "
                  f"they can drive from the start")
        if sealed:
            print(f"not plannable: segment(s) {', '.join(map(str, sealed))} cannot be crossed")
        return EXIT_INFEASIBLE
    print("plannable as far as this check can tell")
    return EXIT_OK


def _short(names, most: int = 5) -> str:
    names = list(names)
    return ", ".join(names[:most]) + (f" and {len(names) - most} more" if len(names) > most else "")


def _plan_options(args, scene):
    """PlanOptions for ``mcdpr plan``: the scene's ``[planner.*]`` tables, the flags on top."""
    from .options import PlanOptions, iteration_bound

    greedy, platform, ompl = {}, {}, {}
    if args.base_step is not None:
        greedy["base_step"] = args.base_step
    if args.max_iterations is not None:
        greedy["max_iterations"] = args.max_iterations
    if args.no_turns:
        greedy["turn_in_place"] = False
    if args.platform_step is not None:
        platform["step"] = args.platform_step
    if args.platform_3d:
        platform["neighbourhood"] = "3d"
    for key in ("ompl_planner", "time_limit", "iterations", "base_model", "turning_radius", "objective"):
        v = getattr(args, key, None)
        if v is not None:
            ompl["planner" if key == "ompl_planner" else key] = v
    if args.no_simplify:
        ompl["simplify"] = False
    if args.log_level == "debug":
        ompl["debug"] = True
    opts = PlanOptions.from_scene(scene, planner=args.planner, greedy=greedy, platform=platform, ompl=ompl,
                                  smoothing={"enabled": not args.no_smooth},
                                  margin={"enabled": not args.first_solution},
                                  optimise={"enabled": not args.no_optimise,
                                            "plan_floor": not args.segment_floors}, seed=args.seed,
                                  timings=not args.no_timings, mu_min=args.mu_min,
                                  **({} if args.clearance is None else {"clearance": args.clearance,
                                                                       "clearance_required": True}))
    # an iteration budget on the command line: the raised tries end on their iterations too (the same
    # seed and budget, the same plan, on a slow or busy machine as well)
    return iteration_bound(opts) if args.iterations is not None else opts


class _PlanProgress:
    """Progress of `mcdpr plan` on stderr, from the pipeline's events.

    On a terminal: one live line (segments done, the step inside the current segment, elapsed time
    and an estimate of the time left). Otherwise: one line per solved segment, and a "still
    planning" line at the segment's next step once :data:`HEARTBEAT_S` passed without a line. After a
    failure, :meth:`report_solved` lists the segments that were solved before it.
    """

    #: Seconds without a line after which a log (not a terminal) gets a "still planning" line.
    HEARTBEAT_S = 30.0

    def __init__(self, label: str, n_segments: int, stream=None):
        from .recording import ProgressBar

        self.stream = sys.stderr if stream is None else stream
        self.bar = ProgressBar(n_segments, label=label, stream=self.stream, min_interval=0.2)
        self.solved = []
        self.offset = 0.0            # elapsed time [s] at a restart (auto's whole-plan fallback)
        self.last_line = 0.0         # elapsed time [s] of the last line printed (no terminal)

    def __call__(self, ev) -> None:
        if ev.kind == "segment-done":
            r = ev.record
            # a segment planned again (the one before a payload pick) replaces its first record
            self.solved = [s for s in self.solved if s.index < r.index] + [r]
            if not self.bar.active:
                print(f"segment {r.index}->{r.to} solved by {r.planner}: µ min {r.mu_min:.2f} N, "
                      f"{ev.elapsed:.1f} s elapsed", file=self.stream, flush=True)
                self.last_line = ev.elapsed
            self.bar.note = f"{ev.elapsed:.1f} s"
            self.bar(ev.segment + 1)
            return
        if ev.kind == "restart":
            self.solved, self.offset = [], ev.elapsed
            if self.bar.active:
                self.bar.close()
                from .recording import ProgressBar
                self.bar = ProgressBar(ev.n_segments, label=self.bar.label, stream=self.stream, min_interval=0.2)
            print(f"{ev.message} ({ev.elapsed:.1f} s elapsed)", file=self.stream, flush=True)
            self.last_line = ev.elapsed
            return
        if ev.kind not in ("segment", "step"):
            return
        if not self.bar.active:
            if ev.kind == "step" and ev.elapsed - self.last_line >= self.HEARTBEAT_S:
                step = f" ({ev.what} {ev.done + 1}/{ev.total})" if ev.total else ""
                print(f"segment {ev.segment}->{ev.segment + 1}: still planning{step}, {ev.elapsed:.1f} s elapsed",
                      file=self.stream, flush=True)
                self.last_line = ev.elapsed
            return
        frac = (ev.segment + (ev.done / ev.total if ev.total else 0.0)) / max(ev.n_segments, 1)
        eta = f", about {(ev.elapsed - self.offset) * (1 - frac) / frac:.0f} s left" if frac > 0.02 else ""
        step = f"{ev.what} {ev.done + 1}/{ev.total}, " if ev.kind == "step" and ev.total else ""
        self.bar.note = f"segment {ev.segment}->{ev.segment + 1}: {step}{ev.elapsed:.1f} s{eta}"
        self.bar(ev.segment)

    def close(self) -> None:
        self.bar.close()

    def report_solved(self, records=None) -> None:
        """List the solved segments: ``records`` (the failed run's, e.g. ``exc.partial.segments``) or
        those the events reported."""
        solved = self.solved if records is None else list(records)
        if solved:
            done = ", ".join(f"{r.index}->{r.to}" for r in solved)
            print(f"solved before the failure: segment(s) {done}", file=self.stream, flush=True)


#: flags of `mcdpr plan` that only one planner reads: flag -> (attribute, planner)
_PLANNER_FLAGS = {
    "--base-step": ("base_step", "greedy"), "--platform-step": ("platform_step", "greedy"),
    "--max-iterations": ("max_iterations", "greedy"), "--no-turns": ("no_turns", "greedy"),
    "--platform-3d": ("platform_3d", "greedy"),
    "--ompl-planner": ("ompl_planner", "ompl"), "--time-limit": ("time_limit", "ompl"),
    "--iterations": ("iterations", "ompl"), "--base-model": ("base_model", "ompl"),
    "--turning-radius": ("turning_radius", "ompl"), "--objective": ("objective", "ompl"),
    "--no-simplify": ("no_simplify", "ompl"),
}


def _warn_unused_flags(args) -> None:
    for flag, (attr, planner) in _PLANNER_FLAGS.items():
        v = getattr(args, attr, None)
        if planner != args.planner and args.planner != "auto" and v not in (None, False):
            print(f"mcdpr: warning: {flag} applies to --planner {planner} only; ignored with --planner {args.planner}",
                  file=sys.stderr)
    if args.planner == "auto" and getattr(args, "base_model", None) == "dubins":
        print("mcdpr: warning: --base-model dubins shapes the sampling rungs of --planner auto only; the segments "
              "its greedy rung solves may drive in reverse", file=sys.stderr)


def _cmd_plan(args) -> int:
    from .pipeline import plan_scene
    from .planfile import check_output
    from .scene import load_scene

    # every output is checked before any work (exit 2 naming it), and never written over the input
    out = check_output(args.plan_out, (".json",), what="--plan-out", inputs=[args.scene]) if args.plan_out else None
    rrd = None
    if args.rrd is not None:
        rrd = Path(args.rrd) if args.rrd else None
    scene = load_scene(args.scene)
    if args.rrd is not None and rrd is None:
        rrd = Path("logs") / f"{scene.name}-{args.planner}.rrd"
        rrd.parent.mkdir(exist_ok=True)
    if rrd is not None:
        check_output(rrd, (".rrd",), what="--rrd", inputs=[args.scene, out])
    _warn_unused_flags(args)
    scene_file = scene
    if args.via_spacing is not None:
        from .waypoints import insert_via_points
        scene = insert_via_points(scene, args.via_spacing)
    opts = _plan_options(args, scene)
    progress = None if args.quiet else _PlanProgress(f"{scene.name} [{opts.label}]", len(scene.waypoints) - 1)
    try:
        plan = plan_scene(scene, opts, progress=progress)
    except PlanningFailed as exc:
        if progress is not None:
            progress.close()
            progress.report_solved(None if exc.partial is None else exc.partial.segments)
        if exc.partial is not None and (out is not None or rrd is not None):
            _write_failed_run(exc.partial, out, rrd)
        if opts.mu_min > 0:
            raise PlanningFailed(f"{exc} (planned with --mu-min {opts.mu_min:g} N: a smaller margin may be feasible)",
                                 segment=exc.segment, reason=exc.reason) from None
        raise
    finally:
        if progress is not None:
            progress.close()
    if not args.quiet:
        print(f"{scene.name}: {opts.planner} planner, {len(plan.segments)} segments, {plan.stats.n_samples} samples")
        lowered = False
        for s in plan.segments:
            tt = f", {sum(s.time_s.values()):.3f} s" if s.time_s else ""
            cl = s.details.get("clearance")
            cl = f", clearance {cl:g} m" if cl is not None else ""
            # the second pass of the post-optimisation optimises a segment again with the plan's µ min as its
            # floor, after the segment's progress line was printed
            low = "*" if (s.details.get("optimise") or {}).get("plan_floor", {}).get("used") else ""
            lowered = lowered or bool(low)
            print(f"  segment {s.index}->{s.to}: {s.iterations:3d} iterations, "
                  f"µ {s.mu_before:7.2f} -> {s.mu_after:6.2f} N, min along path {s.mu_min:.2f} N{low}{cl}{tt}")
        if lowered:
            print("  * optimised again by the second pass of the post-optimisation, its floor lowered to the plan's "
                  "µ min for a quicker path")
        if opts.optimise.enabled:
            print("  (the final plan's figures; a progress line gives its segment before the post-optimisation's "
                  "passes over the whole plan)")
        st = plan.stats
        tt = f", planning {st.plan_time_s:.3f} s" if st.plan_time_s is not None else ""
        cl = f", planned with a clearance of {st.clearance:g} m" if st.clearance else ""
        print(f"  total: µ min {st.mu_min:.2f} N, µ mean {st.mu_mean:.2f} N, platform path "
              f"{st.platform_path_length:.2f} m{cl}{tt}; validation gate passed")
    if not args.no_quality:
        from .quality import plan_quality
        try:
            q = plan_quality(plan, scene_file, bound=plan.stats.mu_bound)
        except McdprError as exc:
            # a report on a plan that passed the gate: its failure must not keep the plan from being written
            print(f"mcdpr: warning: the quality figures were left out: {exc}", file=sys.stderr)
        else:
            plan.stats.extra["quality"] = q.to_dict()
            if not args.quiet:
                print(_quality_line(q))
    _write_outputs(plan, out, rrd)
    if not args.quiet:
        if out is not None:
            print(f"plan written to {out}")
        else:
            print("plan not saved (give --plan-out PLAN.json to write it)")
        if rrd is not None:
            print(f"recording written to {rrd} (replay: mcdpr replay {rrd})")
    return EXIT_OK


def _write_outputs(plan, out, rrd) -> None:
    """The plan file and the recording, each atomically: the recording first, under a temporary name,
    so that both are written or neither."""
    from .planfile import sibling_temp_path

    tmp_rrd = None
    try:
        if rrd is not None:
            from .recording import write_recording
            tmp_rrd = write_recording(sibling_temp_path(rrd, ".rrd"), plan)
        if out is not None:
            plan.write(out)
        if tmp_rrd is not None:
            os.replace(tmp_rrd, rrd)
            tmp_rrd = None
    finally:
        if tmp_rrd is not None:
            tmp_rrd.unlink(missing_ok=True)


def _write_failed_run(partial, out, rrd) -> None:
    """Save what a failed run reached (``stats.success`` false), for debugging the scene: never a plan."""
    _write_outputs(partial, out, rrd)
    n = len(partial.segments)
    if out is not None:
        print(f"mcdpr: the failed run's record written to {out} (\"success\": false, {n} segment(s) solved before "
              f"the failure; not a plan: verify and export refuse it, plot draws it with --force)", file=sys.stderr)
    if rrd is not None:
        print(f"mcdpr: the failed run's recording written to {rrd} ({n} segment(s) solved before the failure; "
              f"`mcdpr replay {rrd}` shows it)", file=sys.stderr)


def _quality_line(q) -> str:
    """One line of the quality figures of :func:`mcdpr_ompl.quality.plan_quality`."""
    def mm(v):
        return "none" if v == float("inf") else f"{v * 1000:.0f} mm"
    bound = (f" = {q.mu_min_fraction:.0%} of the bound {q.mu_bound:.2f} N" if q.mu_min_fraction is not None
             else "")
    duration = f", task duration {q.task_duration:.0f} s" if q.task_duration is not None else ""
    return (f"  quality: µ min {q.mu_min:.2f} N{bound}, µ p5 {q.mu_p5:.2f} N; clearance base-obstacle "
            f"{mm(q.clearance_base_obstacle)}, base-base {mm(q.clearance_base_base)}, cable-obstacle "
            f"{mm(q.clearance_cable_obstacle)}, base-wall {mm(q.clearance_base_wall)}; drive reversals "
            f"{q.drive_reversals}, platform detour "
            f"{q.platform_detour:.2f}, in-place turning {q.in_place_turning:.1f} rad{duration}")


def _cmd_verify(args) -> int:
    from .geometry import CollisionChecker
    from .plan import read_plan
    from .scene import load_scene
    from .validation import scene_segment_robots, validate_samples

    scene = load_scene(args.scene)
    plan = read_plan(args.plan)
    if not plan.stats.success:
        f = plan.stats.extra.get("failure")
        why = f.get("message") if isinstance(f, dict) else None
        print(f"{args.plan}: INVALID: the record of a failed run (stats.success is false), not a plan"
              + (f"; it failed at segment {f.get('segment')}: {why}" if why else ""))
        return EXIT_INFEASIBLE
    samples = plan.samples
    problems = []
    if plan.scene != scene.name:
        problems.append(f"plan is for scene {plan.scene!r}, not {scene.name!r}")
    wps = plan.waypoints
    if wps.shape[0] < 2 or not _scene_points_in_order(scene.waypoint_array, wps):
        problems.append("plan way-points do not contain the scene's way-points in order "
                        "(extra via points are allowed)")
        wps = scene.waypoint_array
    if plan.robot != scene.robot:
        problems.append("plan robot parameters differ from the scene's")
    clearance = args.clearance if args.clearance is not None else (plan.stats.clearance or 0.0)
    if not math.isfinite(clearance):
        clearance = 0.0
    robots = scene_segment_robots(scene, wps)
    if scene.has_payload or any(r != plan.robot for r in plan.segment_robots()):
        recorded = plan.segment_robots()
        for i, (want, got) in enumerate(zip(robots, recorded)):
            if want.platform_mass != got.platform_mass:
                problems.append(f"segment {i} was planned for a platform of {got.platform_mass:g} kg; the scene's "
                                f"payload makes it {want.platform_mass:g} kg")
    rep = validate_samples(samples, wps, CollisionChecker.from_scene(scene, base_margin=clearance,
                                                                     cable_margin=clearance),
                           robots=robots if any(r != scene.robot for r in robots) else None)
    if problems or not rep.ok:
        print(f"{args.plan}: INVALID" + (f" (checked with a clearance of {clearance:g} m)" if clearance else ""))
        for p in problems:
            print(f"  {p}")
        for v in rep.first(args.max_report):
            print(f"  {v}")
        if rep.counts:
            print("  counts: " + ", ".join(f"{k} {v}" for k, v in sorted(rep.counts.items())))
        return EXIT_INFEASIBLE
    print(f"{args.plan}: valid ({len(samples)} samples, µ min {samples.mu.min():.2f} N"
          + (f", clearance {clearance:g} m kept)" if clearance else ")"))
    from .quality import plan_quality
    print(_quality_line(plan_quality(plan, scene, bound=plan.stats.mu_bound)))
    return EXIT_OK


def _scene_points_in_order(scene_wps, plan_wps) -> bool:
    """Every scene way-point appears, exactly and in order, among the plan's way-points."""
    import numpy as np
    k = 0
    for w in plan_wps:
        if k < len(scene_wps) and np.array_equal(w, scene_wps[k]):
            k += 1
    return k == len(scene_wps) and np.array_equal(plan_wps[0], scene_wps[0]) and np.array_equal(plan_wps[-1], scene_wps[-1])


def _checked_plan(path, *, force: bool = False):
    """The plan file, refused (InputError) unless it is a successful plan whose samples pass the gate's
    rules against the floor, obstacles, robot and way-points it embeds (``force`` skips this)."""
    from .geometry import CollisionChecker
    from .plan import read_plan
    from .validation import validate_plan

    plan = read_plan(path)
    if force:
        return plan
    if not plan.stats.success:
        raise InputError(f"{path}: not a plan to execute (stats.success is false: a partial plan)")
    checker = CollisionChecker(plan.floor_bounds(), plan.obstacle_centers, plan.obstacle_radii, plan.obstacle_heights,
                               plan.robot, names=plan.obstacle_names)
    rep = validate_plan(plan, checker)
    if not rep.ok:
        raise InputError(f"{path}: the plan breaks a rule of the plan format: {rep.first(1)[0]} ({rep.summary()}); "
                         f"`mcdpr verify` lists them")
    return plan


def _cmd_plot(args) -> int:
    from .planfile import check_output
    from .plotting import FIGURE_SUFFIXES, plot_plan

    out = check_output(args.output, FIGURE_SUFFIXES, what="-o", inputs=[args.plan])
    plan = _checked_plan(args.plan, force=args.force)
    plot_plan(plan, out)
    print(f"figure written to {out}")
    return EXIT_OK


def _cmd_replay(args) -> int:
    from .recording import replay

    return replay(args.recording, web=args.web, port=args.port)


def _cmd_export(args) -> int:
    from .planfile import check_output
    from .trajectory import write_trajectory

    out = check_output(args.output, (".csv", ".json"), what="-o", inputs=[args.plan])
    fmt = out.suffix.lower().lstrip(".")
    if args.format is not None and args.format != fmt:
        raise InputError(f"-o {out}: the name ends in .{fmt} but --format is {args.format}")
    plan = _checked_plan(args.plan)
    traj = write_trajectory(plan, out, fmt=fmt, dwell=args.dwell, mu_dyn_min=args.mu_dyn_min)
    floor = (f"dynamic µ >= {traj.mu_dyn_min:.3f} N (min {traj.mu_dyn.min():.3f} N)"
             if math.isfinite(traj.mu_dyn_min) else f"no dynamic floor (dynamic µ min {traj.mu_dyn.min():.3f} N)")
    print(f"trajectory written to {args.output}: {len(traj.t)} steps, duration {traj.t[-1]:.2f} s, {floor}")
    return EXIT_OK


def _cmd_compare(args) -> int:
    import signal

    from .compare import DEFAULT_PLANNERS, CampaignSpec, compare_main, load_campaign_spec
    from .planfile import probe_folder

    out = Path(args.out) if args.out else Path("compare-out")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    probe_folder(out if out.is_dir() else (out.parent if str(out.parent) else Path(".")), what=f"--out {out}")
    spec = load_campaign_spec(args.spec) if args.spec else CampaignSpec()

    def pick(name, default):
        v = getattr(args, name)
        if v is not None:
            return v
        v = getattr(spec, name)
        return default if v is None else v

    if args.planners:
        planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    else:
        planners = list(spec.planners or DEFAULT_PLANNERS)
    random = spec.random
    if args.random is not None:
        random = {"count": args.random, "seed": args.random_seed or 0}
    elif args.random_seed is not None:
        raise InputError("--random-seed needs --random N (the number of random scenes)")
    scenes = list(spec.scenes) + list(args.scenes)
    if not scenes and not random:
        raise InputError("compare: no scenes: give scene files, --random N or a --spec file that lists some")
    if args.dask and args.workers is not None:
        raise InputError("--workers and --dask exclude each other (the cluster's workers run the plans)")
    # SIGTERM stops a campaign as Ctrl-C does: the finished runs stay in runs.jsonl
    try:
        previous = signal.signal(signal.SIGTERM, _interrupt)
    except ValueError:                      # not the main thread: leave signals alone
        previous = None
    try:
        return compare_main(scenes, planners, runs=pick("runs", 5), time_limit=pick("time_limit", None),
                            iterations=pick("iterations", None), out_dir=out, seed=pick("seed", 0),
                            quiet=args.quiet, workers=pick("workers", 1), dask=args.dask,
                            run_timeout=pick("run_timeout", None), resume=args.resume, restart=args.restart,
                            random=random, objective=pick("objective", None), keep_plans=args.keep_plans)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


# ------------------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    from .options import DEFAULT_CLEARANCE, OMPL_PLANNERS, GreedyParams, MarginOptions, OmplOptions, PlatformParams

    g, o, pp, m = GreedyParams(), OmplOptions(), PlatformParams(), MarginOptions()
    fmt = _HelpFormatter
    p = _Parser(prog="mcdpr", description="Path planning for Mobile Cable-Driven Parallel Robots (MoPICK).",
                epilog="Exit codes: 0 success, 1 no feasible plan (the segment and the reason are named), 2 invalid input.")
    p.add_argument("--version", action="version", version=f"mcdpr {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    c = sub.add_parser("check", help="validate a scene file and report the best µ per way-point", formatter_class=fmt)
    c.add_argument("scene", help="scene file (TOML)")
    c.add_argument("--seed", type=_seed, default=0, help="seed of the placement search")
    c.add_argument("--samples", type=_positive_int, default=4000, help="random placements tried per way-point")
    c.set_defaults(func=_cmd_check)

    c = sub.add_parser("plan", help="plan a scene and write the plan file", formatter_class=fmt,
                       description="Plan a scene. Options not given here come from the scene's [planner.greedy] and "
                                   "[planner.ompl] tables, then from the defaults shown (the scene's table wins "
                                   "over a default, a flag over both).")
    c.add_argument("scene", help="scene file (TOML)")
    c.add_argument("--planner", choices=PLANNERS, default="greedy",
                   help="segment planner; auto: per segment greedy first, then the sampling planner with its "
                        "budget, then with 5x the budget and new seeds (the flags of both apply)")
    c.add_argument("--plan-out", metavar="PLAN.json", help="write the plan here (nothing is saved without it)")
    c.add_argument("--rrd", metavar="FILE.rrd", nargs="?", const="",
                   help="also write a rerun recording (without a name: logs/<scene>-<planner>.rrd)")
    c.add_argument("--seed", type=_seed, default=0, help="seed of every random choice (numpy and OMPL)")
    c.add_argument("--base-step", type=_positive_float, metavar="M",
                   help=f"greedy: grid radius d_j of the base search [m] (default {g.base_step})")
    c.add_argument("--platform-step", type=_positive_float, metavar="M",
                   help=f"greedy: platform grid radius d_MP [m], <= 0.02 (default {pp.step})")
    c.add_argument("--max-iterations", type=_positive_int, metavar="K",
                   help=f"greedy: k_max, iterations per base search (default {g.max_iterations})")
    c.add_argument("--no-turns", action="store_true", help="greedy: no in-place turn candidates (as in the paper)")
    c.add_argument("--platform-3d", action="store_true", help="greedy: 3-D platform neighbourhood in Algorithm 2")
    c.add_argument("--no-smooth", action="store_true", help="skip the B-spline smoothing stage (raw paths, checked)")
    c.add_argument("--first-solution", action="store_true",
                   help="keep only µ > --mu-min (the first plan found, as the paper does) instead of planning each "
                        "segment with the capacity margin raised to fractions of the scene's µ bound first")
    c.add_argument("--no-optimise", action="store_true",
                   help="keep the planners' raw segments: no shortcutting, turn merging or corner smoothing after "
                        "the planner (with --first-solution and --no-smooth, the paper's Algorithm 2 output)")
    c.add_argument("--segment-floors", action="store_true",
                   help="every segment keeps its own smallest µ through the post-optimisation (by default a "
                        "segment above the plan's smallest µ is optimised again down to it, where that is faster)")
    c.add_argument("--mu-min", type=_nonnegative_float, default=0.0, metavar="N",
                   help="required capacity margin µ along the whole plan [N], >= 0")
    c.add_argument("--clearance", type=_nonnegative_float, metavar="M",
                   help="required gap [m] between the bases and the obstacles, between bases, and between the cables "
                        f"and the obstacles (default: the scene's [planner] clearance, else {DEFAULT_CLEARANCE:g} m "
                        "where a segment can keep it and none where it cannot)")
    c.add_argument("--via-spacing", type=_positive_float, metavar="M",
                   help="insert via points every M metres along clearance-maximising routes (paper, section 4); "
                        "default: none")
    c.add_argument("--no-timings", action="store_true",
                   help="leave wall-clock times out of the plan (byte-identical files for a seed)")
    c.add_argument("--ompl-planner", metavar="NAME",
                   help=f"ompl: OMPL planner, one of {', '.join(OMPL_PLANNERS)} (default {o.planner})")
    c.add_argument("--time-limit", type=_positive_float, metavar="S",
                   help=f"ompl: wall-clock cap per segment [s] (default {o.time_limit:g})")
    c.add_argument("--iterations", type=_positive_int, metavar="N",
                   help=f"ompl: iteration budget per sub-problem (default {o.iterations}); given, the raised-threshold "
                        f"tries end on their iterations too, not on their {m.trial_time_limit:g} s cap: the same seed "
                        "and budget give the same plan on any machine, unless --time-limit binds")
    c.add_argument("--base-model", choices=("reeds-shepp", "dubins"),
                   help=f"ompl: base motion, forward and backward or forward only (default {o.base_model})")
    c.add_argument("--turning-radius", type=_positive_float, metavar="M",
                   help=f"ompl: minimum turning radius of the bases [m], >= 0.02 (default {o.turning_radius})")
    c.add_argument("--objective", choices=("mu", "length", "mu+length"),
                   help=f"ompl: optimisation objective (default {o.objective})")
    c.add_argument("--no-simplify", action="store_true", help="ompl: skip OMPL's path simplification")
    c.add_argument("--log-level", choices=("warn", "info", "debug"), default="warn",
                   help="debug: let OMPL print its own messages")
    c.add_argument("--no-quality", action="store_true",
                   help="leave the quality figures (µ against its bound, clearances, reversals, detour, task "
                        "duration: about as long as planning) out of the plan's stats and the report")
    c.add_argument("--quiet", action="store_true", help="print nothing but warnings and errors")
    c.set_defaults(func=_cmd_plan)

    c = sub.add_parser("verify", help="re-check a plan file with the validation gate", formatter_class=fmt)
    c.add_argument("scene", help="the scene file the plan was made for (TOML)")
    c.add_argument("plan", help="plan file (JSON)")
    c.add_argument("--max-report", type=_positive_int, default=10, help="violations listed at most")
    c.add_argument("--clearance", type=_nonnegative_float, metavar="M",
                   help="also require this gap [m] between bases and obstacles, between bases, and between cables "
                        "and obstacles (default: the clearance the plan records, 0 for older plans)")
    c.set_defaults(func=_cmd_verify)

    c = sub.add_parser("plot", help="static top-view figure of a plan (PNG)", formatter_class=fmt)
    c.add_argument("plan", help="plan file (JSON)")
    c.add_argument("-o", "--output", required=True, help="figure file (.png, .pdf, .svg, ...)")
    c.add_argument("--force", action="store_true",
                   help="draw a plan that breaks a rule of the format or is partial (to debug it)")
    c.set_defaults(func=_cmd_plot)

    c = sub.add_parser("replay", help="open a recording in the rerun viewer", formatter_class=fmt)
    c.add_argument("recording", help="rerun recording (.rrd)")
    c.add_argument("--web", action="store_true",
                   help="serve the web viewer on 127.0.0.1 instead of opening a window (no display needed)")
    c.add_argument("--port", type=int, default=9090, help="web viewer port; the data proxy uses port + 1")
    c.set_defaults(func=_cmd_replay)

    c = sub.add_parser("compare", help="run planners on scenes, verify every plan, print and write a table",
                       formatter_class=fmt)
    c.add_argument("scenes", nargs="*", metavar="SCENE", help="scene files (TOML)")
    c.add_argument("--planners", metavar="LIST",
                   help=f"comma-separated: greedy, ompl:<Name> with Name one of {', '.join(OMPL_PLANNERS)}, "
                        "auto (the ladder of `mcdpr plan --planner auto`; auto:<Name> with another OMPL planner) "
                        "(default greedy,ompl:RRTConnect)")
    c.add_argument("--runs", type=_positive_int, help="seeded runs per sampling planner and scene (default 5)")
    c.add_argument("--time-limit", type=_positive_float, metavar="S",
                   help=f"ompl: wall-clock cap per segment [s] (default {o.time_limit:g})")
    c.add_argument("--iterations", type=_positive_int, metavar="N",
                   help=f"ompl: iteration budget per sub-problem, reproducible (default {o.iterations})")
    c.add_argument("--objective", choices=("mu", "length", "mu+length"),
                   help=f"ompl: optimisation objective of the sampling planners (default {o.objective})")
    c.add_argument("--out", metavar="DIR", default="compare-out",
                   help="folder for runs.jsonl, CSV, JSON, markdown and the OMPL benchmark logs")
    c.add_argument("--seed", type=_seed, help="first seed (runs use seed, seed + 1, ...; default 0)")
    c.add_argument("--quiet", action="store_true", help="no progress bar or line per finished run")
    c.add_argument("--keep-plans", action="store_true",
                   help="also write every verified plan to OUT/plans/<scene>_<planner>_seed<seed>.json (for "
                        "verify, plot, export)")
    g = c.add_argument_group("campaigns")
    g.add_argument("--spec", metavar="FILE",
                   help="campaign file (TOML): scenes, random, planners, runs, seed, budgets, objective, "
                        "run_timeout, workers; options given here override it")
    g.add_argument("--random", type=_positive_int, metavar="N", help="add N seeded random scenes")
    g.add_argument("--random-seed", type=_seed, metavar="S",
                   help="seed of the first random scene (scene i uses S + i; default 0)")
    g.add_argument("--workers", type=_positive_int, metavar="N",
                   help="local worker processes (default 1: this process)")
    g.add_argument("--dask", metavar="ADDRESS",
                   help="run on a Dask cluster, e.g. tcp://127.0.0.1:8786 (pip install -e '.[cluster]')")
    g.add_argument("--run-timeout", type=_positive_float, metavar="S",
                   help="wall-clock cap per run [s]; a run over it is stopped and recorded as a timeout")
    g.add_argument("--resume", action="store_true",
                   help="finish the campaign in OUT/runs.jsonl: skip the runs recorded there")
    g.add_argument("--restart", action="store_true", help="discard OUT/runs.jsonl and start the campaign afresh")
    c.set_defaults(func=_cmd_compare)

    c = sub.add_parser("export", help="time-parameterise a plan and export the trajectory", formatter_class=fmt)
    c.add_argument("plan", help="plan file (JSON)")
    c.add_argument("-o", "--output", required=True, help="trajectory file (.csv or .json)")
    c.add_argument("--format", choices=("csv", "json"),
                   help="trajectory format (default: from the extension of -o)")
    c.add_argument("--dwell", type=float, default=0.0, help="dwell time at pick/place way-points [s]")
    c.add_argument("--mu-dyn-min", type=_floor, metavar="N|off",
                   help="floor of the dynamic capacity margin (µ with the platform's acceleration) kept at every "
                        "step [N]; default half the plan's µ min; off: the acceleration limits alone")
    c.set_defaults(func=_cmd_export)
    return p


def _mu_fallback(err: UnicodeEncodeError):
    """Codec error handler: "µ" becomes "mu", anything else the stream cannot encode "?"."""
    bad = err.object[err.start:err.end]
    return "".join("mu" if ch in "µμ" else "?" for ch in bad), err.end


def _streams_fall_back_to_ascii() -> None:
    import codecs
    codecs.register_error("mcdpr_mu", _mu_fallback)
    for stream in (sys.stdout, sys.stderr):
        if stream is None:                  # closed at start-up (`mcdpr ... >&-`): print() writes nothing
            continue
        try:
            "µ".encode(stream.encoding or "ascii")
        except (UnicodeEncodeError, LookupError):
            if hasattr(stream, "reconfigure"):
                stream.reconfigure(errors="mcdpr_mu")


def main(argv: list[str] | None = None) -> int:
    _streams_fall_back_to_ascii()
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_OK
    try:
        return args.func(args)
    except PlanningFailed as exc:
        print(f"mcdpr: no feasible plan: {exc}", file=sys.stderr)
        return EXIT_INFEASIBLE
    except (InputError, McdprError) as exc:
        print(f"mcdpr: error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except OSError as exc:
        print(f"mcdpr: error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        print("mcdpr: interrupted", file=sys.stderr)
        return 130


class _PipeSafe:
    """A text stream whose reader may go away (``mcdpr plan ... | head``): once a write or flush meets
    a closed pipe, the rest of the output is dropped (the file descriptor is pointed at the null
    device, so the interpreter's last flush is quiet too) and the command goes on: its files are
    still written and its exit code is its own."""

    def __init__(self, stream):
        self._stream = stream
        self._gone = False

    def _drop(self) -> None:
        self._gone = True
        try:
            fd = self._stream.fileno()
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, fd)
            os.close(null)
        except (OSError, ValueError, AttributeError):
            pass

    def write(self, text):
        if not self._gone:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._drop()
        return len(text)

    def flush(self):
        if not self._gone:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._drop()

    def __getattr__(self, name):
        return getattr(self._stream, name)


def exit_process(code: int) -> None:
    """End the process with ``code``. Once OMPL was loaded, without the interpreter's teardown (the
    standard streams flushed first; every output must be written, closed and renamed by then):
    nanobind would otherwise print "leaked instance" reports for OMPL objects that BIT* keeps alive
    until exit, harmless but alarming. Used by the ``mcdpr`` command and the benchmark tools."""
    if "ompl" in sys.modules:
        for stream in (sys.stdout, sys.stderr):
            if stream is not None:          # closed at start-up: nothing to flush
                stream.flush()
        os._exit(code)
    sys.exit(code)


def run() -> None:
    """The ``mcdpr`` console script: :func:`main`, then :func:`exit_process` with its code.

    Standard output and error survive a reader that closes the pipe (:class:`_PipeSafe`).
    """
    sys.stdout, sys.stderr = (None if s is None else _PipeSafe(s) for s in (sys.stdout, sys.stderr))
    exit_process(main())


if __name__ == "__main__":  # pragma: no cover
    run()
