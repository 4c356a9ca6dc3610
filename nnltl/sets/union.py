"""Finite unions of zonotopes: the reach set of a partitioned initial set, one piece per partition."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from nnltl.errors import SpecError
from nnltl.sets.base import ConvexSet, Dims, _dims
from nnltl.sets.zonotope import Zonotope, cheap_membership


class ZonotopeUnion(ConvexSet):
    """U = union of Z_p = {c_p + G_p xi}, stored as batches (P, n) and (P, n, q).

    It keeps the ConvexSet interface, with each query answered for the union itself where that
    is exact and cheap: support, bounds and is_inside_box are those of the convex hull (equal
    for the union's extent), contains_points and is_disjoint_from_box are the union's (tighter
    than the hull's: a point between pieces is outside).
    """

    def __init__(self, centers: npt.ArrayLike, generators: npt.ArrayLike) -> None:
        c = np.asarray(centers, dtype=float)
        G = np.asarray(generators, dtype=float)
        if c.ndim != 2 or G.ndim != 3 or G.shape[:2] != c.shape or len(c) == 0:
            raise SpecError(
                f"a zonotope union needs centres (P, n) and generators (P, n, q), got {c.shape} and {G.shape}"
            )
        self.centers: npt.NDArray[np.float64] = c
        self.generator_batch: npt.NDArray[np.float64] = G
        self._pieces: list[Zonotope] | None = None

    @property
    def dim(self) -> int:
        return int(self.centers.shape[1])

    @property
    def center(self) -> npt.NDArray[np.float64]:
        first: npt.NDArray[np.float64] = self.centers[0]
        return first

    def __len__(self) -> int:
        return len(self.centers)

    @property
    def pieces(self) -> list[Zonotope]:
        if self._pieces is None:
            self._pieces = [Zonotope(c, G) for c, G in zip(self.centers, self.generator_batch, strict=True)]
        return self._pieces

    def piece_bounds(self, dims: Dims = None) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Per-piece bounds, each (P, len(dims))."""
        idx = _dims(dims, self.dim)
        rad: npt.NDArray[np.float64] = np.abs(self.generator_batch[:, idx]).sum(axis=2)
        return self.centers[:, idx] - rad, self.centers[:, idx] + rad

    def support(self, directions: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        d = np.atleast_2d(directions)
        spread: npt.NDArray[np.float64] = np.abs(np.einsum("kn,pnq->pkq", d, self.generator_batch)).sum(axis=2)
        per_piece_max: npt.NDArray[np.float64] = (self.centers @ d.T + spread).max(axis=0)
        return per_piece_max

    def bounds(self, dims: Dims = None) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        lo, hi = self.piece_bounds(dims)
        return lo.min(axis=0), hi.max(axis=0)

    def contains_points(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """In some piece (exact per piece; pieces are only asked about points in their bounding box).

        The cheap certificates of every piece come first, so a point that one piece certifies costs
        no exact test (an LP, for high-order pieces) in the others."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        inside = np.zeros(len(p), dtype=bool)
        lo, hi = self.piece_bounds()
        slack = 1e-12 * (np.abs(lo) + np.abs(hi) + 1.0)
        lo, hi = lo - slack, hi + slack
        order = np.argsort(p[:, 0], kind="stable")  # each piece's box is searched in its slab of the first axis
        first = p[order, 0]
        candidates = []
        for k in range(len(self)):
            slab = order[np.searchsorted(first, lo[k, 0], "left") : np.searchsorted(first, hi[k, 0], "right")]
            candidates.append(np.sort(slab[np.all((p[slab] >= lo[k]) & (p[slab] <= hi[k]), axis=1)]))
        for k, piece in enumerate(self.pieces):
            todo = candidates[k][~inside[candidates[k]]]
            if todo.size:
                proved_in, proved_out = cheap_membership(piece, p[todo])
                inside[todo[proved_in]] = True
                candidates[k] = todo[~(proved_in | proved_out)]
        for k, piece in enumerate(self.pieces):
            todo = candidates[k][~inside[candidates[k]]]
            if todo.size:
                inside[todo] = piece.contains_points(p[todo])
        return inside

    def is_disjoint_from_box(self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64], dims: Dims = None) -> bool:
        """Every piece is disjoint from the box (each proved by an axis or a checked hyperplane)."""
        idx = _dims(dims, self.dim)
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        plo, phi = self.piece_bounds(idx)
        apart = np.any((phi < lo) | (plo > hi), axis=1)
        return all(self.pieces[k].is_disjoint_from_box(lo, hi, idx) for k in np.flatnonzero(~apart))

    def sample(self, count: int, rng: np.random.Generator) -> npt.NDArray[np.float64]:
        """Points of randomly chosen pieces (boundary points of each piece included)."""
        which = rng.integers(0, len(self), size=count)
        out = np.empty((count, self.dim))
        for k in np.unique(which):
            sel = which == k
            out[sel] = self.pieces[k].sample(int(sel.sum()), rng)
        return out

    def __repr__(self) -> str:
        lo, hi = self.bounds()
        return f"ZonotopeUnion(pieces={len(self)}, lo={np.round(lo, 4).tolist()}, hi={np.round(hi, 4).tolist()})"

    def to_dict(self) -> dict[str, Any]:
        return {"type": "zonotope_union", "pieces": [z.to_dict() for z in self.pieces]}
