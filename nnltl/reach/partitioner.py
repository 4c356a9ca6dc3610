"""Partitioning of the initial set X0 as its own layer: an analysis is a partitioner times a propagator.

X0 is cut into pieces whose union contains X0 (nnltl.reach.partition: a grid within a budget along the generators
the network is sensitive to, or adaptive bisection of the pieces whose sets stick out furthest beyond simulated
states), by the settings every backend's settings extend (nnltl.reach.partition_settings). `Partitioner.reach` runs
any backend's unpartitioned reach on each piece and yields, per step, a set containing the union of the pieces'
sets. reach=lp uses the same settings and cuts on its batch of pieces.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from nnltl.config.settings import Configured
from nnltl.errors import SpecError
from nnltl.problem.layers import forward
from nnltl.problem.network import NNController
from nnltl.problem.plant import LinearSystem
from nnltl.reach import partition as part
from nnltl.reach.backend import ReachFailure
from nnltl.reach.partition_settings import PartitionSettings
from nnltl.sets import Box, ConvexSet, Ellipsoid, Polytope, Zonotope, ZonotopeUnion
from nnltl.sets.polytope import template_directions

Pieces = tuple[np.ndarray, np.ndarray]  # zonotope cells of X0: centres (P, n), generators (P, n, q)
Propagate = Callable[[ConvexSet], Iterator[ConvexSet]]  # a backend's unpartitioned R_1, R_2, ... from one piece
How = tuple[Polytope | None, tuple[type, ...], Propagate]  # what _start needs besides the pieces
P = TypeVar("P", bound="Partitioned")


class Partitioned(Configured):
    """A backend's part of the partitioning: its `partitioner`, built from its settings (a PartitionSettings), and
    `refined`, the same backend with refine_factor times as many pieces of X0."""

    config: PartitionSettings

    def __init__(self, *args: Any, **values: Any) -> None:
        super().__init__(*args, **values)
        self.partitioner = Partitioner(self.config)

    def refined(self: P) -> P | None:
        tighter = self.config.refined()
        if tighter is None:
            return None
        out = copy.copy(self)
        out.config, out.partitioner = tighter, type(self.partitioner)(tighter)
        return out


class Guide:
    """Simulated states of sampled initial points, extended lazily one step at a time (numpy forward pass)."""

    def __init__(
        self, system: LinearSystem, controller: NNController, initial_set: ConvexSet, count: int, seed: int, t0: int
    ):
        self.system, self.layers, self.t0 = system, controller.layers(), t0
        self.trajectory = [initial_set.sample(count, np.random.default_rng(seed))]

    def states(self, k: int) -> np.ndarray:
        while len(self.trajectory) <= k:
            x = self.trajectory[-1]
            self.trajectory.append(self.system.step(x, forward(self.layers, x), self.t0 + len(self.trajectory) - 1))
        return self.trajectory[k]


@dataclass(frozen=True)
class Window:
    """The simulated states' box on the refinement dims at one step: what a piece's set is measured against."""

    dims: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    width: np.ndarray


class Partitioner:
    """Cuts X0 into pieces by its settings and drives a backend's propagation of each piece."""

    def __init__(self, settings: PartitionSettings):
        self.settings = settings

    @property
    def active(self) -> bool:
        return self.settings.partition != "none"

    def mask(self, G0: np.ndarray) -> np.ndarray:
        """The generators of X0's zonotope (n, q) that may be cut (split_dims)."""
        return part.eligible(G0, None if self.settings.split_dims is None else list(self.settings.split_dims))

    def cut(
        self, base: Pieces, first: tuple[np.ndarray, np.ndarray], mask: np.ndarray, radius: float | None = None
    ) -> Pieces:
        """The pieces of the base cells (X0's zonotope, or the pieces of a union: an earlier edge's set): X0's grid
        of `cells`, or each base cell cut uniformly within its share of the budget by the first layer's (W, b)
        scores; with `radius` (an ellipsoid in its enclosing zonotope) the cells that miss the ball are dropped."""
        s, (base_c, base_G) = self.settings, base
        cells = np.ones(base_G.shape[2], dtype=int)
        if (
            s.cells is not None and len(base_c) == 1
        ):  # the grid of X0; a union (an earlier edge's set) is cut within the budget
            cells = part.cells_per_dim(base_G[0], list(s.cells))
        elif s.partition == "uniform":
            cells = part.uniform_cells(
                part.scores(base_c, base_G, *first, mask).sum(axis=0), max(1, s.budget // len(base_c))
            )
        grids = [part.grid(c, G, cells) for c, G in zip(base_c, base_G, strict=True)]
        if radius is not None:  # drop the cells of the enclosing zonotope that miss the ellipsoid
            keep = part.meets_ball(cells, radius)
            grids = [(c[keep], G[keep]) for c, G in grids]
        return np.concatenate([g[0] for g in grids]), np.concatenate([g[1] for g in grids])

    def window(self, samples: np.ndarray) -> Window:
        """The box of the simulated states on refine_dims (its width floored against zero-width dims)."""
        dims = (
            np.arange(samples.shape[1]) if self.settings.refine_dims is None else np.asarray(self.settings.refine_dims)
        )
        s_lo, s_hi = samples[:, dims].min(axis=0), samples[:, dims].max(axis=0)
        return Window(dims, s_lo, s_hi, np.maximum(s_hi - s_lo, 1e-6 * (1.0 + np.abs(s_lo) + np.abs(s_hi))))

    def worst(self, lo: np.ndarray, hi: np.ndarray, window: Window) -> np.ndarray:
        """The pieces to bisect: those whose boxes (P, d) on the window's dims stick out furthest beyond it (by more
        than tolerance of its width), at most budget - P."""
        excess = np.maximum((hi - window.hi) / window.width, (window.lo - lo) / window.width).max(axis=1)
        worst = np.argsort(-excess)[: self.settings.budget - len(lo)]
        chosen: np.ndarray = worst[excess[worst] > self.settings.tolerance]
        return chosen

    def halves(self, pieces: Pieces, first: tuple[np.ndarray, np.ndarray], mask: np.ndarray) -> Pieces:
        """Each piece bisected along its generator of highest score: children (2P, n), (2P, n, q)."""
        c, G = pieces
        return part.bisect(c, G, np.argmax(part.scores(c, G, *first, mask), axis=1))

    # ---- any backend over the pieces -------------------------------------------------------------------
    def reach(
        self,
        propagate: Propagate,
        accepts: tuple[type, ...],
        system: LinearSystem,
        controller: NNController,
        initial_set: ConvexSet,
        t0: int,
        round_off: tuple[float, float],
    ) -> Iterator[ConvexSet]:
        """R_1, R_2, ...: per step a set containing the union of `propagate`'s sets from each piece of X0 (pieces
        handed over as the sets `accepts` names; see piece_set and union). Closing this closes every piece's stream."""
        layers = controller.layers()
        first = layers[0].W, layers[0].b
        base = base_pieces(initial_set)
        mask = self.mask(base[1][0])
        radius = part.ball_radius(initial_set, base[1][0]) if isinstance(initial_set, Ellipsoid) else None
        pieces = self.cut(base, first, mask, radius)
        polytope = initial_set if isinstance(initial_set, Polytope) else None
        guide = (
            Guide(system, controller, initial_set, self.settings.guide_samples, self.settings.seed, t0)
            if self.settings.partition == "adaptive"
            else None
        )
        streams: list[Iterator[ConvexSet]] = []
        try:
            pieces, streams = _start(pieces, polytope, accepts, propagate)
            k = 0
            while True:
                sets = [next(s) for s in streams]
                k += 1
                if guide is not None:
                    pieces, streams, sets = self._refine(
                        pieces, streams, sets, guide.states(k), k, first, mask, (polytope, accepts, propagate)
                    )
                yield union(sets, accepts, round_off)
        finally:
            for s in streams:
                _close(s)

    def _refine(
        self,
        pieces: Pieces,
        streams: list[Iterator[ConvexSet]],
        sets: list[ConvexSet],
        samples: np.ndarray,
        k: int,
        first: tuple[np.ndarray, np.ndarray],
        mask: np.ndarray,
        how: How,
    ) -> tuple[Pieces, list[Iterator[ConvexSet]], list[ConvexSet]]:
        """Bisect the pieces whose sets at step k stick out furthest beyond the simulated states; the children's
        streams start from X0 again and are advanced k steps."""
        window = self.window(samples)
        while len(sets) < self.settings.budget:
            lo, hi = (np.stack(b) for b in zip(*(s.bounds(window.dims) for s in sets), strict=True))
            worst = self.worst(lo, hi, window)
            if worst.size == 0:
                break
            children, child_streams = _start(self.halves((pieces[0][worst], pieces[1][worst]), first, mask), *how)
            child_sets = []
            for s in child_streams:
                for _ in range(k):
                    current = next(s)
                child_sets.append(current)
            for j in worst:
                _close(streams[j])
            rest = np.setdiff1d(np.arange(len(sets)), worst)
            pieces = (np.concatenate([pieces[0][rest], children[0]]), np.concatenate([pieces[1][rest], children[1]]))
            streams = [streams[j] for j in rest] + child_streams
            sets = [sets[j] for j in rest] + child_sets
        return pieces, streams, sets


def base_pieces(initial_set: ConvexSet, ellipsoid_generators: int | None = None) -> Pieces:
    """The initial set as a batch of zonotope cells (B, n), (B, n, q): the pieces of a union (an earlier reach set),
    the zonotope itself, or for a polytope its bounding box (each cell is later cut by the polytope)."""
    if isinstance(initial_set, ZonotopeUnion):
        return initial_set.centers, initial_set.generator_batch
    if isinstance(initial_set, Polytope):
        z0 = Zonotope.from_box(*initial_set.bounds())
    else:
        z0 = Zonotope.from_set(initial_set, ellipsoid_generators)
    return z0.center[None], z0.generators[None]


def piece_set(c: np.ndarray, G: np.ndarray, polytope: Polytope | None, accepts: tuple[type, ...]) -> ConvexSet | None:
    """One piece as a set the backend takes (a superset of the piece): the box itself (a cell with axis-aligned
    generators), the zonotope, the polytope X0 cut by the cell's box (None when that is empty), else the box."""
    lo, hi = c - np.abs(G).sum(axis=1), c + np.abs(G).sum(axis=1)
    if polytope is not None:
        n = c.size
        try:
            return Polytope(np.vstack([polytope.H, np.eye(n), -np.eye(n)]), np.r_[polytope.h, hi, -lo])
        except SpecError as exc:
            if "empty polytope" in str(exc):
                return None
            raise
    axis_aligned = np.all(np.count_nonzero(G, axis=0) <= 1)
    if Zonotope in accepts and not axis_aligned:
        return Zonotope(c, G)
    return Box(lo, hi)


def _start(
    pieces: Pieces, polytope: Polytope | None, accepts: tuple[type, ...], propagate: Propagate
) -> tuple[Pieces, list[Iterator[ConvexSet]]]:
    """The non-empty pieces and a reach stream from each."""
    sets = [piece_set(c, G, polytope, accepts) for c, G in zip(*pieces, strict=True)]
    keep = np.array([s is not None for s in sets])
    if not keep.any():
        raise ReachFailure("no cell of the initial set's bounding box meets the initial set")
    return (pieces[0][keep], pieces[1][keep]), [propagate(s) for s in sets if s is not None]


def _close(stream: Iterator[ConvexSet]) -> None:
    close = getattr(stream, "close", None)
    if close is not None:
        close()


def union(sets: list[ConvexSet], accepts: tuple[type, ...], round_off: tuple[float, float]) -> ConvexSet:
    """A set containing the union of the pieces' sets, of a type the backend takes again as an initial set: the set
    itself (one piece), the union of zonotopes (boxes or zonotopes, when the backend takes a ZonotopeUnion), the
    bounding box of boxes, the pieces' common facets pushed out to the furthest, else the octagon template around
    the pieces (polytopes by their boxes), padded for round-off."""
    if len(sets) == 1:
        return sets[0]
    if all(isinstance(s, (Box, Zonotope)) for s in sets) and ZonotopeUnion in accepts:
        zs = [Zonotope.from_set(s) for s in sets]
        q = max(z.order for z in zs)
        G = np.stack([np.pad(z.generators, ((0, 0), (0, q - z.order))) for z in zs])
        return ZonotopeUnion(np.stack([z.center for z in zs]), G)
    boxes = [s for s in sets if isinstance(s, Box)]
    if len(boxes) == len(sets):
        return Box(np.min([s.lo for s in boxes], axis=0), np.max([s.hi for s in boxes], axis=0))
    first = sets[0]
    if isinstance(first, Polytope):
        same = [s for s in sets if isinstance(s, Polytope) and np.array_equal(s.H, first.H)]
        if len(same) == len(sets):
            return Polytope(
                first.H, np.max([s.h for s in same], axis=0)
            )  # each piece's facets, pushed out to the furthest
    d = template_directions(
        first.dim, "octagon"
    )  # a polytope's support by its box (its exact one: an LP per direction)
    h = np.max([(s.bounding_box() if isinstance(s, Polytope) else s).support(d) for s in sets], axis=0)
    return Polytope(d, h + round_off[0] + round_off[1] * np.abs(h))
