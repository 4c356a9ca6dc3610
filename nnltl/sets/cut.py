"""Cutting a zonotope by halfspaces, soundly and keeping its generators (so its correlations).

Contraction. For Z = {c + G xi : |xi|_inf <= 1} and a halfspace a.x <= b, every xi of a point of Z
inside the halfspace satisfies, for each j, s_j xi_j <= b - a.c + sum_{k != j} |s_k| (s = a G: the
other terms are at least -sum |s_k|). So xi_j lies in an interval [l_j, u_j] within [-1, 1], and the
zonotope {c + G xi : xi in [l, u]} (centre c + G (l + u) / 2, generators G diag((u - l) / 2))
contains the whole cut. An empty interval proves the cut empty. For one halfspace these are the
tightest ranges of each xi_j, yet the box of ranges still reaches beyond the halfspace: a.x can
exceed b by up to sum_j |s_j| (u_j - l_j) - (b - a.c_min), each generator's range being bounded alone.

Elimination (for a halfspace the contracted zonotope still crosses). A point x of Z with a.x <= b
has a.x = t for some t in [m, b], m = a.c - sum |s_j| the least a.x over Z. Solving t = a.c + s.xi for
the coefficient xi_k with the largest |s_k| gives x = c + g_k (t - a.c) / s_k + sum_{j != k}
(g_j - g_k s_j / s_k) xi_j: a zonotope in (xi_{j != k}, t) that contains the cut (the bound
|xi_k| <= 1 is dropped) and whose extent along a is exactly [m, b]. It is contracted again and kept
when its bounding box has a smaller volume than the current one's (it may be a little wider along
other axes: the eliminated generator's part along them is spread over the others).

Round-off: contracted ranges are widened by a relative 1e-9 (within [-1, 1]); an eliminated zonotope
gets one box generator per axis of a relative 1e-9 of its extent.
"""

from __future__ import annotations

import numpy as np

WIDEN = 1e-9

Cut = tuple[np.ndarray, np.ndarray]


def cut_zonotope(center: np.ndarray, generators: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                 sweeps: int = 2) -> Cut | None:
    """A zonotope containing Z ∩ {x : normals @ x <= offsets}, or None when that cut is provably empty."""
    A, b = np.atleast_2d(np.asarray(normals, float)), np.atleast_1d(np.asarray(offsets, float))
    best = contract(np.asarray(center, float), np.asarray(generators, float), A, b, sweeps)
    eliminated = False
    for a, bound in zip(A, b):
        if best is None:
            return None
        c, G = best
        if a @ c + np.abs(a @ G).sum() <= bound:
            continue  # this halfspace no longer crosses the zonotope
        candidate = eliminate(c, G, a, bound)
        if candidate is None:
            continue
        candidate = contract(*candidate, A, b, sweeps)
        if candidate is None:
            return None  # a zonotope containing the cut has no point in the halfspaces
        if narrower(candidate, best):
            best, eliminated = candidate, True
    if best is None or not eliminated:
        return best
    c, G = best
    return c, np.c_[G, np.diag(WIDEN * (np.abs(c) + np.abs(G).sum(axis=1) + 1.0))]


def contract(c: np.ndarray, G: np.ndarray, A: np.ndarray, b: np.ndarray, sweeps: int) -> Cut | None:
    """Z with each coefficient's range contracted to the halfspaces A x <= b (module docstring), or None if empty."""
    S, room = A @ G, b - A @ c  # constraint i: S[i] . xi <= room[i]
    crossing = room < np.abs(S).sum(axis=1)  # the others hold on all of Z: they contract nothing
    S, room = S[crossing], room[crossing]
    lo, hi = -np.ones(G.shape[1]), np.ones(G.shape[1])
    for _ in range(sweeps):
        for Si, ri in zip(S, room):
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


def eliminate(c: np.ndarray, G: np.ndarray, a: np.ndarray, b: float) -> Cut | None:
    """A zonotope containing Z ∩ {a.x <= b} whose extent along a is [min over Z of a.x, b] (module docstring)."""
    s = a @ G
    k = int(np.argmax(np.abs(s)))
    if s[k] == 0.0:
        return None
    low = a @ c - np.abs(s).sum()
    mid, rad = (low + b) / 2, (b - low) / 2
    g = G[:, k] / s[k]
    rest = np.delete(G, k, axis=1) - np.outer(g, np.delete(s, k))
    return c + g * (mid - a @ c), np.c_[rest, g * rad]


def narrower(new: Cut, old: Cut) -> bool:
    """new's bounding box has the smaller volume (the product of its widths, each axis relative to old's)."""
    w_new, w_old = np.abs(new[1]).sum(axis=1), np.abs(old[1]).sum(axis=1)
    tiny = 1e-12 * (w_old.max() + 1.0)  # a flat axis counts as this wide
    return bool(np.log((w_new + tiny) / (w_old + tiny)).sum() < -1e-6)
