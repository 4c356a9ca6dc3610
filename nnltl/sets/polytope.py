"""Bounded polytopes in H-representation {x : H x <= h}; support function by LP (HiGHS through scipy)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from nnltl.errors import SpecError
from nnltl.sets.base import ConvexSet, Dims, _dims

_REL_TOL = 1e-12  # membership slack, relative to the size of the numbers compared
_LP_PAD = 1e-9  # outward pad of LP support values (the solver's optimality tolerance)
VERTEX_LIMIT = 200_000  # most n-subsets of facets tried when enumerating vertices
SUBSETS_PER_LP = 2_000  # n-subsets tried in about the time of one support LP (support: vertices or LPs)


def _linprog(cost: npt.NDArray[np.float64], H: Any, h: npt.NDArray[np.float64], **kw: Any) -> Any:
    """scipy's linprog with HiGHS over free variables (H: a dense or sparse matrix); its OptimizeResult."""
    from scipy.optimize import linprog

    return linprog(cost, A_ub=H, b_ub=h, bounds=[(None, None)] * len(cost), method="highs", **kw)


def _maxima(
    directions: npt.NDArray[np.float64], H: npt.NDArray[np.float64], h: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64] | None, Any]:
    """max d.x over H x <= h for every row d, as one LP over a copy of x per direction (the copies are independent,
    so its optimum is each direction's optimum): one solver call instead of one per direction, whose set-up costs
    far more than these small LPs. (values or None, the LP's result: status 2 infeasible, 3 unbounded)."""
    import scipy.sparse as sp

    k, n = directions.shape
    rows = len(h)
    cols = (
        np.arange(n)[None, None, :] + n * np.arange(k)[:, None, None]
    )  # copy j's variables: columns j n .. j n + n - 1
    blocks = sp.csr_matrix(
        (np.tile(H.ravel(), k), np.broadcast_to(cols, (k, rows, n)).ravel(), np.arange(k * rows + 1) * n),
        shape=(k * rows, k * n),
    )
    res = _linprog(-directions.ravel(), blocks, np.tile(h, k))
    if res.status != 0:
        return None, res
    return np.einsum("kn,kn->k", directions, res.x.reshape(k, n)), res


