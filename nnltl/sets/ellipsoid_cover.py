"""An enclosing zonotope of an ellipsoid with more generators than its bounding box.

E = {c + L v : |v|_2 <= 1}, L along E's principal axes. Take k unit directions V in v-space
(the axes, then further directions); the zonotope {V xi} contains the ball of radius rho = its
smallest facet distance (computed exactly from its facets), so {c + L V xi / rho} contains E.
Of the first n, n+1, ..., k directions the set of least volume is used: in 2-D more
directions always help (a 2k-gon), in higher dimensions extra generators can cost volume, and
the principal-axes box (k = n) is already tighter than the axis-aligned bounding box.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
import numpy.typing as npt

from nnltl.errors import SpecError
from nnltl.sets.ellipsoid import Ellipsoid
from nnltl.sets.zonotope_facets import facets


def directions(n: int, k: int) -> npt.NDArray[np.float64]:
    """k unit directions in R^n (columns): in 2-D equally spaced angles, else the axes then (e_i +- e_j)/sqrt 2."""
    if n == 2:
        angles = np.pi * np.arange(k) / k
        return np.vstack([np.cos(angles), np.sin(angles)])
    cols = list(np.eye(n))
    for i, j in combinations(range(n), 2):
        for sign in (1.0, -1.0):
            v = np.zeros(n)
            v[i], v[j] = 1.0, sign
            cols.append(v / np.sqrt(2.0))
    return np.array(cols[:k]).T


def enclosing_generators(e: Ellipsoid, generators: int | None = None) -> npt.NDArray[np.float64]:
    """Generators G, at most `generators` columns (default 2n, at least n), of a zonotope {e.center + G xi} that
    contains e."""
    n = e.dim
    k = 2 * n if generators is None else int(generators)
    if k < n:
        raise SpecError(f"an enclosing zonotope of a {n}-D ellipsoid needs at least {n} generators, got {k}")
    V = directions(n, min(k, n + n * (n - 1)) if n != 2 else k)
    best, best_volume = np.eye(n), 1.0  # the principal-axes box: rho = 1, volume 2^n
    for j in range(n + 1, V.shape[1] + 1):
        H, h = facets(np.zeros(n), V[:, :j])
        if H.size == 0:  # too many facets to check exactly
            break
        scaled = V[:, :j] / float(np.min(h / np.linalg.norm(H, axis=1)))
        volume = _volume(scaled) / 2.0**n
        if volume < best_volume:
            best, best_volume = scaled, volume
    enclosing: npt.NDArray[np.float64] = e.factor @ best * (1.0 + 1e-12)  # round-off: the ball lies strictly inside
    return enclosing


def _volume(G: npt.NDArray[np.float64]) -> float:
    """Volume of {G xi}: 2^n times the sum of |det| over the n-subsets of generators."""
    n, q = G.shape
    subsets = np.array(list(combinations(range(q), n)))
    return float(2.0**n * np.abs(np.linalg.det(G[:, subsets].transpose(1, 0, 2))).sum())
