"""A complete reach backend in a dozen lines: it assumes nothing about the network but its input box.

Whatever the controller outputs, the system applies u in U = [u_lo, u_hi] (outputs are clipped), so
R_{t+1} = A_t R_t + B_t U + c_t, bounded box by box, contains every true state: sound for any
controller, and loose. Use it with `reach=input_box` and the config of docs/extending.md once this file's
folder is on PYTHONPATH and `nnltl.config.settings.register_schemas()` finds it (its entry point), or with
`reach._target_=input_box_reach.InputBoxReach` without a schema.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from nnltl.config.settings import StageSettings, register, setting
from nnltl.errors import ConfigError
from nnltl.reach.backend import ReachBackend, ReachFailure
from nnltl.sets import Box, ConvexSet, Ellipsoid, Zonotope


@dataclass(frozen=True)
class InputBoxSettings(StageSettings):
    group: ClassVar[str] = "reach"
    round_off: float = setting(1e-9, help="outward padding per step, covering float round-off")

    def check(self) -> None:
        if not self.round_off >= 0:
            raise ConfigError(f"reach.round_off must be a number >= 0, got {self.round_off}")


register("input_box", InputBoxSettings, "input_box_reach.InputBoxReach")


class InputBoxReach(ReachBackend):
    name = "input_box"
    input_types = (Box, Ellipsoid, Zonotope)
    Settings = InputBoxSettings

    def reach(self, system, controller, initial_set: ConvexSet, t0: int = 0) -> Iterator[Box]:
        self.check_input(initial_set)
        box, t = initial_set.bounding_box(), t0
        u_mid, u_rad = (system.u_lo + system.u_hi) / 2, (system.u_hi - system.u_lo) / 2
        while True:
            A, B, c = system.matrices(t)
            mid = A @ box.center + B @ u_mid + c
            rad = np.abs(A) @ box.radius + np.abs(B) @ u_rad
            if not (np.all(np.isfinite(mid)) and np.all(np.isfinite(rad))):
                raise ReachFailure(f"bounds overflowed at step {t - t0 + 1}")
            box = Box(mid - rad, mid + rad).inflate(self.config.round_off, self.config.round_off)
            t += 1
            yield box
