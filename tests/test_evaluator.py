"""The shared validity evaluator (``mcdpr_ompl.evaluator.ValidityEvaluator``): collision rules and
µ > mu_min on batches, against the rules checked one configuration at a time."""

from __future__ import annotations

import numpy as np
import pytest

from mcdpr_ompl import CollisionChecker, ValidityEvaluator, parse_scene
from mcdpr_ompl.statics import capacity_margin

SCENE = parse_scene("""
name = "posts"
[floor]
bounds = [0.0, 0.0, 6.0, 6.0]
[[obstacles]]
name = "post-a"
center = [2.2, 3.0]
radius = 0.3
height = 2.0
[[obstacles]]
name = "table"
center = [3.8, 3.0]
radius = 0.4
height = 0.7
[[waypoints]]
position = [3.0, 3.0, 0.8]
[[waypoints]]
position = [3.5, 3.0, 0.8]
""")
SQUARE = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def _batch(rng, n):
    """n configurations around the middle of the floor: some collide, some hold µ, some do not."""
    p = np.column_stack([rng.uniform(2.0, 4.0, n), rng.uniform(2.0, 4.0, n), rng.uniform(0.4, 1.1, n)])
    b = np.zeros((n, 4, 3))
    b[:, :, :2] = p[:, None, :2] + rng.uniform(0.4, 1.6, (n, 1, 1)) * SQUARE + rng.normal(0, 0.3, (n, 4, 2))
    b[:, :, 2] = rng.uniform(-np.pi, np.pi, (n, 4))
    return b, p


def _one_by_one(ev, b, p):
    # the single-configuration paths of the collision rules and of µ
    return np.array([int(ev.checker.violations(b[i], p[i])) == 0 and float(capacity_margin(b[i], p[i], ev.robot))
                     > ev.mu_min for i in range(len(p))])


@pytest.mark.parametrize("mu_min", [0.0, 2.0])
def test_valid_agrees_with_the_rules_checked_one_configuration_at_a_time(mu_min):
    rng = np.random.default_rng(5)
    ev = ValidityEvaluator(CollisionChecker.from_scene(SCENE, base_margin=0.03), mu_min)
    b, p = _batch(rng, 400)
    expected = _one_by_one(ev, b, p)
    free = ev.checker.violations(b, p) == 0
    assert 0 < free.sum() < len(p) and 0 < expected.sum() < free.sum()     # every case is there
    np.testing.assert_array_equal(ev.valid(b, p), expected)
    # batches that all collide, all collision-free, and single rows
    hit, clear = np.flatnonzero(~free), np.flatnonzero(free)
    np.testing.assert_array_equal(ev.valid(b[hit], p[hit]), np.zeros(hit.size, bool))
    np.testing.assert_array_equal(ev.valid(b[clear], p[clear]), expected[clear])
    for i in (hit[0], clear[0]):
        np.testing.assert_array_equal(ev.valid(b[i:i + 1], p[i:i + 1]), expected[i:i + 1])


def test_mu_after_valid_is_the_capacity_margin_of_those_very_arrays():
    rng = np.random.default_rng(6)
    ev = ValidityEvaluator(CollisionChecker.from_scene(SCENE), 0.0)
    b, p = _batch(rng, 200)
    free = ev.checker.violations(b, p) == 0
    for rows in (np.arange(200), np.flatnonzero(free), np.flatnonzero(~free)):
        bb, pp = b[rows], p[rows]
        ev.valid(bb, pp)
        np.testing.assert_array_equal(ev.mu(bb, pp), capacity_margin(bb, pp, ev.robot))
        # other arrays with the same values: computed afresh, the same figures
        np.testing.assert_array_equal(ev.mu(bb.copy(), pp.copy()), capacity_margin(bb, pp, ev.robot))
