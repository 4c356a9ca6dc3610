"""The activation registry: per activation, its value, interval bounds and linear relaxation.

Every backend bounds a network's activations through this registry, so another activation is one entry here
(its `interval` and `relaxation`); a backend that needs more of an activation than these (Reach-SDP's quadratic
constraints) says which activations it takes. Registered: relu, identity.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from nnltl.errors import ConfigError

LOWER_SLOPES = ("parallel", "adaptive", "zero", "one")  # relaxation's lower_slope choices


@dataclass(frozen=True)
class Relaxation:
    """lower_slope p + lower_intercept <= f(p) <= upper_slope p + upper_intercept for every p in [lo, hi]
    (elementwise); lower_intercept None stands for 0."""

    upper_slope: npt.NDArray[np.float64]
    upper_intercept: npt.NDArray[np.float64]
    lower_slope: npt.NDArray[np.float64]
    lower_intercept: npt.NDArray[np.float64] | None = None


class Activation(ABC):
    """An elementwise activation f, known by its registry name."""

    name: str = "abstract"
    linear: bool = False  # f(p) = p: no relaxation gap, nothing to bound

    @abstractmethod
    def __call__(self, p: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """f(p), elementwise."""

    @abstractmethod
    def interval(
        self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Bounds of f(p) for p in [lo, hi]."""

    @abstractmethod
    def relaxation(self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64], lower_slope: str) -> Relaxation:
        """Linear bounds of f on [lo, hi]; lower_slope (LOWER_SLOPES): parallel (the upper bound's slope), adaptive
        (CROWN's choice per neuron), zero or one (that slope where the bounds are not exact)."""

    def inexact(self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """Where the relaxation on [lo, hi] is not exact (the neurons worth bounding tighter)."""
        return np.zeros(np.shape(lo), dtype=bool) if self.linear else np.ones(np.shape(lo), dtype=bool)


class ReLU(Activation):
    name = "relu"

    def __call__(self, p: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return np.maximum(p, 0.0)

    def interval(
        self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        return np.maximum(lo, 0.0), np.maximum(hi, 0.0)

    def relaxation(self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64], lower_slope: str) -> Relaxation:
        """Upper: the chord of an unstable neuron (lo < 0 < hi); lower: a line through 0 of slope in [0, 1]."""
        active, unstable = lo >= 0, (lo < 0) & (hi > 0)
        chord = np.where(unstable, hi / np.where(unstable, hi - lo, 1.0), active.astype(float))
        intercept = np.where(unstable, -chord * lo, 0.0)
        if lower_slope == "parallel":
            lower = chord
        elif lower_slope == "adaptive":  # CROWN: the better of the slopes 0 and 1 for this neuron
            lower = np.where(unstable, (hi >= -lo).astype(float), active.astype(float))
        else:  # "zero" or "one": that lower slope for every unstable neuron
            lower = np.where(unstable, float(lower_slope == "one"), active.astype(float))
        return Relaxation(chord, intercept, lower)

    def inexact(self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        return (lo < 0) & (hi > 0)


class Identity(Activation):
    name = "identity"
    linear = True

    def __call__(self, p: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return p

    def interval(
        self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        return lo, hi

    def relaxation(self, lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64], lower_slope: str) -> Relaxation:
        one = np.ones_like(lo)
        return Relaxation(one, np.zeros_like(lo), one)


REGISTRY: dict[str, Activation] = {a.name: a for a in (ReLU(), Identity())}


def activation(name: str) -> Activation:
    """The registered activation of that name; ConfigError naming it otherwise."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ConfigError(
            f"activation {name!r} is not registered (registered: {', '.join(sorted(REGISTRY))})"
        ) from None
