"""Cutting a zonotope by halfspaces, soundly and keeping its generators (so its correlations).

For Z = {c + G xi : |xi|_inf <= 1} and a halfspace a.x <= b, every xi of a point of Z inside the
halfspace satisfies, for each j, s_j xi_j <= b - a.c + sum_{k != j} |s_k| (s = a G: the other terms
are at least -sum |s_k|). So xi_j lies in an interval [l_j, u_j] within [-1, 1], and the zonotope
{c + G xi : xi in [l, u]} (centre c + G (l + u) / 2, generators G diag((u - l) / 2)) contains the
whole cut. An empty interval proves the cut empty. The shrunken ranges are widened by a relative
1e-9 (and kept within [-1, 1]) to cover the round-off of the new centre and generators.
"""

from __future__ import annotations

import numpy as np

WIDEN = 1e-9


def cut_zonotope(center: np.ndarray, generators: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                 sweeps: int = 2) -> tuple[np.ndarray, np.ndarray] | None:
    """A zonotope containing Z ∩ {x : normals @ x <= offsets}, or None when that cut is provably empty."""
    c, G = np.asarray(center, float), np.asarray(generators, float)
    lo, hi = -np.ones(G.shape[1]), np.ones(G.shape[1])
    for _ in range(sweeps):
        for a, b in zip(np.atleast_2d(normals), np.atleast_1d(offsets)):
            mid, rad = (lo + hi) / 2, (hi - lo) / 2
            s = (a @ G) * rad  # the constraint in the coordinates of the current ranges, zeta in [-1, 1]
            slack = b - a @ (c + G @ mid) + np.abs(s).sum() - np.abs(s)
            with np.errstate(divide="ignore", invalid="ignore"):
                bound = np.where(s != 0, slack / np.where(s != 0, s, 1.0), np.inf)
            if np.any((s == 0) & (slack < 0)):
                return None
            z_lo = np.where(s < 0, np.maximum(-1.0, bound), -1.0)
            z_hi = np.where(s > 0, np.minimum(1.0, bound), 1.0)
            if np.any(z_lo > z_hi):
                return None
            new_lo, new_hi = mid + rad * z_lo, mid + rad * z_hi
            lo, hi = np.maximum(lo, new_lo), np.minimum(hi, new_hi)
    shrunk = (lo > -1.0) | (hi < 1.0)
    if not shrunk.any():
        return c, G
    width = (hi - lo) / 2
    pad = WIDEN * (1.0 + np.abs(width))
    lo, hi = np.maximum(-1.0, lo - pad), np.minimum(1.0, hi + pad)
    return c + G @ ((lo + hi) / 2), G * ((hi - lo) / 2)
