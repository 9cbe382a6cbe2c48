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
]
