"""mcdpr_ompl: path planning for Mobile Cable-Driven Parallel Robots (MoPICK)."""

from .errors import InputError, McdprError, PlanFileError, PlanningFailed, SceneError
from .robot import GRAVITY, Robot
from .statics import (
    TensionDistribution,
    cable_vectors,
    capacity_margin,
    capacity_margin_one,
    tension_caps_from_tipping,
    tension_distribution,
)

from .scene import Obstacle, Scene, Waypoint, load_scene, parse_scene
from .geometry import CollisionChecker, Rule
from .options import GreedyParams, OmplOptions, PlanOptions, PlatformParams, SmoothingOptions
from .pipeline import plan_scene
from .validation import ValidationReport, validate_samples
from .planfile import read_plan, write_plan

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "GRAVITY",
    "Robot",
    "McdprError",
    "InputError",
    "SceneError",
    "PlanFileError",
    "PlanningFailed",
    "cable_vectors",
    "capacity_margin",
    "capacity_margin_one",
    "tension_caps_from_tipping",
    "tension_distribution",
    "TensionDistribution",
    "Scene",
    "Obstacle",
    "Waypoint",
    "load_scene",
    "parse_scene",
    "CollisionChecker",
    "Rule",
    "GreedyParams",
    "PlatformParams",
    "PlanOptions",
    "OmplOptions",
    "SmoothingOptions",
    "plan_scene",
    "ValidationReport",
    "validate_samples",
    "read_plan",
    "write_plan",
]
