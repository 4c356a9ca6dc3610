"""The default reachability backend: CROWN relaxation + zonotopes carried across steps + partitioning.

Per step and per partition, the clipped controller is bounded by CROWN as affine functions of
the current zonotope's generator coefficients, and the state is pushed through the exact
linear dynamics with the relaxation gap as new generators (no re-boxing, so no wrapping
effect); generators beyond `max_generators` are boxed (Girard). The initial set is cut into
pieces, uniformly or adaptively (where a piece's set sticks out furthest beyond simulated
states), within a budget, along the generators the network is sensitive to. The yielded set is
the union of the pieces (a Zonotope for one piece), or its bounding box, or a template polytope
(facet directions +-e_i, and +-e_i +- e_j for the octagon template) around it. With unroll_steps W > 0,
each step's set is instead bounded through the last W steps of the closed loop (unrolled.py). Every piece also
carries a hull box, what the input box allows its successors (symbolic.InputBox: the controller-free bound and
interval arithmetic); a piece whose zonotope sticks out of it is yielded as that box.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Iterator

import numpy as np

from nnltl.checks import fits_in_memory
from nnltl.problem.layers import forward
from nnltl.problem.network import NNController
from nnltl.errors import ConfigError
from nnltl.reach.backend import ReachBackend, ReachFailure
from nnltl.sets import Box, ConvexSet, Ellipsoid, Polytope, Zonotope, ZonotopeUnion
from nnltl.sets.polytope import _enumerate_vertices, template_directions
from nnltl.problem.plant import LinearSystem
from nnltl_plugins.reach import partition as part
from nnltl_plugins.reach.crown import Alpha, Layer, require_finite_controller
from nnltl_plugins.reach.settings import LPSettings
from nnltl_plugins.reach.symbolic import ZonotopeBatch, reduce_order, step
from nnltl_plugins.reach.unrolled import UnrolledLoop

class LPReach(ReachBackend):
    """Reach-LP-style linear relaxation with multi-step zonotopes and initial-set partitioning."""

    name = "lp"
    input_types = (Box, Zonotope, ZonotopeUnion, Ellipsoid, Polytope)

    Settings = LPSettings

    def __init__(self, **values: object):
        super().__init__(**values)
        self.alpha = Alpha(self.config.alpha_steps, self.config.alpha_lr, self.config.alpha_layers)
        self.round_off = (self.config.round_off_abs, self.config.round_off_rel)

    def refined(self) -> LPReach | None:
        """The same backend with refine_factor times as many pieces of X0, up to refine_max_budget (None past it)."""
        c = self.config
        if c.partition == "none" or c.cells is not None or c.budget >= c.refine_max_budget:
            return None
        tighter = copy.copy(self)
        tighter.config = dataclasses.replace(c, budget=min(c.budget * c.refine_factor, c.refine_max_budget))
        return tighter

    def check_input(self, initial_set: ConvexSet) -> None:
        """The base check, and every count of pieces of X0 fits in memory: a step holds each piece's current and next
        zonotope, of up to max_generators generators each (nnltl.checks.fits_in_memory)."""
        super().check_input(initial_set)
        n = initial_set.dim
        each = 2 * 8 * n * (self.config.max_generators + 1)
        counts = {"reach.budget": self.config.budget, "reach.refine_max_budget": self.config.refine_max_budget, "reach.time_budget": self.config.time_budget,
                  "the product of reach.cells": int(np.prod(self.config.cells, dtype=object)) if self.config.cells else 0}
        for key, count in counts.items():
            fits_in_memory(key, count, each, "piece of X0")

    # ---- the lazy sequence of sets ------------------------------------------------------------
    def reach(self, system: LinearSystem, controller: NNController, initial_set: ConvexSet, t0: int = 0) -> Iterator[ConvexSet]:
        self.check_input(initial_set)
        require_finite_controller(controller)
        n = system.n_states
        if self.config.max_generators < n:
            raise ConfigError(f"reach.max_generators must be at least the state dimension {n}, got {self.config.max_generators}")
        polytope = initial_set if isinstance(initial_set, Polytope) else None
        base_c, base_G = self._base_pieces(initial_set)
        layers = controller.layers()
        mask = part.eligible(base_G[0], self.config.split_dims)
        first = layers[0].W, layers[0].b
        cells = np.ones(base_G.shape[2], dtype=int)
        if self.config.cells is not None and len(base_c) == 1:  # the grid of X0; a union (an earlier edge's set) is cut within the budget
            cells = part.cells_per_dim(base_G[0], self.config.cells)
        elif self.config.partition == "uniform":
            cells = part.uniform_cells(part.scores(base_c, base_G, *first, mask).sum(axis=0), max(1, self.config.budget // len(base_c)))
        grids = [part.grid(c, G, cells) for c, G in zip(base_c, base_G)]
        radius = _ball_radius(initial_set, base_G[0]) if isinstance(initial_set, Ellipsoid) else None
        if radius is not None:  # drop the cells of the enclosing zonotope that miss the ellipsoid
            keep = part.meets_ball(cells, radius)
            grids = [(c[keep], G[keep]) for c, G in grids]
        init, state = _start((np.concatenate([g[0] for g in grids]), np.concatenate([g[1] for g in grids])), polytope)
        guide = _Guide(system, controller, initial_set, self.config.guide_samples, self.config.seed, t0) if self.config.partition == "adaptive" else None
        ctx = (layers, system, t0, polytope)
        loop = UnrolledLoop(layers, system, self.config.unroll_steps, self.config.lower_slope, self.config.intermediate, self.round_off, self.alpha,
                            self.config.chunk) if self.config.unroll_steps else None
        known = [initial_set]  # known[k]: a set of every state at t0 + k (X0, then each set's box)
        k = 0
        while True:
            if loop is not None:
                state = self._checked(loop.step(state, t0 + k, known[k]), t0 + k)
            elif self.config.time_budget > len(state.c):
                state = self._advance_split(state, layers, system, t0 + k, known[k])
            else:
                state = self._advance(state, layers, system, t0 + k, known[k])
            k += 1
            if guide is not None:
                init, state = self._refine(init, state, guide.states(k), ctx, k, mask, first, known)
            settled = state.settled(self.round_off)
            lo, hi = settled.bounds()
            known.append(Box(lo.min(axis=0), hi.max(axis=0)))
            yield self._output(settled, polytope is not None)

    def _base_pieces(self, initial_set: ConvexSet) -> tuple[np.ndarray, np.ndarray]:
        """The initial set as a batch of zonotope cells (B, n), (B, n, q): the pieces of a union (an earlier
        reach set), the zonotope itself, or for a polytope its bounding box (cut later by the polytope)."""
        if isinstance(initial_set, ZonotopeUnion):
            return initial_set.centers, initial_set.generator_batch
        if isinstance(initial_set, Polytope):
            z0 = Zonotope.from_box(*initial_set.bounds())
        else:
            z0 = Zonotope.from_set(initial_set, self.config.ellipsoid_generators)
        return z0.center[None], z0.generators[None]

    def _advance(self, z: ZonotopeBatch, layers: list[Layer], system: LinearSystem, t: int,
                 known: ConvexSet) -> ZonotopeBatch:
        """One step (symbolic.step; known: a set of every state at t)."""
        return self._checked(step(z, layers, system, t, self.config.lower_slope, self.round_off, self.config.intermediate, self.alpha,
                                  self.config.alpha_objective, self.config.time_splits, known), t)

    def _checked(self, z: ZonotopeBatch, t: int) -> ZonotopeBatch:
        """The state at t + 1 after order reduction; ReachFailure if its bounds overflowed."""
        z = reduce_order(z, self.config.max_generators)
        if not all(np.all(np.isfinite(a)) for a in (z.c, z.G, z.pad, z.M)):
            raise ReachFailure(f"zonotope bounds overflowed at time {t + 1}")
        return z

    def _advance_split(self, z: ZonotopeBatch, layers: list[Layer], system: LinearSystem, t: int,
                       known: ConvexSet) -> ZonotopeBatch:
        """One step, after bisecting (in time) the pieces whose next sets are widest, up to time_budget pieces: each
        is cut in two along its generator of highest partition score (the children's union is the piece exactly), so
        the children are bounded on half the set."""
        nxt = self._advance(z, layers, system, t, known)
        P = len(z.c)
        lo, hi = nxt.bounds()
        width = hi - lo
        score = (width / np.maximum(np.median(width, axis=0), 1e-12)).sum(axis=1)
        worst = np.argsort(-score)[: max(0, min(P, self.config.time_budget - P))]
        if worst.size == 0 or z.G.shape[2] == 0:  # the budget is spent, or the pieces have no generator to cut
            return nxt
        mask = np.ones(z.G.shape[2], dtype=bool)
        which = np.argmax(part.scores(z.c[worst], z.G[worst], layers[0].W, layers[0].b, mask), axis=1)
        c, G = part.bisect(z.c[worst], z.G[worst], which)
        twice = np.concatenate([worst, worst])
        hull = None if z.hull is None else z.hull[twice]  # each half lies in its parent's hull box
        halves = ZonotopeBatch(c, G, z.pad[twice], z.M[twice], z.V[twice], hull)
        rest = np.setdiff1d(np.arange(P), worst)
        return ZonotopeBatch.concat([nxt.take(rest), self._advance(halves, layers, system, t, known)])

    def _refine(self, init, state: ZonotopeBatch, samples: np.ndarray, ctx, k: int, mask, first, known):
        """Bisect the pieces whose sets stick out furthest beyond the simulated states at step k (known: sets of
        every state at the steps before)."""
        layers, system, t0, polytope = ctx
        dims = np.arange(state.c.shape[1]) if self.config.refine_dims is None else np.asarray(self.config.refine_dims)
        s_lo, s_hi = samples[:, dims].min(axis=0), samples[:, dims].max(axis=0)
        width = np.maximum(s_hi - s_lo, 1e-6 * (1.0 + np.abs(s_lo) + np.abs(s_hi)))
        while len(state.c) < self.config.budget:
            lo, hi = state.bounds(dims)
            excess = np.maximum((hi - s_hi) / width, (s_lo - lo) / width).max(axis=1)
            worst = np.argsort(-excess)[: self.config.budget - len(state.c)]
            worst = worst[excess[worst] > self.config.tolerance]
            if worst.size == 0:
                break
            which = np.argmax(part.scores(init[0][worst], init[1][worst], *first, mask), axis=1)
            children, child_state = _start(part.bisect(init[0][worst], init[1][worst], which), polytope)
            for j in range(k):
                child_state = self._advance(child_state, layers, system, t0 + j, known[j])
            rest = np.setdiff1d(np.arange(len(state.c)), worst)
            init = (np.concatenate([init[0][rest], children[0]]), np.concatenate([init[1][rest], children[1]]))
            state = ZonotopeBatch.concat([state.take(rest), child_state])
        return init, state

    def _output(self, z: ZonotopeBatch, polytope_input: bool) -> ConvexSet:
        """The union of the pieces as zonotopes (a template polytope for polytope inputs), or a box / template."""
        n = z.c.shape[1]
        if self.config.output == "box":
            lo, hi = z.bounds()
            return Box(lo.min(axis=0), hi.max(axis=0)).inflate(*self.round_off)
        if self.config.output == "polytope" or polytope_input:
            d = template_directions(n, self.config.polytope_template)
            h = (z.c @ d.T + np.abs(np.einsum("kn,pnq->pkq", d, z.full_generators())).sum(-1) + z.polytope_support(d)).max(axis=0)
            return Polytope(d, h + self.round_off[0] + self.round_off[1] * np.abs(h))
        G = z.full_generators()
        return Zonotope(z.c[0], G[0]) if len(z.c) == 1 else ZonotopeUnion(z.c, G)


def _ball_radius(ellipsoid: Ellipsoid, G: np.ndarray) -> float | None:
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


def _start(cells: tuple[np.ndarray, np.ndarray], polytope: Polytope | None):
    """Time-0 states of the cells: the zonotopes themselves, or the polytope cut by each box cell (empty cuts dropped)."""
    c, G = cells
    if polytope is None:
        return cells, ZonotopeBatch.zonotopes(c, G)
    n = c.shape[1]
    rad = np.abs(G).sum(axis=2)
    H = np.vstack([polytope.H, np.eye(n), -np.eye(n)])
    vertices = [_enumerate_vertices(H, np.r_[polytope.h, ci + ri, ri - ci]) for ci, ri in zip(c, rad)]
    keep = np.array([len(v) > 0 for v in vertices])
    if not keep.any():
        raise ReachFailure("no cell of the polytope's bounding box meets the polytope (vertex enumeration failed)")
    nv = max(len(v) for v in vertices)
    V = np.stack([np.concatenate([v, np.repeat(v[:1], nv - len(v), axis=0)]) for v in vertices if len(v)])
    P = int(keep.sum())
    state = ZonotopeBatch(np.zeros((P, n)), np.zeros((P, n, 0)), np.zeros((P, n)), np.broadcast_to(np.eye(n), (P, n, n)).copy(), V)
    return (c[keep], G[keep]), state


class _Guide:
    """Simulated states of sampled initial points, extended lazily one step at a time (numpy forward pass)."""

    def __init__(self, system: LinearSystem, controller: NNController, initial_set: ConvexSet, count: int, seed: int, t0: int):
        self.system, self.layers, self.t0 = system, controller.layers(), t0
        self.trajectory = [initial_set.sample(count, np.random.default_rng(seed))]

    def states(self, k: int) -> np.ndarray:
        while len(self.trajectory) <= k:
            x = self.trajectory[-1]
            self.trajectory.append(self.system.step(x, forward(self.layers, x), self.t0 + len(self.trajectory) - 1))
        return self.trajectory[k]
