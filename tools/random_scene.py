"""Seeded random scene files: a shortcut for ``python -m mcdpr_ompl.random_scene``.

Usage::

    python tools/random_scene.py --seed 3 --obstacles 4 --waypoints 3 [--size 4 4 | --size-range 3 5] [-o FILE]

The generator lives in :mod:`mcdpr_ompl.random_scene` (``generate``, ``campaign_scenes``).
"""

from __future__ import annotations

import sys

from mcdpr_ompl.random_scene import generate, main  # noqa: F401  (re-exported for scripts)

if __name__ == "__main__":
    sys.exit(main())