class Polytope(ConvexSet):
    """{x : H x <= h}, checked non-empty and bounded when built."""

    def __init__(self, H: npt.ArrayLike, h: npt.ArrayLike) -> None:
        self.H: npt.NDArray[np.float64] = np.atleast_2d(np.asarray(H, dtype=float))
        self.h: npt.NDArray[np.float64] = np.atleast_1d(np.asarray(h, dtype=float))
        H, h = self.H, self.h
        if H.ndim != 2 or h.shape != (H.shape[0],):
            raise SpecError(f"polytope needs H (k x n) and h (k,), got shapes {H.shape} and {h.shape}")
        if not (np.all(np.isfinite(H)) and np.all(np.isfinite(h))):
            raise SpecError("polytope H and h must be finite numbers")
        self._vertices: npt.NDArray[np.float64] | None = None
        self._lo, self._hi = self._axis_bounds()
        self._center: npt.NDArray[np.float64] | None = None  # the Chebyshev centre, found on first use

    def _axis_bounds(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        n = self.dim
        values, res = _maxima(np.vstack([np.eye(n), -np.eye(n)]), self.H, self.h)
        if values is None:
            if res.status == 2:
                raise SpecError("empty polytope: the inequalities H x <= h have no solution")
            if res.status == 3:
                unbounded = [
                    i
                    for i in range(n)
                    for sign in (1.0, -1.0)
                    if _linprog(-sign * np.eye(n)[i], self.H, self.h).status == 3
                ]
                raise SpecError(f"unbounded polytope: no bound along coordinate {unbounded[0] if unbounded else '?'}")
            raise SpecError(f"polytope bounds: the LP solver failed ({res.message})")
        hi, lo = values[:n], -values[n:]
        pad = _LP_PAD * (1.0 + np.abs(lo) + np.abs(hi))
        return lo - pad, hi + pad

    def _chebyshev_center(self) -> npt.NDArray[np.float64]:
        """The centre of the largest inscribed ball (the box centre if the polytope is flat)."""
        norms = np.linalg.norm(self.H, axis=1)
        res = _linprog(np.r_[np.zeros(self.dim), -1.0], np.c_[self.H, norms], self.h)
        if res.status != 0 or res.x[-1] <= 0:
            middle: npt.NDArray[np.float64] = (self._lo + self._hi) / 2
            return middle
        return np.asarray(res.x[:-1], dtype=float)

    @property
    def dim(self) -> int:
        return int(self.H.shape[1])

    @property
    def center(self) -> npt.NDArray[np.float64]:
        if self._center is None:
            self._center = self._chebyshev_center()
        return self._center

    def vertices(self) -> npt.NDArray[np.float64] | None:
        """All vertices (exact enumeration over n-subsets of facets), or None when there are too many subsets."""
        from math import comb

        if self._vertices is None and comb(len(self.h), self.dim) <= VERTEX_LIMIT:
            self._vertices = _enumerate_vertices(self.H, self.h)
        return self._vertices

    def support(self, directions: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """max d.x over the vertices when they are enumerated already or cost less to enumerate than one LP per
        direction, else by LP; padded outward by the round-off."""
        from math import comb

        d = np.atleast_2d(directions)
        reach: npt.NDArray[np.float64] = np.abs(d) @ np.maximum(np.abs(self._lo), np.abs(self._hi))
        cheap = comb(len(self.h), self.dim) <= SUBSETS_PER_LP * len(d)
        V = self.vertices() if self._vertices is not None or cheap else None
        if V is not None:
            at_vertices: npt.NDArray[np.float64] = (d @ V.T).max(axis=1)
            return at_vertices + _LP_PAD * (1.0 + reach)
        values, res = _maxima(d, self.H, self.h)
        if values is None:
            raise SpecError(f"polytope support: the LP solver failed ({res.message})")
        return values + _LP_PAD * (1.0 + np.abs(values) + reach)

    def bounds(self, dims: Dims = None) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        idx = _dims(dims, self.dim)
        return self._lo[idx].copy(), self._hi[idx].copy()

    def contains_points(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        p = np.atleast_2d(np.asarray(points, dtype=float))
        scale = np.abs(p) @ np.abs(self.H).T + np.abs(self.h) + 1.0
        inside: npt.NDArray[np.bool_] = np.all(p @ self.H.T <= self.h + _REL_TOL * scale, axis=1)
        return inside

    def _separating_direction(
        self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64], idx: npt.NDArray[np.intp]
    ) -> npt.NDArray[np.float64] | None:
        """Farkas: y >= 0 with (H^T y) zero off idx and h.y < min over the box of (H^T y).x; d = (H^T y) on idx."""
        from scipy.optimize import linprog

        k, n = self.H.shape
        off = np.setdiff1d(np.arange(n), idx)
        Hi, mid, rad = self.H[:, idx].T, (lo + hi) / 2, (hi - lo) / 2
        m = len(idx)
        # variables [y (k), s (m)], s >= |H_idx^T y|; minimise h.y - mid.(H_idx^T y) + rad.s, sum y <= 1
        cost = np.r_[self.h - Hi.T @ mid, rad]
        A_ub = np.block([[Hi, -np.eye(m)], [-Hi, -np.eye(m)], [np.ones((1, k)), np.zeros((1, m))]])
        A_eq = np.c_[self.H[:, off].T, np.zeros((len(off), m))] if len(off) else None
        res = linprog(
            cost,
            A_ub=A_ub,
            b_ub=np.r_[np.zeros(2 * m), 1.0],
            A_eq=A_eq,
            b_eq=np.zeros(len(off)) if len(off) else None,
            bounds=[(0, None)] * (k + m),
            method="highs",
        )
        if res.status != 0 or res.fun >= 0:
            return None
        direction: npt.NDArray[np.float64] = Hi @ res.x[:k]
        return direction

    def sample(self, count: int, rng: np.random.Generator) -> npt.NDArray[np.float64]:
        """Rays from the centre: their boundary points (a quarter of the budget) and points along them."""
        n = self.dim
        r = rng.standard_normal((count, n))
        r /= np.linalg.norm(r, axis=1, keepdims=True)
        rate = r @ self.H.T  # (count, k)
        room = np.maximum(self.h - self.H @ self.center, 0.0)
        with np.errstate(divide="ignore"):
            t = np.where(rate > 0, room / np.where(rate > 0, rate, 1.0), np.inf).min(axis=1)
        t = np.where(np.isfinite(t), t, 0.0)
        scale = np.ones(count)
        scale[count // 4 :] = rng.uniform(size=count - count // 4) ** (1.0 / n)
        return self.center + r * (t * scale)[:, None]

    def __repr__(self) -> str:
        return (
            f"Polytope(facets={len(self.h)}, lo={np.round(self._lo, 4).tolist()}, hi={np.round(self._hi, 4).tolist()})"
        )

    def to_dict(self) -> dict[str, Any]:
        return {"type": "polytope", "H": self.H.tolist(), "h": self.h.tolist()}


def _enumerate_vertices(H: npt.NDArray[np.float64], h: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Intersection points of n-subsets of facets that satisfy every inequality (deduplicated)."""
    from itertools import combinations

    n = H.shape[1]
    subsets = np.array(list(combinations(range(len(h)), n)))
    M, rhs = H[subsets], h[subsets]  # (k, n, n), (k, n)
    regular = np.abs(np.linalg.det(M)) > 1e-12 * np.prod(np.linalg.norm(M, axis=2), axis=1)
    x = np.linalg.solve(M[regular], rhs[regular][..., None])[..., 0]
    scale = np.abs(x) @ np.abs(H).T + np.abs(h) + 1.0
    feasible = np.all(x @ H.T <= h + 1e-9 * scale, axis=1)
    return np.unique(np.round(x[feasible], 12), axis=0)


def template_directions(n: int, kind: str) -> npt.NDArray[np.float64]:
    """Facet directions of template polytopes: box (+-e_i) or octagon (also +-e_i +- e_j)."""
    eye = np.eye(n)
    rows = [eye, -eye]
    if kind == "octagon":
        for i in range(n):
            for j in range(i + 1, n):
                for si in (1.0, -1.0):
                    for sj in (1.0, -1.0):
                        rows.append((si * eye[i] + sj * eye[j])[None] / np.sqrt(2.0))
    elif kind != "box":
        raise SpecError(f"unknown polytope template {kind!r}: use box or octagon")
    return np.vstack(rows)
