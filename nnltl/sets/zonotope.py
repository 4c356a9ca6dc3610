"""Zonotopes {c + G xi : xi in [-1, 1]^p}: exact under linear maps, exact support function."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from nnltl.errors import SpecError
from nnltl.sets.base import Box, ConvexSet, Dims, _dims
from nnltl.sets.ellipsoid import Ellipsoid
from nnltl.sets.ellipsoid_cover import enclosing_generators
from nnltl.sets.zonotope_facets import facets

if TYPE_CHECKING:
    import highspy

# Relative slack of the exact tests, a few hundred ulps of the numbers compared: points that
# sample() puts on the boundary must test inside despite the round-off of c + G xi.
_REL_TOL = 1e-12
# Zonotopes with more (n-1)-subsets of generators than this are tested by LP, not by facets.


class Zonotope(ConvexSet):
    """{c + G xi : |xi|_inf <= 1}; `generators` is the n x p matrix G (zero columns are dropped)."""

    def __init__(self, center: npt.ArrayLike, generators: npt.ArrayLike) -> None:
        c = np.atleast_1d(np.asarray(center, dtype=float))
        G = np.asarray(generators, dtype=float)
        if G.ndim == 1 and c.size == 1:
            G = G[None, :]
        if c.ndim != 1 or G.ndim != 2 or G.shape[0] != c.size:
            raise SpecError(f"zonotope generators must be a {c.size} x p matrix, got shape {G.shape}")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(G))):
            raise SpecError("zonotope centre and generators must be finite numbers")
        self._center: npt.NDArray[np.float64] = c
        self.generators: npt.NDArray[np.float64] = G[:, np.any(G != 0.0, axis=0)]
        self._facets: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None = None

    @classmethod
    def from_box(cls, lo: npt.ArrayLike, hi: npt.ArrayLike) -> Zonotope:
        low, high = np.asarray(lo, float), np.asarray(hi, float)
        return cls((low + high) / 2, np.diag((high - low) / 2))

    @classmethod
    def from_set(cls, s: ConvexSet, ellipsoid_generators: int | None = None) -> Zonotope:
        """The zonotope itself, a box's exact zonotope, or an ellipsoid's enclosing zonotope."""
        if isinstance(s, Zonotope):
            return s
        if isinstance(s, Box):
            return cls.from_box(s.lo, s.hi)
        if isinstance(s, Ellipsoid):
            return cls(s.center, enclosing_generators(s, ellipsoid_generators))
        raise SpecError(f"no zonotope form of a {type(s).__name__}")

    @property
    def dim(self) -> int:
        return self._center.size

    @property
    def center(self) -> npt.NDArray[np.float64]:
        return self._center

    @property
    def order(self) -> int:
        """Number of generators p."""
        return int(self.generators.shape[1])

    def support(self, directions: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        d = np.atleast_2d(directions)
        spread: npt.NDArray[np.float64] = np.abs(d @ self.generators).sum(axis=1)
        return d @ self._center + spread

    def bounds(self, dims: Dims = None) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        idx = _dims(dims, self.dim)
        rad: npt.NDArray[np.float64] = np.abs(self.generators[idx]).sum(axis=1)
        return self._center[idx] - rad, self._center[idx] + rad

    def project(self, dims: Dims) -> Zonotope:
        idx = _dims(dims, self.dim)
        return Zonotope(self._center[idx], self.generators[idx])

    # ---- exact membership ---------------------------------------------------------------------
    def facets(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None:
        """H-representation (H, h) with Z = {x : H x <= h}, or None (flat zonotope or too many facets)."""
        if self._facets is None:
            self._facets = facets(self._center, self.generators)
        return self._facets if self._facets[0].size else None

    def contains_points(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """Exact membership: bounding-box rejection, cheap certificates, then facets (or _lp_contains)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        lo, hi = self.bounds()
        slack = _REL_TOL * (np.abs(lo) + np.abs(hi) + 1.0)
        inside: npt.NDArray[np.bool_] = np.all((p >= lo - slack) & (p <= hi + slack), axis=1)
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

    def is_disjoint_from_box(self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64], dims: Dims = None) -> bool:
        idx = _dims(dims, self.dim)
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        slo, shi = self.bounds(idx)
        if np.any(shi < lo) or np.any(slo > hi):
            return True
        return super().is_disjoint_from_box(lo, hi, idx)

    def _separating_direction(
        self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64], idx: npt.NDArray[np.intp]
    ) -> npt.NDArray[np.float64] | None:
        """Z and the box are disjoint iff 0 is outside Z (+) (-box); a violated facet of that sum separates."""
        minkowski = Zonotope(self._center[idx] - (lo + hi) / 2, np.c_[self.generators[idx], np.diag((hi - lo) / 2)])
        hrep = minkowski.facets()
        if hrep is not None:
            H, h = hrep
            worst = int(np.argmin(h))
            return H[worst] if h[worst] < 0 else None
        return _lp_separating_direction(minkowski)

    # ---- sampling, conversion -----------------------------------------------------------------
    def sample(self, count: int, rng: np.random.Generator) -> npt.NDArray[np.float64]:
        """Extreme points along random directions (a quarter of the budget) and random xi inside."""
        n, q = self.dim, self.order
        if q == 0:
            return np.repeat(self._center[None], count, axis=0)
        n_ext = count // 4
        xi = rng.uniform(-1.0, 1.0, size=(count, q))
        d = rng.standard_normal((n_ext, n))
        xi[:n_ext] = np.where(d @ self.generators >= 0, 1.0, -1.0)
        return self._center + xi @ self.generators.T

    def __repr__(self) -> str:
        return f"Zonotope(center={np.round(self._center, 4).tolist()}, order={self.order})"

    def to_dict(self) -> dict[str, Any]:
        return {"type": "zonotope", "center": self._center.tolist(), "generators": self.generators.tolist()}


