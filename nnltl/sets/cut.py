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
import numpy.typing as npt

WIDEN = 1e-9


def cut_zonotope(
    center: npt.NDArray[np.float64],
    generators: npt.NDArray[np.float64],
    normals: npt.NDArray[np.float64],
    offsets: npt.NDArray[np.float64],
    sweeps: int = 2,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]] | None:
    """A zonotope containing Z ∩ {x : normals @ x <= offsets}, or None when that cut is provably empty."""
    c, G = np.asarray(center, float), np.asarray(generators, float)
    A, b = np.atleast_2d(normals), np.atleast_1d(offsets)
    S, room = A @ G, b - A @ c  # constraint i: S[i] . xi <= room[i]
    lo, hi = -np.ones(G.shape[1]), np.ones(G.shape[1])
    for _ in range(sweeps):
        for Si, ri in zip(S, room, strict=True):
            mid, rad = (lo + hi) / 2, (hi - lo) / 2
            s = Si * rad  # the constraint in the coordinates of the current ranges, zeta in [-1, 1]
            slack = ri - Si @ mid + np.abs(s).sum() - np.abs(s)
            pos, neg = s > 0, s < 0
            if np.any(~(pos | neg) & (slack < 0)):
                return None
            bound = np.divide(slack, s, out=np.zeros_like(s), where=pos | neg)
            new_lo = np.where(neg, mid + rad * np.maximum(-1.0, bound), lo)
            new_hi = np.where(pos, mid + rad * np.minimum(1.0, bound), hi)
            if np.any(new_lo > new_hi):
                return None
            lo, hi = np.maximum(lo, new_lo), np.minimum(hi, new_hi)
    shrunk = (lo > -1.0) | (hi < 1.0)
    if not shrunk.any():
        return c, G
    width = (hi - lo) / 2
    pad = WIDEN * (1.0 + np.abs(width))
    lo, hi = np.maximum(-1.0, lo - pad), np.minimum(1.0, hi + pad)
    return c + G @ ((lo + hi) / 2), G * ((hi - lo) / 2)
