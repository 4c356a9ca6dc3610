"""Interval bound propagation (IBP) through the network, the input clipping and the dynamics."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from nnltl.problem.layers import Dense, interval_network
from nnltl.problem.network import NNController
from nnltl.problem.plant import LinearSystem
from nnltl.reach.backend import ReachBackend
from nnltl.reach.partitioner import Partitioned
from nnltl.reach.plant_step import PlantStep
from nnltl.sets import Box, ConvexSet, Ellipsoid, Zonotope, ZonotopeUnion
from nnltl_plugins.reach.crown import require_finite, require_finite_controller
from nnltl_plugins.reach.settings import IntervalSettings


def interval_step(
    layers: list[Dense], system: LinearSystem, t: int, lo: np.ndarray, hi: np.ndarray, widen: bool = False
):
    """One step of interval arithmetic from the boxes [lo, hi] ((n,) or a batch (P, n)): (x_lo, x_hi, u_lo, u_hi),
    the next state's box (not padded for round-off) and the clipped controller output's (widen: see interval_network)."""
    u_lo, u_hi = interval_network(layers, lo, hi, widen)
    u_lo, u_hi = system.clip(u_lo), system.clip(u_hi)
    mid, rad = PlantStep.at(system, t).box((lo + hi) / 2, (hi - lo) / 2, (u_lo + u_hi) / 2, (u_hi - u_lo) / 2)
    require_finite(f"interval bounds at time {t + 1}", mid, rad)
    return mid - rad, mid + rad, u_lo, u_hi


class IntervalReach(Partitioned, ReachBackend):
    """Step-wise boxes: x_t in [lo, hi] -> u in IBP bounds, clipped -> x_{t+1} by interval matrix products.

    Boxes are re-formed every step, so the wrapping effect makes them grow; each set is then
    padded outward by `round_off_abs + round_off_rel * |bound|` to cover float round-off. With partitioning
    (nnltl.reach.partitioner), each piece of X0 gets its own boxes and the set is their union. A zonotope or a
    union of zonotopes (an earlier edge's set) is taken by its bounding box, or piece by piece when partitioning.
    """

    name = "interval"
    input_types = (Box, Ellipsoid, Zonotope, ZonotopeUnion)

    Settings = IntervalSettings

    def reach(
        self, system: LinearSystem, controller: NNController, initial_set: ConvexSet, t0: int = 0
    ) -> Iterator[ConvexSet]:
        self.check_input(initial_set)
        require_finite_controller(controller)
        if self.partitioner.active:
            yield from self.partitioner.reach(
                lambda piece: self._boxes(system, controller, piece, t0),
                self.input_types,
                system,
                controller,
                initial_set,
                t0,
                (self.config.round_off_abs, self.config.round_off_rel),
            )
        else:
            yield from self._boxes(system, controller, initial_set, t0)

    def _boxes(self, system: LinearSystem, controller: NNController, initial_set: ConvexSet, t0: int) -> Iterator[Box]:
        """The unpartitioned boxes from X0's bounding box."""
        layers = controller.layers()
        box = initial_set.bounding_box()
        t = t0
        while True:
            lo, hi, _, _ = interval_step(layers, system, t, box.lo, box.hi)
            box = Box(lo, hi).inflate(self.config.round_off_abs, self.config.round_off_rel)
            t += 1
            yield box
