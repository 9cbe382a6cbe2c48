"""mcdpr_ompl: path planning for Mobile Cable-Driven Parallel Robots (MoPICK).

The public names below are loaded on first use (PEP 562), so ``import mcdpr_ompl`` and the
command line's start-up (``mcdpr --help``, ``mcdpr replay``) load neither ompl, scipy nor shapely.

    from mcdpr_ompl import PlanOptions, load_scene, plan_scene
    plan = plan_scene("scenes/paper_fig4.toml")          # a validated Plan
    plan.write("paper_fig4.json")
"""

from importlib import import_module

__version__ = "0.1.0"

#: public name -> module that defines it
_NAMES = {
    "GRAVITY": "robot", "Robot": "robot",
    "McdprError": "errors", "InputError": "errors", "SceneError": "errors", "PlanFileError": "errors",
    "PlanningFailed": "errors",
    "cable_vectors": "statics", "capacity_margin": "statics", "capacity_margin_one": "statics",
    "capacity_margin_dynamic": "statics", "capacity_margin_wrench": "statics", "required_force": "statics",
    "tension_caps_from_tipping": "statics", "tension_distribution": "statics", "TensionDistribution": "statics",
    "Scene": "scene", "Obstacle": "scene", "Waypoint": "scene", "load_scene": "scene", "parse_scene": "scene",
    "check_scene": "scene",
    "CollisionChecker": "geometry", "Rule": "geometry",
    "ValidityEvaluator": "evaluator",
    "GreedyParams": "options", "PlatformParams": "options", "OmplOptions": "options",
    "SmoothingOptions": "options", "MarginOptions": "options", "OptimiseOptions": "options",
    "AutoOptions": "options", "DEFAULT_CLEARANCE": "options", "PlanOptions": "options", "iteration_bound": "options",
    "Plan": "plan", "Samples": "plan", "SegmentRecord": "plan", "PlanStats": "plan", "GreedyHistory": "plan",
    "OmplHistory": "plan", "read_plan": "plan", "write_plan": "plan",
    "SegmentTask": "task", "SegmentPlan": "task", "SegmentPlanner": "task", "Status": "task", "ProgressEvent": "task",
    "optimise_segment": "optimise", "path_duration": "timing",
    "plan_scene": "pipeline", "ladder": "pipeline", "Rung": "pipeline",
    "sealed_off": "waypoints", "line_blockers": "waypoints",
    "ValidationReport": "validation", "validate_samples": "validation", "validate_plan": "validation",
    "run_comparison": "compare", "ComparisonResult": "compare", "RunRecord": "compare",
    "CampaignSpec": "compare", "load_campaign_spec": "compare", "run_identity": "compare",
    "Job": "campaign", "Outcome": "campaign", "RunStore": "campaign", "run_jobs": "campaign",
    "campaign_scenes": "random_scene",
    "plan_quality": "quality", "PlanQuality": "quality", "mu_bound": "quality",
    "time_parameterise": "trajectory", "export_trajectory": "trajectory", "write_trajectory": "trajectory",
    "Trajectory": "trajectory",
    "plot_plan": "plotting", "write_recording": "recording",
}

__all__ = ["__version__", *_NAMES]


def __getattr__(name: str):
    module = _NAMES.get(name)
    if module is None:
        raise AttributeError(f"module 'mcdpr_ompl' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
