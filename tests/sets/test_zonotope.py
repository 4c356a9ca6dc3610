"""Zonotope: support, exact membership, containment in and disjointness from boxes, against brute force."""

from itertools import combinations, product

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

import nnltl.sets.zonotope as zmod
import nnltl.sets.zonotope_facets as facets_module
from nnltl.errors import SpecError
from nnltl.sets import Ellipsoid, Zonotope, ZonotopeUnion, make_set


def random_zonotope(rng, n, q):
    return Zonotope(rng.normal(size=n), rng.normal(size=(n, q)))


def lp_member(z: Zonotope, x: np.ndarray) -> bool:
    """Brute force: is there xi in [-1, 1]^q with c + G xi = x (feasibility LP, independent of the facets)?"""
    res = linprog(np.zeros(z.order), A_eq=z.generators, b_eq=x - z.center, bounds=[(-1, 1)] * z.order, method="highs")
    return res.status == 0


def lp_meets_box(z: Zonotope, lo, hi, dims) -> bool:
    """Brute force: is there xi in [-1, 1]^q with lo <= (c + G xi)[dims] <= hi?"""
    G, c = z.generators[dims], z.center[dims]
    res = linprog(
        np.zeros(z.order),
        A_ub=np.vstack([G, -G]),
        b_ub=np.r_[hi - c, c - lo],
        bounds=[(-1, 1)] * z.order,
        method="highs",
    )
    return res.status == 0


def zonotope_volume(z: Zonotope) -> float:
    """2^n times the sum of |det| over the n-subsets of generators."""
    n = z.dim
    return 2.0**n * sum(abs(np.linalg.det(z.generators[:, list(s)])) for s in combinations(range(z.order), n))


def vertices(z: Zonotope) -> np.ndarray:
    signs = np.array(list(product([-1.0, 1.0], repeat=z.order)))
    return z.center + signs @ z.generators.T


@pytest.mark.parametrize("n,q", [(1, 3), (2, 5), (3, 6), (4, 7)])
def test_support_is_the_max_over_vertices(n, q):
    rng = np.random.default_rng(n * 10 + q)
    z = random_zonotope(rng, n, q)
    d = rng.normal(size=(20, n))
    np.testing.assert_allclose(z.support(d), (d @ vertices(z).T).max(axis=1), rtol=1e-12, atol=1e-12)
    lo, hi = z.bounds()
    np.testing.assert_allclose(lo, vertices(z).min(axis=0))
    np.testing.assert_allclose(hi, vertices(z).max(axis=0))


@pytest.mark.parametrize("n,q", [(2, 2), (2, 6), (3, 5), (4, 8), (5, 7)])
def test_contains_points_matches_brute_force(n, q):
    rng = np.random.default_rng(100 + n * 10 + q)
    z = random_zonotope(rng, n, q)
    lo, hi = z.bounds()
    pts = rng.uniform(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo), size=(300, n))
    expected = np.array([lp_member(z, x) for x in pts])
    assert 0 < expected.sum() < len(pts)  # the test sees both answers
    np.testing.assert_array_equal(z.contains_points(pts), expected)


def test_boundary_and_inner_samples_are_inside_and_pushed_out_points_are_not():
    rng = np.random.default_rng(7)
    z = random_zonotope(rng, 4, 9)
    assert z.contains_points(z.sample(2000, rng)).all()
    d = rng.normal(size=(500, 4))
    extreme = z.center + np.where(d @ z.generators >= 0, 1.0, -1.0) @ z.generators.T
    assert z.contains_points(extreme).all()
    outside = extreme + 1e-6 * d / np.linalg.norm(d, axis=1, keepdims=True)
    assert not z.contains_points(outside).any()


def test_lp_membership_path_agrees_with_facets(monkeypatch):
    rng = np.random.default_rng(3)
    z = random_zonotope(rng, 3, 6)
    lo, hi = z.bounds()
    pts = rng.uniform(lo, hi, size=(200, 3))
    by_facets = z.contains_points(pts)
    monkeypatch.setattr(facets_module, "FACET_LIMIT", 1)
    z2 = Zonotope(z.center, z.generators)
    assert z2.facets() is None
    np.testing.assert_array_equal(z2.contains_points(pts), by_facets)


