"""Interval bound propagation (IBP) through the network, the input clipping and the dynamics."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from nnltl.controllers import NNController
from nnltl.reach import ReachBackend
from nnltl.sets import Box, ConvexSet, Ellipsoid
from nnltl.systems import LinearSystem
from nnltl_plugins.reach.crown import require_finite, require_finite_controller


def interval_network(layers: list[tuple[np.ndarray, np.ndarray, bool]], lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sound output bounds of a ReLU network over the box [lo, hi] (centre/radius form)."""
    for W, b, relu in layers:
        mid, rad = (lo + hi) / 2, (hi - lo) / 2
        mid, rad = W @ mid + b, np.abs(W) @ rad
        lo, hi = mid - rad, mid + rad
        if relu:
            lo, hi = np.maximum(lo, 0.0), np.maximum(hi, 0.0)
    return lo, hi


class IntervalReach(ReachBackend):
    """Step-wise boxes: x_t in [lo, hi] -> u in IBP bounds, clipped -> x_{t+1} by interval matrix products.

    Boxes are re-formed every step, so the wrapping effect makes them grow; each set is then
    padded outward by `round_off_abs + round_off_rel * |bound|` to cover float round-off.
    """

    name = "interval"
    input_types = (Box, Ellipsoid)

    def __init__(self, round_off_abs: float = 1e-9, round_off_rel: float = 1e-9):
        self.round_off_abs = float(round_off_abs)
        self.round_off_rel = float(round_off_rel)

    def settings(self) -> dict:
        return {"round_off_abs": self.round_off_abs, "round_off_rel": self.round_off_rel}

    def reach(self, system: LinearSystem, controller: NNController, initial_set: ConvexSet, t0: int = 0) -> Iterator[Box]:
        self.check_input(initial_set)
        require_finite_controller(controller)
        layers = controller.affine_layers()
        box = initial_set.bounding_box()
        t = t0
        while True:
            u_lo, u_hi = interval_network(layers, box.lo, box.hi)
            u_lo, u_hi = system.clip(u_lo), system.clip(u_hi)
            A, B, c = system.matrices(t)
            mid = A @ box.center + B @ ((u_lo + u_hi) / 2) + c
            rad = np.abs(A) @ box.radius + np.abs(B) @ ((u_hi - u_lo) / 2)
            require_finite(f"interval bounds at step {t - t0 + 1}", mid, rad)
            box = Box(mid - rad, mid + rad).inflate(self.round_off_abs, self.round_off_rel)
            t += 1
            yield box
