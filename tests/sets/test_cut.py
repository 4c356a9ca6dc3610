"""Cutting a zonotope by halfspaces: the result contains every point of the cut, and proves empty cuts empty."""

import numpy as np
import pytest

from nnltl.sets import Zonotope
from nnltl.sets.cut import cut_zonotope


@pytest.mark.parametrize("seed", range(4))
def test_the_cut_contains_every_point_of_the_zonotope_in_the_halfspaces(seed):
    rng = np.random.default_rng(seed)
    for _ in range(50):
        n, q = int(rng.integers(2, 5)), int(rng.integers(2, 8))
        c, G = rng.standard_normal(n), rng.standard_normal((n, q))
        A = rng.standard_normal((int(rng.integers(1, 4)), n))
        b = A @ c + 0.5 * rng.standard_normal(len(A)) * np.abs(A @ G).sum(axis=1)
        xi = rng.uniform(-1, 1, (4000, q))
        xi[:1000] = np.sign(xi[:1000])  # vertices
        points = c + xi @ G.T
        kept = points[np.all(points @ A.T <= b, axis=1)]
        out = cut_zonotope(c, G, A, b)
        if out is None:
            assert len(kept) == 0
        else:
            assert Zonotope(*out).contains_points(kept).all()


def test_a_box_cut_in_half_keeps_the_half():
    c, G = np.zeros(2), np.eye(2)  # the square [-1, 1]^2
    center, gens = cut_zonotope(c, G, np.array([[1.0, 0.0]]), np.array([0.0]))  # x <= 0
    lo, hi = Zonotope(center, gens).bounds([0])
    assert lo[0] == pytest.approx(-1.0) and hi[0] == pytest.approx(0.0, abs=1e-8)


def test_an_empty_cut_is_proved_empty():
    assert cut_zonotope(np.zeros(2), np.eye(2), np.array([[1.0, 0.0]]), np.array([-1.5])) is None
