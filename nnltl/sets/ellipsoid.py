"""Ellipsoids {c + L u : |u| <= 1} with shape matrix Q = L L^T (positive semidefinite)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from nnltl.errors import SpecError
from nnltl.sets.base import ConvexSet


class Ellipsoid(ConvexSet):
    """{x : (x - c)^T Q^+ (x - c) <= 1, x - c in range(Q)}; Q may be singular (flat ellipsoid)."""

    def __init__(self, center: npt.ArrayLike, shape: npt.ArrayLike) -> None:
        c = np.atleast_1d(np.asarray(center, dtype=float))
        q = np.asarray(shape, dtype=float)
        if q.ndim == 1:
            q = np.diag(q)  # a vector is read as the diagonal of Q
        if c.ndim != 1 or q.shape != (c.size, c.size):
            raise SpecError(
                f"ellipsoid shape must be a {c.size}x{c.size} matrix (or its diagonal), got shape {q.shape}"
            )
        if not np.all(np.isfinite(q)) or not np.all(np.isfinite(c)):
            raise SpecError("ellipsoid centre and shape must be finite numbers")
        if not np.allclose(q, q.T, rtol=1e-9, atol=1e-12):
            raise SpecError("ellipsoid shape matrix is not symmetric")
        eigval, eigvec = np.linalg.eigh((q + q.T) / 2)
        if eigval.min() < -1e-12 * max(1.0, abs(eigval.max())):
            raise SpecError(
                f"ellipsoid shape matrix is not positive semidefinite (smallest eigenvalue {eigval.min():.3g})"
            )
        eigval = np.clip(eigval, 0.0, None)
        self._center: npt.NDArray[np.float64] = c
        self.shape: npt.NDArray[np.float64] = (q + q.T) / 2
        self.factor: npt.NDArray[np.float64] = eigvec * np.sqrt(eigval)  # L with L L^T = Q
        self._eigval: npt.NDArray[np.float64] = eigval
        self._eigvec: npt.NDArray[np.float64] = eigvec

    @property
    def dim(self) -> int:
        return self._center.size

    @property
    def center(self) -> npt.NDArray[np.float64]:
        return self._center

    def support(self, directions: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        d = np.atleast_2d(directions)
        spread: npt.NDArray[np.float64] = np.linalg.norm(d @ self.factor, axis=1)
        return d @ self._center + spread

    # Relative float error of evaluating the gauge: a point built as c + L u with |u| = 1 has
    # gauge 1 +- a few ulps. This is the test's own round-off, far below any backend's padding.
    GAUGE_ROUND_OFF = 1e-12

    def contains_points(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        p = np.atleast_2d(points) - self._center
        coords = p @ self._eigvec  # coordinates along the principal axes
        scale = np.sqrt(self._eigval)
        flat = scale <= 1e-300
        inside_flat: npt.NDArray[np.bool_] = np.all(
            np.abs(coords[:, flat]) <= self.GAUGE_ROUND_OFF * (1 + np.abs(p).max(axis=1, keepdims=True)), axis=1
        )
        gauge: npt.NDArray[np.float64] = np.sum((coords[:, ~flat] / scale[~flat]) ** 2, axis=1)
        return inside_flat & (gauge <= 1.0 + self.GAUGE_ROUND_OFF)

    def sample(self, count: int, rng: np.random.Generator) -> npt.NDArray[np.float64]:
        """Points on the surface (a quarter of the budget) and uniform interior points."""
        n = self.dim
        u = rng.standard_normal((count, n))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        n_surface = count // 4
        radii = np.ones(count)
        radii[n_surface:] = rng.uniform(size=count - n_surface) ** (1.0 / n)
        points: npt.NDArray[np.float64] = self._center + (u * radii[:, None]) @ self.factor.T
        return points

    def _separating_direction(
        self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64], idx: npt.NDArray[np.intp]
    ) -> npt.NDArray[np.float64] | None:
        """Minimise h_E(d) - min_{y in box} d.y over |d|_inf <= 1 (negative iff disjoint)."""
        import cvxpy as cp

        d = cp.Variable(idx.size)
        factor = self.factor[idx]
        objective = (
            d @ self._center[idx]
            + cp.norm(factor.T @ d, 2)
            - cp.sum(cp.minimum(cp.multiply(d, lo), cp.multiply(d, hi)))
        )
        problem = cp.Problem(cp.Minimize(objective), [cp.norm(d, "inf") <= 1])
        try:
            problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return None
        if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or d.value is None:
            return None
        return np.asarray(d.value, dtype=float)

    def __repr__(self) -> str:
        return f"Ellipsoid(center={np.round(self._center, 4).tolist()}, shape_diag={np.round(np.diag(self.shape), 4).tolist()})"

    def to_dict(self) -> dict[str, Any]:
        return {"type": "ellipsoid", "center": self._center.tolist(), "shape": self.shape.tolist()}
