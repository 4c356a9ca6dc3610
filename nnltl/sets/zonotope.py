"""Zonotopes {c + G xi : xi in [-1, 1]^p}: exact under linear maps, exact support function."""

from __future__ import annotations

from itertools import combinations

import numpy as np

from nnltl.errors import SpecError
from nnltl.sets.base import ConvexSet, Dims, _dims

# Relative slack of the exact tests, a few hundred ulps of the numbers compared: points that
# sample() puts on the boundary must test inside despite the round-off of c + G xi.
_REL_TOL = 1e-12
# Zonotopes with more (n-1)-subsets of generators than this are tested by LP, not by facets.
FACET_LIMIT = 20000


class Zonotope(ConvexSet):
    """{c + G xi : |xi|_inf <= 1}; `generators` is the n x p matrix G (zero columns are dropped)."""

    def __init__(self, center, generators):
        c = np.atleast_1d(np.asarray(center, dtype=float))
        G = np.asarray(generators, dtype=float)
        if G.ndim == 1 and c.size == 1:
            G = G[None, :]
        if c.ndim != 1 or G.ndim != 2 or G.shape[0] != c.size:
            raise SpecError(f"zonotope generators must be a {c.size} x p matrix, got shape {G.shape}")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(G))):
            raise SpecError("zonotope centre and generators must be finite numbers")
        self._center = c
        self.generators = G[:, np.any(G != 0.0, axis=0)]
        self._facets: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def from_box(cls, lo, hi) -> "Zonotope":
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        return cls((lo + hi) / 2, np.diag((hi - lo) / 2))

    @classmethod
    def from_set(cls, s: ConvexSet, ellipsoid_generators: int | None = None) -> "Zonotope":
        """The zonotope itself, a box's exact zonotope, or an ellipsoid's enclosing zonotope."""
        from nnltl.sets.box import Box
        from nnltl.sets.ellipsoid import Ellipsoid

        if isinstance(s, Zonotope):
            return s
        if isinstance(s, Box):
            return cls.from_box(s.lo, s.hi)
        if isinstance(s, Ellipsoid):
            from nnltl.sets.ellipsoid_cover import enclosing_zonotope

            return enclosing_zonotope(s, ellipsoid_generators)
        raise SpecError(f"no zonotope form of a {type(s).__name__}")

    @property
    def dim(self) -> int:
        return self._center.size

    @property
    def center(self) -> np.ndarray:
        return self._center

    @property
    def order(self) -> int:
        """Number of generators p."""
        return self.generators.shape[1]

    def support(self, directions: np.ndarray) -> np.ndarray:
        d = np.atleast_2d(directions)
        return d @ self._center + np.abs(d @ self.generators).sum(axis=1)

    def bounds(self, dims: Dims = None) -> tuple[np.ndarray, np.ndarray]:
        idx = _dims(dims, self.dim)
        rad = np.abs(self.generators[idx]).sum(axis=1)
        return self._center[idx] - rad, self._center[idx] + rad

    def project(self, dims: Dims) -> "Zonotope":
        idx = _dims(dims, self.dim)
        return Zonotope(self._center[idx], self.generators[idx])

    # ---- exact membership ---------------------------------------------------------------------
    def facets(self) -> tuple[np.ndarray, np.ndarray] | None:
        """H-representation (H, h) with Z = {x : H x <= h}, or None (flat zonotope or too many facets)."""
        if self._facets is None:
            self._facets = _facets(self._center, self.generators)
        return self._facets if self._facets[0].size else None

    def contains_points(self, points: np.ndarray) -> np.ndarray:
        """Exact membership: bounding-box rejection, then facets (or one LP per undecided point)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        lo, hi = self.bounds()
        slack = _REL_TOL * (np.abs(lo) + np.abs(hi) + 1.0)
        inside = np.all((p >= lo - slack) & (p <= hi + slack), axis=1)
        todo = np.flatnonzero(inside)
        if todo.size == 0 or self.dim == 1:
            return inside  # in one dimension the interval test is exact
        if self.order <= 1:
            return inside & _on_segment(self, p)
        certain_in, certain_out = cheap_membership(self, p[todo])
        inside[todo[certain_out]] = False
        todo = todo[~(certain_in | certain_out)]
        if todo.size == 0:
            return inside
        hrep = self.facets()
        if hrep is not None:
            H, h = hrep
            half = len(H) // 2  # facets come in pairs +-a: test |a.(x - c)| <= h_{Z-c}(a) once
            a, r = H[:half], h[:half] - H[:half] @ self._center
            limit = r + _REL_TOL * (np.abs(a) @ np.abs(self._center) + r + 1.0)
            for chunk in np.array_split(todo, max(1, todo.size * half // 2_000_000)):
                inside[chunk] = np.all(np.abs((p[chunk] - self._center) @ a.T) <= limit, axis=1)
            return inside
        inside[todo] = _lp_contains(self, p[todo])
        return inside

    def is_disjoint_from_box(self, lo, hi, dims: Dims = None) -> bool:
        idx = _dims(dims, self.dim)
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        slo, shi = self.bounds(idx)
        if np.any(shi < lo) or np.any(slo > hi):
            return True
        return super().is_disjoint_from_box(lo, hi, idx)

    def _separating_direction(self, lo, hi, idx):
        """Z and the box are disjoint iff 0 is outside Z (+) (-box); a violated facet of that sum separates."""
        minkowski = Zonotope(self._center[idx] - (lo + hi) / 2, np.c_[self.generators[idx], np.diag((hi - lo) / 2)])
        hrep = minkowski.facets()
        if hrep is not None:
            H, h = hrep
            worst = int(np.argmin(h))
            return H[worst] if h[worst] < 0 else None
        return _lp_separating_direction(minkowski)

    # ---- sampling, conversion -----------------------------------------------------------------
    def sample(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """Extreme points along random directions (a quarter of the budget) and random xi inside."""
        n, q = self.dim, self.order
        if q == 0:
            return np.repeat(self._center[None], count, axis=0)
        n_ext = count // 4
        xi = rng.uniform(-1.0, 1.0, size=(count, q))
        d = rng.standard_normal((n_ext, n))
        xi[:n_ext] = np.where(d @ self.generators >= 0, 1.0, -1.0)
        return self._center + xi @ self.generators.T

    def affine(self, M: np.ndarray, offset: np.ndarray | None = None) -> "Zonotope":
        """The exact image {M x + offset : x in Z}."""
        M = np.asarray(M, float)
        c = M @ self._center + (0.0 if offset is None else np.asarray(offset, float))
        return Zonotope(c, M @ self.generators)

    def __repr__(self) -> str:
        return f"Zonotope(center={np.round(self._center, 4).tolist()}, order={self.order})"

    def to_dict(self) -> dict:
        return {"type": "zonotope", "center": self._center.tolist(), "generators": self.generators.tolist()}


def _on_segment(z: Zonotope, p: np.ndarray) -> np.ndarray:
    """Membership in a zonotope of at most one generator (a point or a segment) in n >= 2 dims."""
    if z.order == 0:
        return np.all(np.abs(p - z.center) <= _REL_TOL * (np.abs(z.center) + 1.0), axis=1)
    g = z.generators[:, 0]
    t = (p - z.center) @ g / (g @ g)
    residual = p - z.center - np.outer(t, g)
    scale = np.abs(z.center) + np.abs(g) + 1.0
    return (np.abs(t) <= 1.0 + _REL_TOL) & np.all(np.abs(residual) <= _REL_TOL * 10 * scale, axis=1)


def cheap_membership(z: Zonotope, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Masks of points proved inside, and proved outside, without facets or LPs (the rest is undecided).

    Inside: the least-norm coordinates xi = G^+ (x - c) reproduce x and satisfy |xi|_inf <= 1.
    Outside: the direction a = x - c separates, a.(x - c) > h_{Z-c}(a) = |a^T G|_1.
    """
    G, d = z.generators, p - z.center
    xi = d @ np.linalg.pinv(G).T
    scale = np.abs(z.center) + np.abs(G).sum(axis=1) + 1.0
    reproduces = np.all(np.abs(xi @ G.T - d) <= _REL_TOL * 10 * scale, axis=1)
    proved_in = reproduces & (np.abs(xi).max(axis=1, initial=0.0) <= 1.0)
    along = np.einsum("ij,ij->i", d, d)
    support = np.abs(d @ G).sum(axis=1)
    proved_out = along > support + _REL_TOL * (along + support + 1.0)
    return proved_in, proved_out & ~proved_in


