"""Facets (H, h) of a zonotope {c + G xi : |xi|_inf <= 1}, from its generators alone: the exact membership and
disjointness tests of Zonotope, and the enclosing zonotopes of ellipsoids, use them."""

from __future__ import annotations

from itertools import combinations

import numpy as np
import numpy.typing as npt

# Beyond this many facet pairs the facets are not enumerated (the LP tests decide instead).
FACET_LIMIT = 20000


def facets(
    c: npt.NDArray[np.float64], G: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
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
    rows: list[npt.NDArray[np.float64]] = []
    for dims, gens in blocks:
        normals = _block_normals(G[np.ix_(dims, gens)])
        if normals is None:
            return empty
        lifted = np.zeros((len(normals), n))
        lifted[:, dims] = normals
        rows.append(lifted)
    H = np.vstack(rows)
    H = np.vstack([H, -H])
    spread: npt.NDArray[np.float64] = np.abs(H @ G).sum(axis=1)
    return H, H @ c + spread


def _blocks(G: npt.NDArray[np.float64]) -> list[tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]]:
    """Groups (coordinates, generators) of the coupling graph of G, in the order of their first coordinate."""
    nz = G != 0.0
    coupled = ((nz.astype(float) @ nz.T.astype(float)) > 0) | np.eye(len(G), dtype=bool)
    while True:  # transitive closure by squaring (n is small)
        closed = (coupled.astype(float) @ coupled.astype(float)) > 0
        if np.array_equal(closed, coupled):
            break
        coupled = closed
    label = np.argmax(coupled, axis=1)  # each coordinate's component, named by its first coordinate
    out: list[tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]] = []
    for first in np.unique(label):
        dims = np.flatnonzero(label == first)
        out.append((dims, np.flatnonzero(nz[dims].any(axis=0))))
    return out


def _block_normals(G: npt.NDArray[np.float64]) -> npt.NDArray[np.float64] | None:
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
