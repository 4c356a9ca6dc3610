"""Partitions of a zonotope initial set {c + G xi}: cuts of xi's box along chosen generators.

The geometry of nnltl.reach.partitioner's pieces (which drives any backend over them) and of reach=lp's
batched pieces.

A cut of generator j into k cells gives k zonotopes whose union is the parent exactly. Only
generators that matter are cut: a generator's score is how strongly it moves the first-layer
pre-activations of the neurons that are unstable on the piece (those whose relaxation is
loose), sum_h |(W_1 g_j)_h|; with no unstable neuron, of all of them. Thin or irrelevant
directions (the 6-D quadrotor's velocity spread, an axis the network is linear in) stay whole.
"""

from __future__ import annotations

import numpy as np

from nnltl.errors import ConfigError
from nnltl.sets import Ellipsoid


def eligible(G0: np.ndarray, split_dims: list[int] | None) -> np.ndarray:
    """Mask (q,) of generators that may be cut: those whose largest component lies in split_dims."""
    n = G0.shape[0]
    if split_dims is None:
        return np.ones(G0.shape[1], dtype=bool)
    dims = np.asarray(list(split_dims), dtype=int)
    if dims.size == 0 or np.any((dims < 0) | (dims >= n)):
        raise ConfigError(f"reach.split_dims must be state indices in 0..{n - 1}, got {list(split_dims)}")
    return np.isin(np.argmax(np.abs(G0), axis=0), dims)


def scores(c: np.ndarray, G: np.ndarray, W1: np.ndarray, b1: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Score of each generator of each piece {c_p + G_p xi}, (P, q); 0 where not eligible."""
    moves = np.abs(np.einsum("hn,pnq->phq", W1, G))  # (P, h, q)
    mid, rad = c @ W1.T + b1, moves.sum(axis=2)
    unstable = np.abs(mid) < rad
    weight = np.where(unstable.any(axis=1, keepdims=True), unstable, True)
    score: np.ndarray = (moves * weight[:, :, None]).sum(axis=1) * mask
    return score


def uniform_cells(score: np.ndarray, budget: int) -> np.ndarray:
    """Cells per generator with product <= budget: repeatedly double the generator of largest score per cell."""
    cells = np.ones(score.size, dtype=int)
    if not np.any(score > 0):
        return cells
    while True:
        j = int(np.argmax(score / cells))
        if np.prod(cells) * 2 > budget or score[j] == 0:
            return cells
        cells[j] *= 2


def cells_per_dim(G0: np.ndarray, cells: list[int]) -> np.ndarray:
    """Cells per generator (q,) from cells per state dim: per dim d, of the generators whose largest component
    lies in d, the longest along d is cut into cells[d] slabs; the others stay whole (at most prod(cells) pieces)."""
    n = G0.shape[0]
    counts = np.asarray(list(cells), dtype=int)
    if counts.shape != (n,) or np.any(counts < 1):
        raise ConfigError(f"reach.cells must be {n} positive integers (cells per state dim), got {list(cells)}")
    size = np.abs(G0)
    dominant = np.argmax(size, axis=0)
    per_generator = np.ones(G0.shape[1], dtype=int)
    for d in np.unique(dominant):
        mine = np.flatnonzero(dominant == d)
        per_generator[mine[np.argmax(size[d, mine])]] = counts[d]
    return per_generator


def _mesh(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The generators that are cut (k,) and the cell centres in their xi coordinates (P, k)."""
    cut = np.flatnonzero(
        cells > 1
    )  # generators kept whole contribute centre 0 (a mesh over all exceeds numpy's 32 axes)
    axes = [(-1.0 + (2.0 * np.arange(cells[j]) + 1.0) / cells[j]) for j in cut]  # cell centres in xi_j
    mesh = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(cut)) if cut.size else np.zeros((1, 0))
    return cut, mesh


def grid(c: np.ndarray, G: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pieces of {c + G xi} cut into cells[j] equal slabs along each generator j: (P, n), (P, n, q)."""
    cut, mesh = _mesh(cells)
    centers = c + mesh @ G[:, cut].T
    Gs = np.broadcast_to(G / cells, (len(mesh), *G.shape)).copy()
    return centers, Gs


def meets_ball(cells: np.ndarray, radius: float) -> np.ndarray:
    """Which cells of grid(c, G, cells) meet the ball |xi|_2 <= radius, (P,): the cell's nearest xi to 0 is in it."""
    cut, mesh = _mesh(cells)
    nearest = np.maximum(
        np.abs(mesh) - 1.0 / cells[cut], 0.0
    )  # per cut axis; a whole generator's range [-1, 1] holds 0
    meets: np.ndarray = (nearest**2).sum(axis=1) <= radius**2
    return meets


def bisect(c: np.ndarray, G: np.ndarray, which: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Halve each piece k along its generator which[k]: 2P children, (2P, n), (2P, n, q)."""
    rows = np.arange(len(c))
    g = G[rows, :, which]  # (P, n)
    Gh = G.copy()
    Gh[rows, :, which] = g / 2
    return np.concatenate([c - g / 2, c + g / 2]), np.concatenate([Gh, Gh])


def ball_radius(ellipsoid: Ellipsoid, G: np.ndarray) -> float | None:
    """r with the ellipsoid inside {c + G xi : |xi|_2 <= r}, for a square invertible G (else None).

    In xi the ellipsoid is {xi^T M xi <= 1}, M = (L^-1 G)^T (L^-1 G), so |xi| <= 1 / sigma_min(L^-1 G);
    r is that, widened by 1e-9 against round-off."""
    if G.shape[0] != G.shape[1]:
        return None
    with np.errstate(all="ignore"):
        try:
            smallest = float(np.linalg.svd(np.linalg.solve(ellipsoid.factor, G), compute_uv=False).min())
        except np.linalg.LinAlgError:
            return None
    return (1.0 + 1e-9) / smallest if np.isfinite(smallest) and smallest > 0 else None
