"""Early stop of an attempt that can no longer verify its edge: an invariant box that misses the goal.

Every `every` steps the verifier offers the box hull of the reach sets since the last check, B,
widened by `margin` of its width per side (at least `floor` in every coordinate). The backend then
computes its sound one-step image of B (from the absolute time the attempt has reached). If that
image lies inside B and R_t lies inside B, then for a time-invariant closed loop every true state
from step t on stays in B: the true image of B is inside the backend's image, so B is forward
invariant. If no symbol B may read is a goal symbol, no trajectory is in the goal at any step after
t, so no horizon H > t can verify the edge, and the attempt stops at t (outcome goal_not_reached).
Whether a horizon up to t would have worked with tighter sets is the counterexample simulation's
question, asked with cap t.

Only time-invariant systems qualify (for a time-varying one the image of B changes with t), and a
check that the backend cannot compute (ReachFailure, a set type it does not take) proves nothing.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from nnltl.errors import ConfigError
from nnltl.problem.network import NNController
from nnltl.problem.plant import LinearSystem
from nnltl.problem.regions import Labeller, Symbol
from nnltl.reach.backend import ReachBackend, ReachFailure
from nnltl.sets import Box, ConvexSet

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FixedPointSettings:
    """verify.fixed_point: how often to look for an invariant box (0: never) and how much to widen it."""

    every: int = 0
    margin: float = 0.1
    floor: float = 1e-3

    def __post_init__(self) -> None:
        if self.every < 0 or self.margin < 0 or self.floor <= 0:
            raise ConfigError(
                "verify.fixed_point needs every >= 0, margin >= 0 and floor > 0, got "
                f"every={self.every}, margin={self.margin}, floor={self.floor}"
            )


@dataclass(frozen=True)
class InvariantBox:
    """The proof: R_step lies in `box`, the closed loop maps `box` into itself, and `box` reads no goal symbol."""

    step: int
    box: Box

    def to_dict(self) -> dict[str, Any]:
        return {"step": self.step, "lo": self.box.lo.tolist(), "hi": self.box.hi.tolist()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> InvariantBox:
        return cls(int(data["step"]), Box(data["lo"], data["hi"]))


class FixedPointCheck:
    """Watches one attempt's R_1, R_2, ...; `offer(t, R)` returns the proof once it holds, else None."""

    def __init__(
        self,
        settings: FixedPointSettings,
        backend: ReachBackend,
        system: LinearSystem,
        controller: NNController,
        labeller: Labeller,
        goal: frozenset[Symbol],
        t0: int,
    ):
        self.settings, self.backend, self.system, self.controller = settings, backend, system, controller
        self.labeller, self.goal, self.t0 = labeller, goal, t0
        self.active = (
            settings.every > 0 and system.steps_defined is None and Box in backend.input_types
        )  # a backend that names Box among its initial sets
        self.lo: np.ndarray | None = None
        self.hi: np.ndarray | None = None
        self.checks = 0

    def offer(self, t: int, R: ConvexSet) -> InvariantBox | None:
        if not self.active:
            return None
        lo, hi = R.bounds()
        self.lo = lo if self.lo is None else np.minimum(self.lo, lo)
        self.hi = hi if self.hi is None else np.maximum(self.hi, hi)
        if t % self.settings.every:
            return None
        pad = np.maximum(self.settings.margin * (self.hi - self.lo), self.settings.floor)
        box = Box(self.lo - pad, self.hi + pad)
        self.lo = self.hi = None
        if self.labeller.possible_symbols(box) & self.goal:
            return None  # the box may read a goal symbol: invariance would prove nothing
        self.checks += 1
        image = self._image(box, t)
        if image is None:
            return None
        image_lo, image_hi = image.bounds()
        if np.all(image_lo >= box.lo) and np.all(image_hi <= box.hi):
            return InvariantBox(t, box)
        return None

    def _image(self, box: Box, t: int) -> ConvexSet | None:
        """The backend's R_1 from `box` at absolute time t0 + t, or None when it cannot give one."""
        stream = self.backend.reach(self.system, self.controller, box, self.t0 + t)
        try:
            return next(stream)
        except (ReachFailure, StopIteration) as exc:
            log.debug("fixed-point check at step %d: the backend gave no image of the box (%s)", t, exc)
            return None
        finally:
            close = getattr(stream, "close", None)
            if close:
                close()