def test_warm_started_lp_membership_agrees_with_a_fresh_lp_per_point():
    rng = np.random.default_rng(12)
    z = random_zonotope(rng, 6, 40)  # far beyond FACET_LIMIT: contains_points solves LPs
    assert z.facets() is None
    d = rng.normal(size=(150, 6))
    extreme = z.center + np.where(d @ z.generators >= 0, 1.0, -1.0) @ z.generators.T
    unit = d / np.linalg.norm(d, axis=1, keepdims=True)
    lo, hi = z.bounds()
    pts = np.vstack([extreme - 1e-6 * unit, extreme + 1e-6 * unit, rng.uniform(lo, hi, size=(150, 6))])
    truth = np.array([lp_member(z, x) for x in pts])
    assert 100 < truth.sum() < len(pts) - 100  # both answers, many of them a hair from the boundary
    np.testing.assert_array_equal(zmod._lp_contains(z, pts), truth)
    flat = Zonotope(np.zeros(3), np.r_[rng.normal(size=(2, 5)), np.zeros((1, 5))])  # no xi reaches x_2 != 0
    np.testing.assert_array_equal(zmod._lp_contains(flat, np.array([[0.0, 0.0, 1e-3], [0.0, 0.0, 0.0]])), [False, True])


def test_cheap_membership_certificates_agree_with_brute_force():
    rng = np.random.default_rng(11)
    z = random_zonotope(rng, 6, 40)
    lo, hi = z.bounds()
    pts = np.vstack([z.sample(300, rng), rng.uniform(lo, hi, size=(300, 6))])
    proved_in, proved_out = zmod.cheap_membership(z, pts)
    assert proved_in.sum() > 50 and proved_out.sum() > 50  # both certificates are exercised
    truth = np.array([lp_member(z, x) for x in pts])
    assert truth[proved_in].all() and not truth[proved_out].any()


def test_flat_zonotope_membership():
    rng = np.random.default_rng(4)
    G = np.zeros((3, 4))
    G[:2] = rng.normal(size=(2, 4))  # lies in the plane x_2 = c_2
    z = Zonotope([0.0, 0.0, 1.0], G)
    inner = z.sample(200, rng)
    assert z.contains_points(inner).all()
    off_plane = inner + np.array([0.0, 0.0, 1e-6])
    assert not z.contains_points(off_plane).any()
    segment = Zonotope([1.0, 2.0], [[1.0], [1.0]])
    assert segment.contains_points(np.array([[1.5, 2.5], [0.0, 1.0]])).all()
    assert not segment.contains_points(np.array([[1.5, 2.6], [2.1, 3.1]])).any()


@pytest.mark.parametrize("seed", range(6))
def test_box_containment_and_disjointness_match_brute_force(seed):
    rng = np.random.default_rng(200 + seed)
    n, q = 3, 5
    z = random_zonotope(rng, n, q)
    verts = vertices(z)
    seen = set()
    for _ in range(60):
        dims = np.sort(rng.choice(n, size=rng.integers(1, n + 1), replace=False))
        mid = rng.normal(size=dims.size) * 2
        half = rng.uniform(0.1, 3.0, size=dims.size)
        lo, hi = mid - half, mid + half
        inside = bool(np.all((verts[:, dims] >= lo) & (verts[:, dims] <= hi)))
        assert z.is_inside_box(lo, hi, dims) == inside
        disjoint = not lp_meets_box(z, lo, hi, dims)
        assert z.is_disjoint_from_box(lo, hi, dims) == disjoint
        seen.add(disjoint)
    assert seen == {True, False}


def test_disjointness_by_lp_when_facets_are_too_many(monkeypatch):
    rng = np.random.default_rng(9)
    z = random_zonotope(rng, 2, 4)
    monkeypatch.setattr(facets_module, "FACET_LIMIT", 1)
    answers = set()
    for _ in range(40):
        mid, half = rng.normal(size=2) * 3, rng.uniform(0.1, 1.0, size=2)
        expected = not lp_meets_box(z, mid - half, mid + half, [0, 1])
        assert z.is_disjoint_from_box(mid - half, mid + half) == expected
        answers.add(expected)
    assert answers == {True, False}


def test_ellipsoid_cover_contains_the_ellipsoid_and_beats_its_box():
    rng = np.random.default_rng(11)
    for n in (2, 3, 6):
        M = rng.normal(size=(n, n))
        e = Ellipsoid(rng.normal(size=n), M @ M.T + 0.1 * np.eye(n))
        z = Zonotope.from_set(e)
        assert z.order == (4 if n == 2 else n)  # an octagon in 2-D, the principal-axes box above
        assert z.contains_points(e.sample(3000, rng)).all()
        d = rng.normal(size=(200, n))
        assert np.all(z.support(d) >= e.support(d) - 1e-12)
        assert zonotope_volume(z) < np.prod(2 * e.bounding_box().radius)  # smaller than the bounding box


