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


def test_a_cut_beyond_which_the_coefficient_box_spills_is_tight_along_the_normal(rng):
    """Square plus a diagonal generator, cut at x <= 0: the coefficient ranges alone reach x = 1 (xi_1 <= 0.5,
    xi_3 free), eliminating xi_1 gives the cut's exact extent along x, [-1.5, 0]."""
    c, G = np.zeros(2), np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5]])
    out = cut_zonotope(c, G, np.array([[1.0, 0.0]]), np.array([0.0]))
    lo, hi = Zonotope(*out).bounds()
    assert hi[0] == pytest.approx(0.0, abs=1e-8) and lo[0] == pytest.approx(-1.5)
    assert hi[1] == pytest.approx(1.5, abs=1e-8)  # no wider than Z along y
    xi = rng.uniform(-1, 1, (4000, 3))
    xi[:1000] = np.sign(xi[:1000])
    points = c + xi @ G.T
    assert Zonotope(*out).contains_points(points[points[:, 0] <= 0]).all()


@pytest.mark.parametrize("seed", range(3))
def test_cuts_to_box_cells_and_their_complements_contain_every_sampled_point(seed):
    """As the tube cuts pieces: inside a box (all its facets) or beyond one facet, many generators."""
    rng = np.random.default_rng(seed)
    for _ in range(30):
        n, q = 3, int(rng.integers(4, 12))
        c, G = rng.normal(0, 0.3, n), rng.normal(0, 0.3, (n, q))
        lo, hi = rng.normal(0, 0.3, n) - 0.2, rng.normal(0, 0.3, n) + 0.2
        eye = np.eye(n)
        if rng.random() < 0.5:
            A, b = np.r_[eye, -eye], np.r_[hi, -lo]
        else:
            d = int(rng.integers(n))
            A, b = -eye[d:d + 1], -hi[d:d + 1]  # beyond the facet x_d = hi_d
        xi = rng.uniform(-1, 1, (6000, q))
        xi[:1500] = np.sign(xi[:1500])
        points = c + xi @ G.T
        kept = points[np.all(points @ A.T <= b, axis=1)]
        out = cut_zonotope(c, G, A, b)
        if out is None:
            assert len(kept) == 0
        else:
            assert Zonotope(*out).contains_points(kept).all()
