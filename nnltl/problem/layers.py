"""A network as typed layers: an affine layer and the activation after it (looked up by name in the registry),
with the network-level bounds every backend shares (interval bounds, the forward pass)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nnltl.problem.activations import Activation, activation


@dataclass(frozen=True, eq=False)
class Dense:
    """x -> f(W x + b): the affine layer (W, b) and its activation f (identity: none)."""

    W: np.ndarray
    b: np.ndarray
    activation: Activation

    @classmethod
    def of(cls, W: np.ndarray, b: np.ndarray, name: str = "identity", **params: float) -> Dense:
        """The layer with the registered activation `name` and its parameters (ConfigError if it is not
        registered or they do not fit)."""
        return cls(W, b, activation(name, **params))

    @property
    def linear(self) -> bool:
        return self.activation.linear

    def with_activation(self, name: str, **params: float) -> Dense:
        return Dense(self.W, self.b, activation(name, **params))


def forward(layers: list[Dense], x: np.ndarray) -> np.ndarray:
    """The network's output for a batch x (k, n): (k, o)."""
    for layer in layers:
        x = layer.activation(x @ layer.W.T + layer.b)
    return x


def interval_network(
    layers: list[Dense], lo: np.ndarray, hi: np.ndarray, widen: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Sound output bounds of the network over the box [lo, hi] (centre/radius form; a batch (P, n) gives (P, o));
    widen: each layer's bounds also widened by a bound on its products' float round-off (2 h eps of the magnitudes
    summed), so they hold in exact arithmetic."""
    for layer in layers:
        W, b = layer.W, layer.b
        mid, rad = (lo + hi) / 2, (hi - lo) / 2
        abs_W = np.abs(W).T
        spread = rad @ abs_W
        if widen:
            spread = spread + 2 * (W.shape[1] + 2) * np.finfo(float).eps * (np.abs(mid) @ abs_W + spread + np.abs(b))
        mid = mid @ W.T + b
        lo, hi = layer.activation.interval(mid - spread, mid + spread)
    return lo, hi
