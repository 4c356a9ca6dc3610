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

from collections.abc import Iterator

import numpy as np

from nnltl.checks import fits_in_memory
from nnltl.errors import ConfigError
from nnltl.problem.network import NNController
from nnltl.problem.plant import LinearSystem
from nnltl.reach import partition as part
from nnltl.reach.backend import ReachBackend, ReachFailure
from nnltl.reach.partitioner import Guide, Partitioned, base_pieces
from nnltl.sets import Box, ConvexSet, Ellipsoid, Polytope, Zonotope, ZonotopeUnion
from nnltl.sets.polytope import _enumerate_vertices, template_directions
from nnltl_plugins.reach.crown import Alpha, Layer, require_finite_controller
from nnltl_plugins.reach.settings import LPSettings
from nnltl_plugins.reach.symbolic import ZonotopeBatch, reduce_order, step
from nnltl_plugins.reach.unrolled import UnrolledLoop


class LPReach(Partitioned, ReachBackend):
    """Reach-LP-style linear relaxation with multi-step zonotopes and initial-set partitioning."""

    name = "lp"
    input_types = (Box, Zonotope, ZonotopeUnion, Ellipsoid, Polytope)

    Settings = LPSettings

    def __init__(self, **values: object):
        super().__init__(**values)
        self.alpha = Alpha(self.config.alpha_steps, self.config.alpha_lr, self.config.alpha_layers)
        self.round_off = (self.config.round_off_abs, self.config.round_off_rel)

    def activation_limit(self) -> tuple[tuple[str, ...], str] | None:
        """Every activation, but alpha-CROWN optimises ReLU lower slopes and the unrolled loop carries the state
        through ReLU layers only."""
        if self.config.alpha_steps > 0:
            return ("relu", "leaky_relu"), "reach.alpha_steps > 0 optimises the lower slopes of (leaky) ReLUs only"
        if self.config.unroll_steps > 0:
            return ("relu",), "reach.unroll_steps > 0 carries the state through ReLU layers only"
        return None

    def check_input(self, initial_set: ConvexSet) -> None:
        """The base check, and every count of pieces of X0 fits in memory: a step holds each piece's current and next
        zonotope, of up to max_generators generators each (nnltl.checks.fits_in_memory)."""
        super().check_input(initial_set)
        n = initial_set.dim
        each = 2 * 8 * n * (self.config.max_generators + 1)
        counts = {
            "reach.budget": self.config.budget,
            "reach.refine_max_budget": self.config.refine_max_budget,
            "reach.time_budget": self.config.time_budget,
            "the product of reach.cells": int(np.prod(self.config.cells, dtype=object)) if self.config.cells else 0,
        }
        for key, count in counts.items():
            fits_in_memory(key, count, each, "piece of X0")

    # ---- the lazy sequence of sets ------------------------------------------------------------
    def reach(
        self, system: LinearSystem, controller: NNController, initial_set: ConvexSet, t0: int = 0
    ) -> Iterator[ConvexSet]:
        self.check_input(initial_set)
        self.check_controller(controller)
        require_finite_controller(controller)
        n = system.n_states
        if self.config.max_generators < n:
            raise ConfigError(
                f"reach.max_generators must be at least the state dimension {n}, got {self.config.max_generators}"
            )
        polytope = initial_set if isinstance(initial_set, Polytope) else None
        base = base_pieces(initial_set, self.config.ellipsoid_generators)
        layers = controller.layers()
        s = self.partitioner.settings
        mask = self.partitioner.mask(base[1][0])
        first = layers[0].W, layers[0].b
        radius = part.ball_radius(initial_set, base[1][0]) if isinstance(initial_set, Ellipsoid) else None
        init, state = _start(self.partitioner.cut(base, first, mask, radius), polytope)
        guide = (
            Guide(system, controller, initial_set, s.guide_samples, s.seed, t0) if s.partition == "adaptive" else None
        )
        ctx = (layers, system, t0, polytope)
        loop = (
            UnrolledLoop(
                layers,
                system,
                self.config.unroll_steps,
                self.config.lower_slope,
                self.config.intermediate,
                self.round_off,
                self.alpha,
                self.config.chunk,
            )
            if self.config.unroll_steps
            else None
        )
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

    def _advance(
        self, z: ZonotopeBatch, layers: list[Layer], system: LinearSystem, t: int, known: ConvexSet
    ) -> ZonotopeBatch:
        """One step (symbolic.step; known: a set of every state at t)."""
        return self._checked(
            step(
                z,
                layers,
                system,
                t,
                self.config.lower_slope,
                self.round_off,
                self.config.intermediate,
                self.alpha,
                self.config.alpha_objective,
                self.config.time_splits,
                known,
            ),
            t,
        )

    def _checked(self, z: ZonotopeBatch, t: int) -> ZonotopeBatch:
        """The state at t + 1 after order reduction; ReachFailure if its bounds overflowed."""
        z = reduce_order(z, self.config.max_generators)
        if not all(np.all(np.isfinite(a)) for a in (z.c, z.G, z.pad, z.M)):
            raise ReachFailure(f"zonotope bounds overflowed at time {t + 1}")
        return z

    def _advance_split(
        self, z: ZonotopeBatch, layers: list[Layer], system: LinearSystem, t: int, known: ConvexSet
    ) -> ZonotopeBatch:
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
        window = self.partitioner.window(samples)
        while len(state.c) < self.partitioner.settings.budget:
            worst = self.partitioner.worst(*state.bounds(window.dims), window)
            if worst.size == 0:
                break
            children, child_state = _start(
                self.partitioner.halves((init[0][worst], init[1][worst]), first, mask), polytope
            )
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
            h = (
                z.c @ d.T + np.abs(np.einsum("kn,pnq->pkq", d, z.full_generators())).sum(-1) + z.polytope_support(d)
            ).max(axis=0)
            return Polytope(d, h + self.round_off[0] + self.round_off[1] * np.abs(h))
        G = z.full_generators()
        return Zonotope(z.c[0], G[0]) if len(z.c) == 1 else ZonotopeUnion(z.c, G)


def _start(cells: tuple[np.ndarray, np.ndarray], polytope: Polytope | None):
    """Time-0 states of the cells: the zonotopes themselves, or the polytope cut by each box cell (empty cuts dropped)."""
    c, G = cells
    if polytope is None:
        return cells, ZonotopeBatch.zonotopes(c, G)
    n = c.shape[1]
    rad = np.abs(G).sum(axis=2)
    H = np.vstack([polytope.H, np.eye(n), -np.eye(n)])
    vertices = [_enumerate_vertices(H, np.r_[polytope.h, ci + ri, ri - ci]) for ci, ri in zip(c, rad, strict=True)]
    keep = np.array([len(v) > 0 for v in vertices])
    if not keep.any():
        raise ReachFailure("no cell of the polytope's bounding box meets the polytope (vertex enumeration failed)")
    nv = max(len(v) for v in vertices)
    V = np.stack([np.concatenate([v, np.repeat(v[:1], nv - len(v), axis=0)]) for v in vertices if len(v)])
    P = int(keep.sum())
    state = ZonotopeBatch(
        np.zeros((P, n)), np.zeros((P, n, 0)), np.zeros((P, n)), np.broadcast_to(np.eye(n), (P, n, n)).copy(), V
    )
    return (c[keep], G[keep]), state