def test_union_answers_for_the_union():
    a = Zonotope.from_box([0, 0], [1, 1])
    b = Zonotope.from_box([2, 0], [3, 1])
    u = ZonotopeUnion(np.array([a.center, b.center]), np.array([a.generators, b.generators]))
    np.testing.assert_allclose(u.bounds()[0], [0, 0])
    np.testing.assert_allclose(u.bounds()[1], [3, 1])
    assert u.contains_points(np.array([[0.5, 0.5], [2.5, 0.5]])).all()
    assert not u.contains_points(np.array([[1.5, 0.5]])).any()  # between the pieces: not in the union
    assert u.is_disjoint_from_box([1.2, 0.0], [1.8, 1.0])
    assert not u.is_disjoint_from_box([0.9, 0.0], [1.8, 1.0])
    assert u.is_inside_box([0, 0], [3, 1]) and not u.is_inside_box([0, 0], [2.9, 1])
    assert u.contains_points(u.sample(500, np.random.default_rng(0))).all()


def test_union_of_overlapping_high_order_pieces_matches_brute_force():
    rng = np.random.default_rng(21)
    base = random_zonotope(rng, 6, 30)  # LP path: far beyond FACET_LIMIT
    centers = base.center + 0.3 * rng.normal(size=(4, 6)) * np.abs(base.generators).sum(axis=1)
    gens = np.stack([base.generators * rng.uniform(0.6, 1.0, size=30) for _ in range(4)])
    u = ZonotopeUnion(centers, gens)
    lo, hi = u.bounds()
    pts = np.vstack([u.sample(150, rng), rng.uniform(lo, hi, size=(150, 6))])
    truth = np.array([any(lp_member(z, x) for z in u.pieces) for x in pts])
    assert 50 < truth.sum() < len(pts) - 50
    np.testing.assert_array_equal(u.contains_points(pts), truth)


def test_factory_and_bad_input():
    z = make_set({"type": "zonotope", "center": [0, 1], "generators": [[1, 0.5], [0, 1]]})
    assert isinstance(z, Zonotope) and z.order == 2
    with pytest.raises(SpecError):
        Zonotope([0, 0], [[1, 2, 3]])
    with pytest.raises(SpecError):
        Zonotope([0, np.nan], [[1], [1]])


