"""The convex-set interface shared by initial sets and reach sets, and the axis-aligned box, which every set's
`bounding_box` returns."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from nnltl.errors import SpecError

Dims = Sequence[int] | npt.NDArray[np.intp] | None


def _dims(dims: Dims, n: int) -> npt.NDArray[np.intp]:
    return np.arange(n) if dims is None else np.asarray(list(dims), dtype=int)


class ConvexSet(ABC):
    """A compact convex subset of R^n described by its exact support function.

    Containment in a box follows exactly from the support function; disjointness from a box
    is decided by a separating-hyperplane certificate checked in closed form, so that an
    answer of "disjoint" is never a solver's guess.
    """

    @property
    @abstractmethod
    def dim(self) -> int:
        """Dimension n of the ambient space."""

    @abstractmethod
    def support(self, directions: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """h(d) = max_{x in S} d.x for each row d of `directions` (shape (k, n)) -> (k,)."""

    @abstractmethod
    def contains_points(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """Boolean mask: which rows of `points` (shape (m, n)) lie in the set."""

    @abstractmethod
    def sample(self, count: int, rng: np.random.Generator) -> npt.NDArray[np.float64]:
        """`count` points of the set, boundary points included, shape (count, n)."""

    @property
    @abstractmethod
    def center(self) -> npt.NDArray[np.float64]:
        """A point of the set (its centre)."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """A JSON-able description that determines the set exactly (results, cache keys)."""

    def bounds(self, dims: Dims = None) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Exact lower and upper bounds of the set along the chosen coordinate axes."""
        idx = _dims(dims, self.dim)
        eye = np.eye(self.dim)[idx]
        return -self.support(-eye), self.support(eye)

    def bounding_box(self) -> Box:
        lo, hi = self.bounds()
        return Box(lo, hi)

    def is_inside_box(self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64], dims: Dims = None) -> bool:
        """Exact test: every point of the set, projected on `dims`, lies in [lo, hi]."""
        slo, shi = self.bounds(dims)
        return bool(np.all(slo >= lo) and np.all(shi <= hi))

    def is_disjoint_from_box(self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64], dims: Dims = None) -> bool:
        """True only when a separating hyperplane is found and checked exactly."""
        idx = _dims(dims, self.dim)
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        slo, shi = self.bounds(idx)
        if np.any(shi < lo) or np.any(slo > hi):
            return True  # separated along a coordinate axis
        direction = self._separating_direction(lo, hi, idx)
        return direction is not None and separates(self, direction, lo, hi, idx)

    def _separating_direction(
        self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64], idx: npt.NDArray[np.intp]
    ) -> npt.NDArray[np.float64] | None:
        """A candidate direction d (over `idx`) with h_S(d) < min_{y in box} d.y, or None.

        Sets whose support function is not axis-aligned override this; the candidate is
        always verified by `separates` before it is believed.
        """
        return None


def separates(
    s: ConvexSet,
    direction: npt.NDArray[np.float64],
    lo: npt.NDArray[np.float64],
    hi: npt.NDArray[np.float64],
    idx: npt.NDArray[np.intp],
) -> bool:
    """Exact check that the hyperplane with normal `direction` (over dims idx) separates s from the box."""
    full = np.zeros(s.dim)
    full[idx] = direction
    h_set = float(s.support(full[None, :])[0])
    box_min = float(np.sum(np.minimum(direction * lo, direction * hi)))
    return h_set < box_min


class Box(ConvexSet):
    """{x : lo <= x <= hi}, closed."""

    def __init__(self, lo: npt.ArrayLike, hi: npt.ArrayLike) -> None:
        self.lo: npt.NDArray[np.float64] = np.atleast_1d(np.asarray(lo, dtype=float))
        self.hi: npt.NDArray[np.float64] = np.atleast_1d(np.asarray(hi, dtype=float))
        lo, hi = self.lo, self.hi
        if lo.shape != hi.shape or lo.ndim != 1:
            raise SpecError(f"box bounds must be two vectors of one length, got {lo.shape} and {hi.shape}")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise SpecError("box bounds must be finite numbers")
        if np.any(lo > hi):
            raise SpecError(f"empty box: lower bound {lo.tolist()} exceeds upper bound {hi.tolist()}")

    @classmethod
    def from_center(cls, center: npt.ArrayLike, radius: npt.ArrayLike) -> Box:
        c = np.asarray(center, float)
        r = np.broadcast_to(np.asarray(radius, float), c.shape)
        if np.any(r < 0):
            raise SpecError("box radius must be non-negative")
        return cls(c - r, c + r)

    @property
    def dim(self) -> int:
        return self.lo.size

    @property
    def center(self) -> npt.NDArray[np.float64]:
        center: npt.NDArray[np.float64] = (self.lo + self.hi) / 2
        return center

    @property
    def radius(self) -> npt.NDArray[np.float64]:
        radius: npt.NDArray[np.float64] = (self.hi - self.lo) / 2
        return radius

    def support(self, directions: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        d = np.atleast_2d(directions)
        values: npt.NDArray[np.float64] = np.maximum(d * self.lo, d * self.hi).sum(axis=1)
        return values

    def bounds(self, dims: Dims = None) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        idx = _dims(dims, self.dim)
        return self.lo[idx].copy(), self.hi[idx].copy()

    def bounding_box(self) -> Box:
        return self

    def is_disjoint_from_box(self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64], dims: Dims = None) -> bool:
        idx = _dims(dims, self.dim)
        return bool(np.any(self.hi[idx] < lo) or np.any(self.lo[idx] > hi))

    def contains_points(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        p = np.atleast_2d(points)
        inside: npt.NDArray[np.bool_] = np.all((p >= self.lo) & (p <= self.hi), axis=1)
        return inside

    def sample(self, count: int, rng: np.random.Generator) -> npt.NDArray[np.float64]:
        """Uniform interior points plus vertices and points on faces (a quarter of the budget)."""
        n = self.dim
        width = self.hi - self.lo
        boundary: list[npt.NDArray[np.float64]] = []
        if 2**n <= count // 4:
            corners = (np.arange(2**n)[:, None] >> np.arange(n)) & 1
            boundary.append(self.lo + corners * width)
        n_faces = max(count // 4 - sum(len(b) for b in boundary), 0)
        if n_faces:
            face = rng.uniform(self.lo, self.hi, size=(n_faces, n))
            axis = rng.integers(0, n, size=n_faces)
            side = rng.integers(0, 2, size=n_faces)
            face[np.arange(n_faces), axis] = np.where(side == 1, self.hi[axis], self.lo[axis])
            boundary.append(face)
        pts = np.vstack(boundary) if boundary else np.empty((0, n))
        inner = rng.uniform(self.lo, self.hi, size=(count - len(pts), n))
        return np.vstack([pts, inner])

    def inflate(self, absolute: float, relative: float) -> Box:
        """A box grown outward by absolute + relative*|bound| on every side (round-off cover)."""
        pad_lo = absolute + relative * np.abs(self.lo)
        pad_hi = absolute + relative * np.abs(self.hi)
        return Box(self.lo - pad_lo, self.hi + pad_hi)

    def __repr__(self) -> str:
        return f"Box(lo={np.round(self.lo, 4).tolist()}, hi={np.round(self.hi, 4).tolist()})"

    def to_dict(self) -> dict[str, Any]:
        return {"type": "box", "lo": self.lo.tolist(), "hi": self.hi.tolist()}
