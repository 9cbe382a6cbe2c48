"""The shipped example scenes, as package data (so they work from any folder and in an installed wheel).

    from mcdpr_ompl import load_scene, plan_scene
    from mcdpr_ompl.scenes import path
    plan = plan_scene(load_scene(path("paper_fig4")))

In a checkout, the top-level ``scenes/`` folder is this folder.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["FOLDER", "names", "hard_names", "path"]

#: The folder holding the ``*.toml`` scene files.
FOLDER = Path(__file__).resolve().parent


def names() -> list[str]:
    """The names of the shipped scenes (file stems), sorted."""
    return sorted(p.stem for p in FOLDER.glob("*.toml"))


def hard_names() -> list[str]:
    """The hard scenes (``hard/<family>_<variant>``, listed in the README), sorted; ``path``
    takes these names too."""
    return sorted(f"hard/{p.stem}" for p in (FOLDER / "hard").glob("*.toml"))


def path(name: str) -> Path:
    """The file of the shipped scene ``name`` (e.g. ``"paper_fig4"``, ``"hard/forest_a"``; ``.toml`` optional).

    Raises
    ------
    InputError
        For a name that is not shipped (the message lists the names).
    """
    from ..errors import InputError

    stem = name[:-5] if name.endswith(".toml") else name
    f = FOLDER / f"{stem}.toml"
    if not f.is_file():
        raise InputError(f"no shipped scene {name!r}; shipped: {', '.join(names() + hard_names())}")
    return f
