"""The zonotope step of the lp backend (plugins/reach/symbolic.py): what order reduction has boxed is mapped exactly."""

import numpy as np

from nnltl.problem.layers import Dense
from nnltl.problem.plant import LinearSystem
from nnltl_plugins.reach.symbolic import ZonotopeBatch, reduce_order, step


def test_a_boxed_remainder_is_rotated_not_re_boxed_each_step():
    """A 45-degree rotation (x 0.99) of a set held only in the pad box: after 8 steps (a full turn) the set is the
    square again, shrunk by 0.99^8. Re-boxing the pad's image each step would widen it by 1.41 per step (16x)."""
    angle, shrink = np.pi / 4, 0.99
    A = shrink * np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    system = LinearSystem.create(A, np.zeros((2, 1)), [-1.0], [1.0])
    layers = [Dense.of(np.zeros((1, 2)), np.zeros(1))]  # u = 0
    z = ZonotopeBatch(
        np.zeros((1, 2)), np.zeros((1, 2, 0)), np.array([[1.0, 0.5]]), np.zeros((1, 2, 0)), np.zeros((1, 1, 0))
    )
    round_off = (1e-12, 1e-12)
    for t in range(8):
        z = reduce_order(step(z, layers, system, t, "parallel", round_off), max_generators=6)
    radius = np.abs(z.full_generators()[0]).sum(axis=1)
    assert np.allclose(radius, shrink**8 * np.array([1.0, 0.5]), rtol=1e-9, atol=1e-9), radius