def _lp_contains(z: Zonotope, points: np.ndarray) -> np.ndarray:
    """Exact membership by LP, min t s.t. G xi = x - c (each row scaled by its radius), |xi| <= t; inside iff t <= 1.

    One HiGHS model is built per call and re-solved for each point with only the equality bounds
    changed (warm-started dual simplex), several times faster than a fresh LP per point. An LP
    that ends neither optimal nor infeasible is re-solved from scratch once. If it still does,
    the point counts as outside, so a validation reports it rather than hiding it.
    """
    import highspy
    import scipy.sparse as sp

    # each equality row divided by that dimension's radius: the same constraints, at a scale HiGHS's absolute
    # tolerances fit whatever the set's size (a diverged set of radius 1e16 made every point "outside")
    radius = np.abs(z.generators).sum(axis=1)
    row_scale = np.where(radius > 0, radius, 1.0)
    G = z.generators / row_scale[:, None]
    n, q = G.shape
    inf = highspy.kHighsInf
    rows = sp.vstack([sp.hstack([sp.csr_matrix(G), sp.csr_matrix((n, 1))]),  # G xi = x - c
                      sp.hstack([sp.eye(q), -np.ones((q, 1))]),               # xi_j - t <= 0
                      sp.hstack([-sp.eye(q), -np.ones((q, 1))])], format="csc")  # -xi_j - t <= 0
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = q + 1, n + 2 * q
    lp.col_cost_ = np.r_[np.zeros(q), 1.0]
    lp.col_lower_, lp.col_upper_ = np.r_[np.full(q, -inf), 0.0], np.full(q + 1, inf)
    lp.row_lower_, lp.row_upper_ = np.r_[np.zeros(n), np.full(2 * q, -inf)], np.zeros(n + 2 * q)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = q + 1, n + 2 * q
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = rows.indptr, rows.indices, rows.data
    solver = _quiet_highs()
    solver.passModel(lp)
    eq_rows = np.arange(n, dtype=np.int32)
    out = np.zeros(len(points), dtype=bool)
    decided = (highspy.HighsModelStatus.kOptimal, highspy.HighsModelStatus.kInfeasible)
    for k, d in enumerate((np.asarray(points, dtype=float) - z.center) / row_scale):
        solver.changeRowsBounds(n, eq_rows, d, d)
        solver.run()
        if solver.getModelStatus() not in decided:  # once more from scratch, without the warm start
            solver.clearSolver()
            solver.run()
        out[k] = (solver.getModelStatus() == highspy.HighsModelStatus.kOptimal
                  and solver.getInfo().objective_function_value <= 1.0 + 1e-9)
    return out


