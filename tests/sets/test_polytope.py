"""Polytope (H-representation): support, membership, box containment and disjointness against brute force."""

from itertools import combinations

import numpy as np
import pytest
from scipy.optimize import linprog

from nnltl.errors import SpecError
from nnltl.sets import Polytope, Zonotope, make_set
from nnltl.sets.polytope import template_directions


def random_polytope(rng, n, k):
    """A random polytope around a random centre: k random facets plus a bounding box."""
    H = rng.normal(size=(k, n))
    c = rng.normal(size=n)
    h = H @ c + rng.uniform(0.3, 1.5, size=k)
    return Polytope(np.vstack([H, np.eye(n), -np.eye(n)]), np.r_[h, c + 2, 2 - c])


def vertices(p: Polytope) -> np.ndarray:
    """Brute force: every n-subset of facets whose intersection point satisfies all inequalities."""
    n = p.dim
    out = []
    for rows in combinations(range(len(p.h)), n):
        M = p.H[list(rows)]
        if abs(np.linalg.det(M)) < 1e-10:
            continue
        x = np.linalg.solve(M, p.h[list(rows)])
        if np.all(p.H @ x <= p.h + 1e-9):
            out.append(x)
    return np.array(out)


@pytest.mark.parametrize("n,k", [(2, 5), (3, 6), (5, 14)])  # (5, 14): 24 facets, the support by LP (not enumerated)
def test_support_and_bounds_match_vertices(n, k):
    rng = np.random.default_rng(n + k)
    p = random_polytope(rng, n, k)
    V = vertices(p)
    d = rng.normal(size=(20, n))
    np.testing.assert_allclose(p.support(d), (d @ V.T).max(axis=1), rtol=1e-7, atol=1e-7)
    assert np.all(p.support(d) >= (d @ V.T).max(axis=1))  # padded outward, never inward
    lo, hi = p.bounds()
    assert np.all(lo <= V.min(axis=0)) and np.all(hi >= V.max(axis=0))


def test_contains_points_is_exact_and_samples_are_inside():
    rng = np.random.default_rng(5)
    p = random_polytope(rng, 3, 8)
    pts = rng.uniform(-3, 3, size=(2000, 3))
    np.testing.assert_array_equal(p.contains_points(pts), np.all(pts @ p.H.T <= p.h, axis=1))
    s = p.sample(1000, rng)
    assert p.contains_points(s).all()
    boundary = s[:250]
    assert np.all(np.min(p.h - boundary @ p.H.T, axis=1) < 1e-9)  # a quarter lies on the boundary


@pytest.mark.parametrize("seed", range(4))
def test_box_containment_and_disjointness_match_brute_force(seed):
    rng = np.random.default_rng(40 + seed)
    n = 3
    p = random_polytope(rng, n, 6)
    V = vertices(p)
    answers = set()
    for _ in range(30):
        dims = np.sort(rng.choice(n, size=rng.integers(1, n + 1), replace=False))
        mid, half = rng.normal(size=dims.size) * 1.5, rng.uniform(0.1, 2.0, size=dims.size)
        lo, hi = mid - half, mid + half
        if np.any(np.abs(V[:, dims] - lo) < 1e-6) or np.any(np.abs(V[:, dims] - hi) < 1e-6):
            continue  # a vertex on the box's face: the LP pad decides, not geometry
        assert p.is_inside_box(lo, hi, dims) == bool(np.all((V[:, dims] >= lo) & (V[:, dims] <= hi)))
        A = np.vstack([p.H, np.eye(n)[dims], -np.eye(n)[dims]])
        meets = (
            linprog(np.zeros(n), A_ub=A, b_ub=np.r_[p.h, hi, -lo], bounds=[(None, None)] * n, method="highs").status
            == 0
        )
        assert p.is_disjoint_from_box(lo, hi, dims) == (not meets)
        answers.add(meets)
    assert answers == {True, False}


def test_template_of_a_zonotope_contains_it():
    rng = np.random.default_rng(2)
    z = Zonotope(rng.normal(size=3), rng.normal(size=(3, 5)))
    d = template_directions(3, "octagon")
    p = Polytope(d, z.support(d))
    assert len(p.h) == 6 + 12
    assert p.contains_points(z.sample(2000, rng)).all()


def test_bad_polytopes_are_spec_errors():
    with pytest.raises(SpecError, match="empty"):
        Polytope([[1.0], [-1.0]], [0.0, -1.0])
    with pytest.raises(SpecError, match="unbounded"):
        Polytope([[1.0, 0.0], [0.0, 1.0]], [1.0, 1.0])
    with pytest.raises(SpecError, match="shapes"):
        Polytope([[1.0, 0.0]], [1.0, 2.0])
    with pytest.raises(SpecError, match="template"):
        template_directions(2, "hexagon")
    p = make_set({"type": "polytope", "H": [[1, 0], [-1, 0], [0, 1], [0, -1]], "h": [1, 1, 1, 1]})
    assert isinstance(p, Polytope) and p.contains_points(np.array([[0.5, -0.5]])).all()
