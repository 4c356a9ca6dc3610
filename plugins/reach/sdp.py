"""Reach-SDP (Hu, Fazlyab, Morari, Pappas, CDC 2020): one semidefinite program per output facet and step.

Each step maps the input set X_t (box, polytope or ellipsoid, described by a quadratic
constraint) through the ReLU QCs of the controller (tightened by interval or CROWN/LP
pre-activation bounds), the input clipping (two more ReLUs per input) and the dynamics, and
bounds the successors by a polytope with fixed facet normals (one SDP per facet; `box`: the
+-axes), by a parallelotope whose facet normals follow the linearised closed loop (chosen per
step, optionally with the box facets too) or by an ellipsoid (one log-det SDP). The result is
the next step's input set. The pre-activation bounds can also be taken over the lp backend's
zonotope of the same step (carried alongside; it contains every reachable state).
Every solve must end OPTIMAL; its certificate is re-checked in float64 and the bound padded by
what the check finds, then by the round-off cover. See sdp_problem.py for the LMIs.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from nnltl.errors import ConfigError, SpecError
from nnltl.problem.network import NNController
from nnltl.problem.plant import LinearSystem
from nnltl.reach.backend import ReachBackend, ReachFailure, numerical_failures
from nnltl.reach.partitioner import Partitioned
from nnltl.reach.plant_step import PlantStep
from nnltl.sets import Box, ConvexSet, Ellipsoid, Zonotope
from nnltl.sets.polytope import Polytope, template_directions
from nnltl_plugins.reach.crown import controller_bounds, require_finite_controller
from nnltl_plugins.reach.interval import interval_step
from nnltl_plugins.reach.sdp_network import LiftedNetwork, chord, parallelotope_zonotope, scaling_matrix
from nnltl_plugins.reach.sdp_problem import InputData, StepSDP
from nnltl_plugins.reach.sdp_workers import FacetWorkers, solver_workers
from nnltl_plugins.reach.settings import SDPSettings
from nnltl_plugins.reach.symbolic import ZonotopeBatch, reduce_order
from nnltl_plugins.reach.symbolic import step as zonotope_step


class SDPReach(Partitioned, ReachBackend):
    """Step-wise Reach-SDP with box, polytope, parallelotope or ellipsoid outputs; with partitioning
    (nnltl.reach.partitioner), one such sequence per piece of X0 (their SDPs solved by the same worker processes)
    and the set is their union's outer polytope (a box for box outputs)."""

    name = "sdp"
    input_types = (Box, Ellipsoid, Polytope)
    requires = ("cvxpy", "clarabel", "scs", "cvxopt")  # the modelling layer and the solvers reach.solver chooses from

    Settings = SDPSettings

    def __init__(self, **values: Any):
        super().__init__(**values)
        self.solver_options = self.config.chosen_options()
        self.solver_retries = self.config.chosen_retries()
        if isinstance(self.config.directions, str):
            self.directions: str | np.ndarray = self.config.directions
        else:
            self.directions = np.asarray(self.config.directions, dtype=float)
            if self.directions.ndim != 2 or not np.all(np.isfinite(self.directions)):
                raise ConfigError(
                    "reach.directions must be box, octagon or a list of facet normals (rows of one length)"
                )
        self.workers = solver_workers(self.config.workers)
        self._networks: dict[tuple, LiftedNetwork] = {}
        self._problems: dict[tuple, StepSDP] = {}

    def activation_limit(self) -> tuple[tuple[str, ...], str] | None:
        return ("relu",), "its quadratic constraints model ReLU layers only"

    # ---- the step loop ----------------------------------------------------------------------
    def reach(
        self, system: LinearSystem, controller: NNController, initial_set: ConvexSet, t0: int = 0
    ) -> Iterator[ConvexSet]:
        """The sets of _reach (or the union of each piece's with partitioning); a numerical exception in a step is a
        ReachFailure with its reason (numerical_failures)."""
        self.check_controller(controller)
        if not self.partitioner.active:
            return numerical_failures(self._reach(system, controller, initial_set, t0))
        return numerical_failures(self._pieces(system, controller, initial_set, t0))

    def _pieces(
        self, system: LinearSystem, controller: NNController, initial_set: ConvexSet, t0: int
    ) -> Iterator[ConvexSet]:
        """The union of _reach's sets from each piece of X0, every piece's SDPs solved by one set of workers."""
        self.check_input(initial_set)
        workers = FacetWorkers(self.workers)
        try:
            yield from self.partitioner.reach(
                lambda piece: self._reach(system, controller, piece, t0, workers),
                self.input_types,
                system,
                controller,
                initial_set,
                t0,
                (self.config.round_off_abs, self.config.round_off_rel),
            )
        finally:
            workers.close()

    def _reach(
        self,
        system: LinearSystem,
        controller: NNController,
        initial_set: ConvexSet,
        t0: int,
        shared: FacetWorkers | None = None,
    ) -> Iterator[ConvexSet]:
        """The sets from X0; the facet SDPs solved by `shared` workers, or by this pass's own."""
        self.check_input(initial_set)
        require_finite_controller(controller)
        key = (controller.fingerprint(), system.u_lo.tobytes(), system.u_hi.tobytes())
        if key not in self._networks:
            self._networks[key] = LiftedNetwork.build(controller, system.u_lo, system.u_hi)
        net = self._networks[key]
        directions = (
            None if self.config.output == "parallelotope" else self._directions(net.n)
        )  # parallelotope: chosen per step
        current, t = initial_set, t0
        if self.config.zonotope_bounds and self.config.max_generators < net.n:
            raise ConfigError(
                f"reach.max_generators must be at least the state dimension {net.n}, not {self.config.max_generators}"
            )
        companion = self._companion(initial_set) if self.config.zonotope_bounds else None
        workers = shared or FacetWorkers(self.workers)  # forked once for this pass, on the first step with SDPs
        try:
            while True:
                facets, data = self._input(current)
                plant = PlantStep.at(system, t)
                A, B = plant.A, plant.B
                zonotopes = [] if companion is None else [(companion.c[0], companion.full_generators()[0])]
                if self.config.output == "parallelotope":
                    G, zonotope = self._shape(current, data)
                    directions = self._oriented_directions(controller, system, A, B, (data.lo + data.hi) / 2, G)
                    zonotopes += [] if zonotope is None else [zonotope]
                p_lo, p_hi = net.neuron_bounds(data.lo, data.hi, self.config.bounds, zonotopes)
                if (
                    companion is not None
                ):  # the lp backend's zonotope of the next step (it contains every successor of R_t)
                    companion = reduce_order(
                        zonotope_step(
                            companion,
                            controller.layers(),
                            system,
                            t,
                            "parallel",
                            (self.config.round_off_abs, self.config.round_off_rel),
                            known=current.bounding_box(),
                        ),
                        self.config.max_generators,
                    )
                reduced = net.reduce(p_lo, p_hi)
                T = plant.lifted(reduced.control, net.n)  # x+ = T z
                T_sdp = T
                if (
                    self.config.scaling == "bounds"
                ):  # the SDP in z = S z' (O(1) entries); the problem is rebuilt per step
                    y_hi = reduced.coordinate_bounds(p_lo, p_hi)
                    S = scaling_matrix(data.lo, data.hi, y_hi)
                    facets, data = data.scaled(facets, S, y_hi)
                    reduced, T_sdp = reduced.transform(S), T @ S
                    problem = StepSDP(
                        reduced,
                        facets,
                        self.config.output,
                        self.config.coupling,
                        self.config.solver,
                        self.solver_options,
                        self.solver_retries,
                        self.config.input_pairs,
                    )
                else:
                    problem = self._problem(key, reduced, facets, p_lo >= 0)
                problem.set_step(data, p_lo, p_hi, *chord(p_lo, p_hi))
                if self.config.output == "ellipsoid":
                    current = self._ellipsoid(*problem.ellipsoid(T_sdp))
                else:
                    solve = np.ones(len(directions), dtype=bool)
                    if self.config.output == "parallelotope" and self.config.with_box == "zonotope":
                        solve[2 * net.n :] = False  # the box facets: from the zonotope below
                    offsets = self._facet_bounds(workers, problem, current, T, T_sdp, directions, solve)
                    if companion is not None:  # the zonotope's support: it also holds for every successor of R_t
                        G = companion.full_generators()[0]
                        offsets = np.minimum(offsets, directions @ companion.c[0] + np.abs(directions @ G).sum(axis=1))
                        h_lo, h_hi = (b[0] for b in companion.hull_bounds())  # and its hull box's
                        offsets = np.minimum(
                            offsets, directions @ ((h_lo + h_hi) / 2) + np.abs(directions) @ ((h_hi - h_lo) / 2)
                        )
                    offsets = np.minimum(offsets, self._input_box_support(controller, system, t, current, directions))
                    current = self._facet_set(directions, offsets)
                t += 1
                yield current
        finally:
            if shared is None:
                workers.close()

    def _facet_bounds(
        self,
        workers: FacetWorkers,
        problem: StepSDP,
        current: ConvexSet,
        T: np.ndarray,
        T_sdp: np.ndarray,
        directions: np.ndarray,
        solve: np.ndarray,
    ) -> np.ndarray:
        """max d.x+ over the successors for each facet normal d: by the SDP (x+ = T_sdp z' in the SDP's coordinates;
        inf where `solve` is false), or exactly by the input set's support function when d.x+ = d.T z does not
        depend on the controller (e.g. positions one step ahead; such an SDP is degenerate). The SDPs are solved
        by `workers` processes."""
        n = current.dim
        L = directions @ T  # rows: d.T as a form of z
        free = np.any(L[:, n:-1] != 0.0, axis=1)
        offsets = np.full(len(directions), np.inf)
        exact = ~free
        if np.any(exact):
            offsets[exact] = current.support(L[exact, :n]) + L[exact, -1]
        sdp = np.flatnonzero(free & solve)
        offsets[sdp] = workers.bounds(problem, T_sdp, directions[sdp])
        return offsets

    def _input_box_support(
        self, controller: NNController, system: LinearSystem, t: int, current: ConvexSet, directions: np.ndarray
    ) -> np.ndarray:
        """Support, in each direction d, of what the input box allows the successors of the current set R: the
        smaller of interval arithmetic's box and of A R (+) B I (+) c, I the clipped controller's interval over R's
        box (within U, so this lies in the controller-free bound A R (+) B U (+) c); each holds every successor."""
        lo, hi = current.bounds()
        x_lo, x_hi, u_lo, u_hi = interval_step(controller.layers(), system, t, lo, hi, widen=True)
        x_lo, x_hi = Box(x_lo, x_hi).inflate(self.config.round_off_abs, self.config.round_off_rel).bounds()
        box = directions @ ((x_lo + x_hi) / 2) + np.abs(directions) @ ((x_hi - x_lo) / 2)
        free = PlantStep.at(system, t).support(current, directions, u_lo, u_hi)
        return np.minimum(box, free + self.config.round_off_abs + self.config.round_off_rel * np.abs(free))

    @staticmethod
    def _companion(initial_set: ConvexSet) -> ZonotopeBatch:
        """The initial set as the lp backend's one-piece zonotope state (a polytope: its bounding box)."""
        z = (
            Zonotope.from_box(*initial_set.bounds())
            if isinstance(initial_set, Polytope)
            else Zonotope.from_set(initial_set)
        )
        return ZonotopeBatch.zonotopes(z.center[None], z.generators[None])

    @staticmethod
    def _shape(current: ConvexSet, data: InputData) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
        """(G, zonotope) of the current set: G's columns span its template (W^-1 of a parallelotope {lo <= W x <= hi},
        else the box's half-widths) and `zonotope` (c, G) contains it (None: only its box is used)."""
        n = current.dim
        H = current.H if isinstance(current, Polytope) else np.zeros((0, n))
        if len(H) >= 2 * n and np.array_equal(H[n : 2 * n], -H[:n]):  # its first 2n facets: a parallelotope around it
            zonotope = parallelotope_zonotope(H[:n], -current.h[n : 2 * n], current.h[:n])
            if zonotope is not None:
                return zonotope[1][:, :n], zonotope
        r = (data.hi - data.lo) / 2
        return np.diag(np.where(r > 0, r, 1.0)), None

    def _oriented_directions(
        self,
        controller: NNController,
        system: LinearSystem,
        A: np.ndarray,
        B: np.ndarray,
        center: np.ndarray,
        G: np.ndarray,
    ) -> np.ndarray:
        """Facet normals +-W of the next parallelotope: W = (A G + B K)^-1 (rows normalised), K the mean CROWN slope of
        the clipped controller over {center + G xi}, i.e. the current template mapped by the linearised closed loop
        (Reach-SDP's polytope output with its facet directions chosen per step). Falls back to the box (+-e_i)
        when that matrix's condition number (columns normalised) exceeds max_condition. Any W is sound."""
        n = G.shape[0]
        empty = (np.zeros((1, n, 0)), np.zeros((1, 1, 0)))
        bnd = controller_bounds(
            controller.layers(), system.u_lo, system.u_hi, (center[None], G[None], *empty), "parallel"
        )
        G_next = A @ G + B @ ((bnd.lower_A[0] + bnd.upper_A[0]) / 2)
        norms = np.linalg.norm(G_next, axis=0)
        box = np.vstack([np.eye(n), -np.eye(n)])
        if (
            not (np.all(np.isfinite(G_next)) and np.all(norms > 0))
            or np.linalg.cond(G_next / norms) > self.config.max_condition
        ):
            return box  # once: repeated facets would only make the next input QC degenerate
        W = np.linalg.inv(G_next / norms)
        W /= np.linalg.norm(W, axis=1, keepdims=True)
        return np.vstack([W, -W] if self.config.with_box == "none" else [W, -W, box])

    def _directions(self, n: int) -> np.ndarray:
        if self.config.output == "box":
            return np.vstack([np.eye(n), -np.eye(n)])
        d = template_directions(n, self.directions) if isinstance(self.directions, str) else self.directions
        if d.shape[1] != n:
            raise ConfigError(f"reach.directions have {d.shape[1]} entries, the system has {n} states")
        return d

    def _problem(self, key: tuple, net: LiftedNetwork, facets: np.ndarray | None, active: np.ndarray) -> StepSDP:
        """The compiled problem for this network, activation pattern and input kind (built on first use)."""
        pattern = (net.free.tobytes(), net.flipped.tobytes(), active.tobytes())
        pkey = key + pattern + (None if facets is None else (facets.shape, facets.tobytes()),)
        if pkey not in self._problems:
            self._problems[pkey] = StepSDP(
                net,
                facets,
                self.config.output,
                self.config.coupling,
                self.config.solver,
                self.solver_options,
                self.solver_retries,
                self.config.input_pairs,
            )
        return self._problems[pkey]

    # ---- sets in and out --------------------------------------------------------------------
    @staticmethod
    def _input(s: ConvexSet) -> tuple[np.ndarray | None, InputData]:
        """The input QC's data: facets and offsets of a box or polytope, or |A x + b| <= 1 of an ellipsoid."""
        if isinstance(s, Box):
            n = s.dim
            return np.vstack([np.eye(n), -np.eye(n)]), InputData(s.lo, s.hi, offsets=np.concatenate([s.hi, -s.lo]))
        if isinstance(s, Polytope):
            return s.H, InputData(*s.bounds(), offsets=s.h)
        lo, hi = s.bounds()
        eigval, eigvec = np.linalg.eigh(s.shape)
        floor = max(
            1e-9 * float(eigval.max()), 1e-300
        )  # a flat ellipsoid is replaced by a slightly fat one (a superset)
        A = eigvec @ np.diag(1.0 / np.sqrt(np.maximum(eigval, floor))) @ eigvec.T
        return None, InputData(lo, hi, ell_A=A, ell_b=-A @ s.center)

    def _facet_set(self, directions: np.ndarray, offsets: np.ndarray) -> ConvexSet:
        offsets = offsets + self.config.round_off_abs + self.config.round_off_rel * np.abs(offsets)
        if not np.all(np.isfinite(offsets)):
            raise ReachFailure("SDP facet bounds are not finite")
        n = directions.shape[1]
        try:
            return Box(-offsets[n:], offsets[:n]) if self.config.output == "box" else Polytope(directions, offsets)
        except SpecError as exc:
            raise ReachFailure(f"SDP facet bounds do not describe a bounded non-empty set: {exc}") from None

    def _ellipsoid(self, A: np.ndarray, b: np.ndarray, rho: float) -> Ellipsoid:
        """{x : |A x + b| <= rho} as an Ellipsoid, grown to cover the round-off of inverting A."""
        cond = float(np.linalg.cond(A))
        if not np.isfinite(cond) or cond > 1e12:
            raise ReachFailure(f"SDP ellipsoid is degenerate (condition number {cond:.3g})")
        A_inv = np.linalg.inv(A)
        center = -A_inv @ b
        shape = rho * rho * (A_inv @ A_inv.T)
        eigval = np.linalg.eigvalsh(shape)
        pad = self.config.round_off_abs + self.config.round_off_rel * (np.abs(center).max() + np.sqrt(eigval.max()))
        grow = 1.0 + pad / np.sqrt(eigval.min()) + 10.0 * cond * np.finfo(float).eps
        return Ellipsoid(center, grow * grow * shape)