def _quiet_highs():
    """A HiGHS instance with its output off from the start, through highspy's own option.

    `Highs.__init__` registers its callbacks (`enableCallbacks`), and that is where HiGHS prints
    its banner unless output is already off; the override turns it off first. No file
    descriptor or global state of the process is touched.
    """
    import highspy

    class QuietHighs(highspy.Highs):
        def enableCallbacks(self) -> None:
            self.silent()
            super().enableCallbacks()

    return QuietHighs()


def _facets(c: np.ndarray, G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Facets (H, h) of a full-dimensional zonotope, empty if it is flat or has too many facets.

    A zonotope whose generators split into groups acting on disjoint sets of coordinates is the
    product of lower-dimensional zonotopes (decoupled dynamics give such sets): its facets are
    those of the factors. Within a factor every (n-1)-subset of generators of rank n-1 spans a
    facet pair; duplicates (coplanar subsets) are kept once.
    """
    n = G.shape[0]
    empty = (np.empty((0, n)), np.empty(0))
    blocks = _blocks(G)
    if sum(_n_choose(len(gens), len(dims) - 1) for dims, gens in blocks) > FACET_LIMIT:
        return empty
    rows = []
    for dims, gens in blocks:
        normals = _block_normals(G[np.ix_(dims, gens)])
        if normals is None:
            return empty
        lifted = np.zeros((len(normals), n))
        lifted[:, dims] = normals
        rows.append(lifted)
    H = np.vstack(rows)
    H = np.vstack([H, -H])
    return H, H @ c + np.abs(H @ G).sum(axis=1)


def _blocks(G: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Groups (coordinates, generators) of the coupling graph of G."""
    from scipy.sparse.csgraph import connected_components

    nz = G != 0.0
    _, label = connected_components(nz.astype(float) @ nz.T.astype(float) > 0, directed=False)
    out = []
    for k in range(label.max() + 1):
        dims = np.flatnonzero(label == k)
        out.append((dims, np.flatnonzero(nz[dims].any(axis=0))))
    return out


def _block_normals(G: np.ndarray) -> np.ndarray | None:
    """Unit facet normals of {G xi} (one of each +- pair), or None when G (n >= 2 rows) has rank < n."""
    n, q = G.shape
    if n == 1:
        return np.ones((1, 1))  # with no generator the test |x - c| <= 0 pins the coordinate
    if q < n or np.linalg.matrix_rank(G) < n:
        return None
    subsets = np.array(list(combinations(range(q), n - 1)))
    M = G[:, subsets].transpose(1, 0, 2)  # (k, n, n-1)
    normals = np.empty((len(subsets), n))
    for i in range(n):  # generalised cross product: normal_i = (-1)^i det(M without row i)
        normals[:, i] = (-1) ** i * np.linalg.det(np.delete(M, i, axis=1))
    norm = np.linalg.norm(normals, axis=1)
    keep = norm > 1e-12 * norm.max()
    normals = normals[keep] / norm[keep, None]
    first = np.argmax(np.abs(normals) > 1e-9, axis=1)  # canonical sign: first clear entry positive
    normals *= np.sign(normals[np.arange(len(normals)), first])[:, None]
    return np.unique(np.round(normals, 12), axis=0)


def _n_choose(q: int, k: int) -> int:
    from math import comb

    return comb(q, k)


def _lp_separating_direction(z: Zonotope) -> np.ndarray | None:
    """argmin_{|d|_inf <= 1} h_Z(d) by LP; a direction with h_Z(d) < 0 shows 0 is outside Z."""
    from scipy.optimize import linprog

    G = z.generators
    n, q = G.shape
    # variables [d (n), s (q)] with s_j >= |d.g_j|; minimise d.c + sum s
    A_ub = np.block([[G.T, -np.eye(q)], [-G.T, -np.eye(q)]])
    res = linprog(
        np.r_[z.center, np.ones(q)], A_ub=A_ub, b_ub=np.zeros(2 * q), bounds=[(-1, 1)] * n + [(0, None)] * q, method="highs"
    )
    if res.status != 0 or res.fun >= 0:
        return None
    return res.x[:n]
