"""Branching in time: the controller bounds of a piece from bounds on its halves, merged back into one.

The current set of piece p, {c + G xi + M z}, is cut into 2^s children along its s generators of highest
partition score (those moving the unstable first-layer neurons most), each child's clipped controller is
bounded by CROWN (fewer unstable neurons, so tighter), and the children's affine bounds, rewritten in the
parent's xi, are merged into one affine lower and upper bound valid on the whole parent: a candidate form (the
children's mean, a child's own, or the unsplit bound), shifted by the largest amount any child's own bound exceeds
it on that child's cell (closed form over the cell's box and the polytope vertices), the pair of least gap kept,
so the merged gap is never above the unsplit one. So the piece count stays the same (no growth across
steps) and each bound is sound: on child h's cell the true output lies within child h's bounds, which lie
within the merged ones there.
"""

from __future__ import annotations

import itertools

import numpy as np

from nnltl.reach import partition as part
from nnltl_plugins.reach.crown import AffineBounds, Layer, controller_bounds


def children(c: np.ndarray, G: np.ndarray, splits: int, W1: np.ndarray, b1: np.ndarray):
    """The 2^s children of each piece (child-major: rows h * P + p), the split generators (P, s) and the sign
    patterns (2^s, s): child (h, p) is c_p + sum_j sign_hj g_j / 2 with the split columns halved."""
    P, n, q = G.shape
    s = min(splits, q)
    which = np.argsort(-part.scores(c, G, W1, b1, np.ones(q, bool)), axis=1)[:, :s]  # (P, s)
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=s))).reshape(-1, s)  # (2^s, s)
    rows = np.arange(P)[:, None]
    g = G.transpose(0, 2, 1)[rows, which]  # (P, s, n)
    Gh = G.copy()
    Gh.transpose(0, 2, 1)[rows, which] = g / 2
    cc = c[None] + 0.5 * np.einsum("hs,psn->hpn", signs, g)  # (2^s, P, n)
    return cc.reshape(-1, n), np.broadcast_to(Gh, (len(signs), P, n, q)).reshape(-1, n, q), which, signs


def merge(
    bnd: AffineBounds, P: int, which: np.ndarray, signs: np.ndarray, V: np.ndarray, plain: AffineBounds | None = None
) -> AffineBounds:
    """One affine bound per parent from its children's (rows h * P + p, in the child's xi). Candidate slopes for the
    merged upper and lower forms: the children's mean, each child's own and the unsplit bound `plain`; each candidate
    is shifted by the most any child's bound exceeds it on that child's cell (so each is sound; `plain`, valid by
    itself, only when that shift tightens it), and per row the pair of smallest gap (ub - lb + |uA - lA|_1 + the
    polytope part) is kept: never above plain's."""
    H, _ = signs.shape
    rows = np.arange(P)[:, None]

    def parent(A, b):
        """A child's form in the parent's xi: xi_j = (sign + xi'_j) / 2 on the split columns j."""
        A = A.reshape(H, P, *A.shape[1:]).copy()  # (H, P, o, q)
        b = b.reshape(H, P, -1)
        Aj = A.transpose(0, 1, 3, 2)[:, rows, which]  # (H, P, s, o)
        b = b - np.einsum("hs,hpso->hpo", signs, Aj)
        A.transpose(0, 1, 3, 2)[:, rows, which] = 2.0 * Aj
        return A, b

    def excess(A, Z, b, A0, Z0, b0):
        """max over child h's cell of (child - candidate) form, (H, P, o)."""
        d, dZ, d0 = A - A0, Z - Z0, b - b0
        dj = d.transpose(0, 1, 3, 2)[:, rows, which]  # (H, P, s, o)
        free = np.abs(d).sum(-1) - np.abs(dj).sum(2)  # the unsplit columns over [-1, 1]
        split = (dj * (0.5 * signs[:, None, :, None]) + 0.5 * np.abs(dj)).sum(2)  # xi_j in [0, 1] or [-1, 0]
        vz = np.einsum("hpon,pvn->hpov", dZ, V).max(-1)
        return d0 + free + split + vz

    sides = []
    for A, Z, b, sign in ((bnd.upper_A, bnd.upper_Z, bnd.upper_b, 1.0), (bnd.lower_A, bnd.lower_Z, bnd.lower_b, -1.0)):
        A, b = parent(A, b)
        Z = Z.reshape(H, P, *Z.shape[1:])
        cands = [(A.mean(0), Z.mean(0), b.mean(0), False)] + [(A[h], Z[h], b[h], False) for h in range(H)]
        if plain is not None:  # valid on the whole parent by itself: shifted only inwards
            cands.append(
                (plain.upper_A, plain.upper_Z, plain.upper_b, True)
                if sign > 0
                else (plain.lower_A, plain.lower_Z, plain.lower_b, True)
            )
        merged = []
        for (
            A0,
            Z0,
            b0,
            valid,
        ) in cands:  # upper: cand + max_h max_cell (U_h - cand); lower: cand - max_h max_cell (cand - L_h)
            shift = excess(sign * A, sign * Z, sign * b, sign * A0, sign * Z0, sign * b0).max(0)
            merged.append((A0, Z0, b0 + sign * (np.minimum(shift, 0.0) if valid else shift)))
        sides.append(merged)
    best, best_gap = None, None
    for uA, uZ, ub in sides[0]:
        for lA, lZ, lb in sides[1]:
            gap = ub - lb + np.abs(uA - lA).sum(-1) + np.einsum("pon,pvn->pov", uZ - lZ, V).max(-1)
            if best is None:
                best, best_gap = [lA, lZ, lb, uA, uZ, ub], gap
                continue
            take = gap < best_gap
            best_gap = np.where(take, gap, best_gap)
            best = [
                np.where(take[..., None], new, old) if new.ndim == 3 else np.where(take, new, old)
                for new, old in zip((lA, lZ, lb, uA, uZ, ub), best, strict=True)
            ]
    return AffineBounds(*best, V)


def split_controller_bounds(
    layers: list[Layer],
    u_lo: np.ndarray,
    u_hi: np.ndarray,
    inputs: tuple[np.ndarray, ...],
    lower_slope: str,
    intermediate: str,
    alpha,
    objective_for,
    splits: int,
) -> AffineBounds:
    """crown.controller_bounds of each piece from its 2^splits children, merged (see the module). objective_for(G)
    builds the alpha objective of a batch with generators G (or None)."""
    c, G, M, V = inputs
    P = len(c)
    cc, Gc, which, signs = children(c, G, splits, layers[0].W, layers[0].b)
    H = len(signs)
    rep = lambda a: np.broadcast_to(a, (H, *a.shape)).reshape(H * P, *a.shape[1:])  # noqa: E731
    child_inputs = (cc, Gc, rep(M), rep(V))
    bnd = controller_bounds(
        layers,
        u_lo,
        u_hi,
        child_inputs,
        lower_slope,
        intermediate,
        alpha,
        None if objective_for is None else objective_for(Gc, rep(V)),
    )
    plain = controller_bounds(
        layers,
        u_lo,
        u_hi,
        inputs,
        lower_slope,
        intermediate,
        alpha,
        None if objective_for is None else objective_for(G, V),
    )
    return merge(bnd, P, which, signs, V, plain)