def test_lp_membership_prints_nothing_and_leaves_stdout_alone():
    """HiGHS's banner is switched off through its own option, not by redirecting the process's fd 1."""
    import subprocess
    import sys

    code = (
        "import numpy as np; from nnltl.sets.zonotope import Zonotope, _lp_contains; "
        "z = Zonotope(np.zeros(2), np.array([[1.0, 0.5], [0.0, 1.0]])); "
        "print(_lp_contains(z, np.array([[0.1, 0.1], [3.0, 3.0]])).tolist())"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout == "[True, False]\n"


def test_lp_membership_does_not_depend_on_the_set_s_scale():
    """A diverged reach set (centre 5e15, radius 1e16) answers as the same set at unit scale does: the LP's
    rows are scaled by their radius (unscaled, HiGHS's absolute tolerances made every point outside)."""
    from nnltl.sets.zonotope import _lp_contains

    rng = np.random.default_rng(7)
    unit = Zonotope(rng.standard_normal(6) * 0.2, rng.standard_normal((6, 12)))
    points = unit.center + rng.uniform(-1.0, 1.0, (60, 6)) * np.abs(unit.generators).sum(axis=1) * 0.6
    expected = _lp_contains(unit, points)
    assert 0 < expected.sum() < len(points)  # some in, some out
    scale, shift = 1e16, 5e15
    huge = Zonotope(unit.center * scale + shift, unit.generators * scale)
    assert np.array_equal(_lp_contains(huge, points * scale + shift), expected)


def reach_like_piece(rng: np.random.Generator, steps: int = 3) -> tuple[Zonotope, np.ndarray]:
    """A 6-D zonotope built as the lp backend builds its pieces: X0's box generators pushed through a few
    affine steps, each adding relaxation generators of mixed sizes and round-off columns of ~1e-9 (those
    make HiGHS's 1e-7 tolerances coarse for the LP). Its first 6 columns are the images of X0's generators."""
    n = 6
    G = rng.standard_normal((n, n)) @ np.diag(rng.uniform(0.01, 0.5, n))
    for _ in range(steps):
        A = np.eye(n) + 0.1 * rng.standard_normal((n, n))
        relax = rng.standard_normal((n, 4)) * np.exp(rng.uniform(-6, -3, 4))
        round_off = 1e-9 * rng.uniform(0.5, 3.0, n) * rng.standard_normal((n, n))
        G = np.c_[A @ G, relax, round_off]
    return Zonotope(rng.uniform(-5.0, 5.0, n), G), G[:, :n]


def boundary_batch(z: Zonotope, box_images: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Points with an exact answer, shuffled: X0's corners' images c + G (s, 0) (inside), vertices c + G s for
    s = sign(G^T a) (inside, on the boundary), points a hair inside / outside them, c + G u for u uniform in the
    cube (inside). A hair outside, a separates: a.(x - c) = (1 + 1e-6) |G^T a|_1 > h_{Z-c}(a)."""
    corners = np.array(list(product([-1.0, 1.0], repeat=z.dim)))
    a = rng.standard_normal((60, z.dim))
    vertex = z.center + np.where(a @ z.generators >= 0, 1.0, -1.0) @ z.generators.T
    groups = [
        (z.center + corners @ box_images.T, True),
        (vertex, True),
        (z.center + (1 - 1e-6) * (vertex - z.center), True),
        (z.center + (1 + 1e-6) * (vertex - z.center), False),
        (z.center + rng.uniform(-1, 1, (60, z.order)) @ z.generators.T, True),
    ]
    points = np.vstack([p for p, _ in groups])
    truth = np.concatenate([np.full(len(p), inside) for p, inside in groups])
    order = rng.permutation(len(points))
    return points[order], truth[order]


@pytest.mark.slow  # a property test, 6 s at load 4: every point is also asked alone
@settings(max_examples=4, deadline=None)
@given(st.integers(0, 2**16))
def test_membership_of_a_point_does_not_depend_on_its_batch_and_agrees_with_its_certificate(seed):
    """6-D reach-like pieces far beyond FACET_LIMIT (the LP path): in a mixed batch, in a union with another
    piece and alone, each answer is the exact one. (HiGHS's optimum t = 1 + 2e-9 at a vertex, with the old
    threshold 1 + 1e-9, called vertices outside, some of them only in a batch.)"""
    rng = np.random.default_rng(seed)
    z, box_images = reach_like_piece(rng)
    assert z.facets() is None
    points, truth = boundary_batch(z, box_images, rng)
    far = Zonotope(z.center + 10 * np.abs(z.generators).sum(axis=1), z.generators)  # its bounding box misses z's
    union = ZonotopeUnion(np.array([far.center, z.center]), np.array([far.generators, z.generators]))
    np.testing.assert_array_equal(z.contains_points(points), truth)
    np.testing.assert_array_equal(union.contains_points(points), truth)
    np.testing.assert_array_equal(zmod._lp_contains(z, points), truth)
    alone = np.array([z.contains_points(p[None])[0] for p in points])
    np.testing.assert_array_equal(alone, truth)


def test_the_feasibility_lp_and_its_reused_certificates_agree_with_brute_force():
    """_FeasibilityLP's answers, and the certificates its last feasible xi and last ray prove for other points
    (inside: the basis solved per point; outside: the ray), are exact; both kinds prove many points of the
    clusters around a few points inside and outside (as the states of one step are)."""
    rng = np.random.default_rng(21)
    z = random_zonotope(rng, 6, 40)
    anchors = z.center + np.r_[0.8, 0.9, 1.05, 1.1][:, None] * (z.sample(4, rng)[4 * [0]] - z.center)
    lo, hi = z.bounds()
    noise = 1e-3 * (hi - lo) * rng.standard_normal((400, 6))
    pts = np.vstack([anchors[k] + noise[k::4] for k in range(4)] + [rng.uniform(lo, hi, size=(40, 6))])
    truth = np.array([lp_member(z, x) for x in pts])
    feasibility = zmod._FeasibilityLP(z)
    answers = [feasibility.decide(x) for x in pts[::10]]
    assert all(a is not None for a in answers) and np.array_equal(answers, truth[::10])
    proved_in = np.zeros(len(pts), dtype=bool)
    proved_out = np.zeros(len(pts), dtype=bool)
    for x in pts[::10]:  # the certificates of each solution in turn, tried on every point
        feasibility.decide(x)
        got_in, got_out = feasibility.reuse(pts)
        assert truth[got_in].all() and not truth[got_out].any()
        proved_in |= got_in
        proved_out |= got_out
    assert proved_in.sum() > 100 and proved_out.sum() > 100