def _on_segment(z: Zonotope, p: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    """Membership in a zonotope of at most one generator (a point or a segment) in n >= 2 dims."""
    if z.order == 0:
        at_center: npt.NDArray[np.bool_] = np.all(np.abs(p - z.center) <= _REL_TOL * (np.abs(z.center) + 1.0), axis=1)
        return at_center
    g = z.generators[:, 0]
    t = (p - z.center) @ g / (g @ g)
    residual = p - z.center - np.outer(t, g)
    scale = np.abs(z.center) + np.abs(g) + 1.0
    on_line: npt.NDArray[np.bool_] = np.all(np.abs(residual) <= _REL_TOL * 10 * scale, axis=1)
    return (np.abs(t) <= 1.0 + _REL_TOL) & on_line


def cheap_membership(z: Zonotope, p: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """Masks of points proved inside, and proved outside, without facets or LPs (the rest is undecided).

    Inside: the least-norm coordinates xi = G^+ (x - c) reproduce x and satisfy |xi|_inf <= 1.
    Outside: the direction a = x - c separates, a.(x - c) > h_{Z-c}(a) = |a^T G|_1.
    """
    G, d = z.generators, p - z.center
    xi = d @ np.linalg.pinv(G).T
    reproduces: npt.NDArray[np.bool_] = np.all(np.abs(xi @ G.T - d) <= reproduction_tolerance(z), axis=1)
    largest: npt.NDArray[np.float64] = np.abs(xi).max(axis=1, initial=0.0)
    proved_in = reproduces & (largest <= 1.0)
    along: npt.NDArray[np.float64] = np.einsum("ij,ij->i", d, d)
    support: npt.NDArray[np.float64] = np.abs(d @ G).sum(axis=1)
    proved_out = along > support + _REL_TOL * (along + support + 1.0)
    return proved_in, proved_out & ~proved_in


def reproduction_tolerance(z: Zonotope) -> npt.NDArray[np.float64]:
    """Per dimension, how far c + G xi may miss a point that counts as inside: a few hundred ulps of the
    numbers in that row (the round-off of computing c + G xi, as sample() does)."""
    row_sums: npt.NDArray[np.float64] = np.abs(z.generators).sum(axis=1)
    return _REL_TOL * 10 * (np.abs(z.center) + row_sums + 1.0)


def _lp_contains(z: Zonotope, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    """Membership of each point, decided by a certificate checked in float64; the LPs only propose one.

    A point is inside when some xi in [-1, 1]^q has |c + G xi - x| <= reproduction_tolerance(z) in every
    dimension, and outside when a direction y shows it: y.(x - c) > |G^T y|_1 + sum_i |y_i| tol_i (+ the
    round-off of that sum), which no point within the tolerance of Z can satisfy. The two certificates
    exclude each other, so an answer never depends on which LP, basis, warm start or batch found it.
    Candidates come first from the feasibility LP G xi = x - c, -1 <= xi <= 1 (_FeasibilityLP: n rows, a
    feasible xi or a Farkas ray y), whose last solutions are also tried on all points not solved yet
    (_FeasibilityLP.reuse). A point it leaves without a certificate goes to the LP min t s.t. G xi = x - c,
    |xi| <= t (_MembershipLP: xi clipped to [-1, 1], its free entries corrected by least squares; its
    equality rows' duals give y), re-solved per point from the last basis; a point still left is solved
    again from scratch with tight tolerances, then by bounded least squares (an inside certificate if one
    exists). A point that still has none (closer to the tolerance band's edge than the solvers resolve)
    counts as outside, so a validation reports it rather than hiding it.
    """
    p = np.asarray(points, dtype=float)
    feasibility = _FeasibilityLP(z)
    inside = np.zeros(len(p), dtype=bool)
    todo, left = np.arange(len(p)), []
    while todo.size:
        answer = feasibility.decide(p[todo[0]])
        if answer is None:
            left.append(todo[0])
        inside[todo[0]] = bool(answer)
        todo = todo[1:]
        if todo.size:
            proved_in, proved_out = feasibility.reuse(p[todo])
            inside[todo[proved_in]] = True
            todo = todo[~(proved_in | proved_out)]
    if left:
        lp = _MembershipLP(z)
        inside[left] = [lp.contains(p[i]) for i in left]
    return inside


def _scaled_rows(z: Zonotope) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(row_scale, G, tol): each dimension divided by its radius, so that HiGHS's absolute tolerances fit
    whatever the set's size (a diverged set of radius 1e16 made every point "outside")."""
    radius: npt.NDArray[np.float64] = np.abs(z.generators).sum(axis=1)
    row_scale = np.where(radius > 0, radius, 1.0)
    return row_scale, z.generators / row_scale[:, None], reproduction_tolerance(z) / row_scale


class _FeasibilityLP:
    """The HiGHS model G xi = d, -1 <= xi <= 1 (rows scaled as _scaled_rows), with no objective."""

    def __init__(self, z: Zonotope) -> None:
        import highspy

        self.center = z.center
        self.row_scale, self.G, self.tol = _scaled_rows(z)
        n, q = self.G.shape
        keep = self.G.T != 0.0  # column-wise, zero entries left out
        lp = highspy.HighsLp()
        lp.num_col_, lp.num_row_ = q, n
        lp.col_cost_, lp.col_lower_, lp.col_upper_ = np.zeros(q), -np.ones(q), np.ones(q)
        lp.row_lower_, lp.row_upper_ = np.zeros(n), np.zeros(n)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = q, n
        lp.a_matrix_.start_ = np.r_[0, np.cumsum(keep.sum(axis=1))].astype(np.int32)
        lp.a_matrix_.index_ = np.tile(np.arange(n, dtype=np.int32), (q, 1))[keep]
        lp.a_matrix_.value_ = self.G.T[keep]
        self.solver = _quiet_highs()
        self.solver.setOptionValue("presolve", "off")  # an infeasibility found by presolve comes without a ray
        self.solver.passModel(lp)
        self.rows = np.arange(n, dtype=np.int32)
        self.primal: npt.NDArray[np.float64] | None = None  # the last feasible xi
        self.dual: npt.NDArray[np.float64] | None = None  # the last Farkas ray

    def decide(self, point: npt.NDArray[np.float64]) -> bool | None:
        """True or False as the solution's certificate shows it (None: neither), from the last basis."""
        import highspy

        d = (point - self.center) / self.row_scale
        self.solver.changeRowsBounds(len(d), self.rows, d, d)  # type: ignore[attr-defined]  # in the binding, not in highspy's stubs
        self.solver.run()
        status = self.solver.getModelStatus()
        if status == highspy.HighsModelStatus.kOptimal:
            self.primal = np.asarray(self.solver.getSolution().col_value)
            return True if _inside_witness(self.G, d, self.primal, self.tol) else None
        if status == highspy.HighsModelStatus.kInfeasible:
            _, has_ray, ray = self.solver.getDualRay()  # type: ignore[attr-defined]  # in the binding, not in highspy's stubs
            if has_ray:
                self.dual = np.asarray(ray)
                return False if _separates(self.G, self.dual, d[None], self.tol)[0] else None
        return None

    def reuse(self, points: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
        """Masks of `points` proved inside, and proved outside, by the last solutions' certificates.

        Inside: the last feasible xi's basis, its entries at a bound kept there and the others solved for
        each point by least squares, clipped to [-1, 1] and checked as _inside_witness does. Outside: the last
        ray y (either sign), checked by _separates."""
        k = len(points)
        d = (points - self.center) / self.row_scale
        proved_in, proved_out = np.zeros(k, dtype=bool), np.zeros(k, dtype=bool)
        if self.primal is not None:
            at_bound = np.abs(self.primal) >= 1.0 - 1e-9
            trial = np.empty((k, len(self.primal)))
            trial[:, at_bound] = np.sign(self.primal[at_bound])
            rest = d - trial[:, at_bound] @ self.G[:, at_bound].T
            trial[:, ~at_bound] = rest @ np.linalg.pinv(self.G[:, ~at_bound]).T
            trial = np.clip(trial, -1.0, 1.0)
            proved_in = np.all(np.abs(trial @ self.G.T - d) <= self.tol, axis=1)
        if self.dual is not None:
            proved_out = _separates(self.G, self.dual, d, self.tol) & ~proved_in
        return proved_in, proved_out


class _MembershipLP:
    """The HiGHS model of one zonotope's LP min t s.t. G xi = d, |xi| <= t (rows scaled as _scaled_rows)."""

    def __init__(self, z: Zonotope) -> None:
        import highspy

        self.center = z.center
        self.row_scale, self.G, self.tol = _scaled_rows(z)
        n, q = self.G.shape
        inf = highspy.kHighsInf
        start, index, value = _membership_columns(self.G)
        lp = highspy.HighsLp()
        lp.num_col_, lp.num_row_ = q + 1, n + 2 * q
        lp.col_cost_ = np.r_[np.zeros(q), 1.0]
        lp.col_lower_, lp.col_upper_ = np.r_[np.full(q, -inf), 0.0], np.full(q + 1, inf)
        lp.row_lower_, lp.row_upper_ = np.r_[np.zeros(n), np.full(2 * q, -inf)], np.zeros(n + 2 * q)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = q + 1, n + 2 * q
        lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = start, index, value
        self.solver = _quiet_highs()
        self.solver.passModel(lp)
        self.eq_rows = np.arange(n, dtype=np.int32)

    def contains(self, point: npt.NDArray[np.float64]) -> bool:
        d = (point - self.center) / self.row_scale
        self.solver.changeRowsBounds(len(d), self.eq_rows, d, d)  # type: ignore[attr-defined]  # in the binding, not in highspy's stubs
        self.solver.run()  # warm: from the last point's basis
        answer = self._certified(d)
        if answer is None:  # from scratch, with tight tolerances
            names = ("primal_feasibility_tolerance", "dual_feasibility_tolerance")
            tolerances = {name: self.solver.getOptionValue(name)[1] for name in names}
            for option in tolerances:
                self.solver.setOptionValue(option, 1e-10)
            self.solver.clearSolver()
            self.solver.run()
            answer = self._certified(d)
            for option, value in tolerances.items():  # back to the defaults for the next warm start
                self.solver.setOptionValue(option, value)
        if answer is None:
            from scipy.optimize import lsq_linear

            # rows in units of their tolerance: BVLS's absolute stopping test then cannot stop short of it
            fit = lsq_linear(self.G / self.tol[:, None], d / self.tol, bounds=(-1.0, 1.0), method="bvls")
            answer = _inside_witness(self.G, d, fit.x, self.tol)
        return bool(answer)

    def _certified(self, d: npt.NDArray[np.float64]) -> bool | None:
        """True or False as the solver's solution certifies it, None when it certifies neither."""
        import highspy

        status = self.solver.getModelStatus()
        q = self.G.shape[1]
        if status == highspy.HighsModelStatus.kOptimal:
            solution = self.solver.getSolution()
            if _inside_witness(self.G, d, np.asarray(solution.col_value[:q]), self.tol):
                return True
            y = np.asarray(solution.row_dual[: len(d)])
        elif status == highspy.HighsModelStatus.kInfeasible:  # x - c outside G's range: a Farkas ray separates
            _, has_ray, ray = self.solver.getDualRay()  # type: ignore[attr-defined]  # in the binding, not in highspy's stubs
            if not has_ray:
                return None
            y = np.asarray(ray[: len(d)])
        else:
            return None
        return False if _separates(self.G, y, d[None], self.tol)[0] else None


def _inside_witness(
    G: npt.NDArray[np.float64], d: npt.NDArray[np.float64], xi: npt.NDArray[np.float64], tol: npt.NDArray[np.float64]
) -> bool:
    """xi clipped to [-1, 1] (where that misses, its entries strictly inside corrected by least squares and
    clipped again) reproduces d within tol in every row: a certificate that d lies within tol of {G xi : |xi| <= 1}."""
    xi = np.clip(xi, -1.0, 1.0)
    if np.all(np.abs(G @ xi - d) <= tol):
        return True
    free = np.abs(xi) < 1.0
    if free.any():
        xi[free] += np.linalg.lstsq(G[:, free], d - G @ xi, rcond=None)[0]
        xi = np.clip(xi, -1.0, 1.0)
    return bool(np.all(np.abs(G @ xi - d) <= tol))


def _separates(
    G: npt.NDArray[np.float64], y: npt.NDArray[np.float64], d: npt.NDArray[np.float64], tol: npt.NDArray[np.float64]
) -> npt.NDArray[np.bool_]:
    """Per row of d (k, n): y or -y has y.d > h(y) + |y|.tol for h(y) = |G^T y|_1 the support of {G xi},
    with the float64 round-off of both sides bounded: d is farther than tol from the set along y (an
    exact separating certificate)."""
    n, q = G.shape
    along: npt.NDArray[np.float64] = np.abs(d @ y)
    support = float(np.abs(G.T @ y).sum())
    round_off = 4 * (n + q) * float(np.finfo(float).eps) * ((np.abs(d) + np.abs(G).sum(axis=1)) @ np.abs(y))
    separated: npt.NDArray[np.bool_] = along > support + float(np.abs(y) @ tol) + round_off
    return separated


def _membership_columns(
    G: npt.NDArray[np.float64],
) -> tuple[npt.NDArray[np.int32], npt.NDArray[np.int32], npt.NDArray[np.float64]]:
    """The membership LP's constraint matrix in column-wise form (start, index, value), rows G xi = x - c
    (n), xi_j - t <= 0 (q), -xi_j - t <= 0 (q); columns xi_1..xi_q, t. Zero entries of G are left out."""
    n, q = G.shape
    rows_xi = np.c_[np.tile(np.arange(n), (q, 1)), n + np.arange(q), n + q + np.arange(q)]  # (q, n + 2)
    vals_xi = np.c_[G.T, np.ones(q), -np.ones(q)]
    keep = vals_xi != 0.0
    counts = np.r_[keep.sum(axis=1), 2 * q]
    start = np.r_[0, np.cumsum(counts)].astype(np.int32)
    index = np.r_[rows_xi[keep], n + np.arange(2 * q)].astype(np.int32)
    value = np.r_[vals_xi[keep], -np.ones(2 * q)]
    return start, index, value


def _quiet_highs() -> highspy.Highs:
    """A HiGHS instance with its output off from the start, through highspy's own option.

    `Highs.__init__` registers its callbacks (`enableCallbacks`), and that is where HiGHS prints
    its banner unless output is already off; the override turns it off first. No file
    descriptor or global state of the process is touched.
    """
    import highspy

    class QuietHighs(highspy.Highs):
        def enableCallbacks(self) -> None:
            self.silent()
            super().enableCallbacks()  # type: ignore[no-untyped-call]  # highspy leaves it unannotated

    return QuietHighs()  # type: ignore[no-untyped-call]  # highspy's Highs.__init__ is unannotated


def _lp_separating_direction(z: Zonotope) -> npt.NDArray[np.float64] | None:
    """argmin_{|d|_inf <= 1} h_Z(d) by LP; a direction with h_Z(d) < 0 shows 0 is outside Z."""
    from scipy.optimize import linprog

    G = z.generators
    n, q = G.shape
    # variables [d (n), s (q)] with s_j >= |d.g_j|; minimise d.c + sum s
    A_ub = np.block([[G.T, -np.eye(q)], [-G.T, -np.eye(q)]])
    res = linprog(
        np.r_[z.center, np.ones(q)],
        A_ub=A_ub,
        b_ub=np.zeros(2 * q),
        bounds=[(-1, 1)] * n + [(0, None)] * q,
        method="highs",
    )
    if res.status != 0 or res.fun >= 0:
        return None
    return np.asarray(res.x[:n], dtype=float)
