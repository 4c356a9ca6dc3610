"""Imitation data: closed-loop rollouts of the MPC expert from random initial states."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from nnltl.errors import ConfigError
from nnltl.problem.plant import LinearSystem


@dataclass(frozen=True)
class Dataset:
    """States X (k, n), expert inputs U (k, m), and the rollout each pair came from."""

    X: npt.NDArray[np.float64]
    U: npt.NDArray[np.float64]
    rollout: npt.NDArray[np.int_]

    def __len__(self) -> int:
        return len(self.X)


def sample_box(rng: np.random.Generator, lo: npt.ArrayLike, hi: npt.ArrayLike, k: int) -> npt.NDArray[np.float64]:
    """k states drawn uniformly from the box [lo, hi]."""
    low, high = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if low.shape != high.shape or low.ndim != 1 or np.any(low > high):
        raise ConfigError(f"dataset sampling box is malformed: lo {low.tolist()} hi {high.tolist()}")
    states: npt.NDArray[np.float64] = low + (high - low) * rng.random((k, low.size))
    return states


def collect(
    system: LinearSystem,
    expert: Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]],
    rng: np.random.Generator,
    lo: npt.ArrayLike,
    hi: npt.ArrayLike,
    n_points: int,
    rollout_steps: int,
    progress: bool = True,
    desc: str = "rollouts",
) -> Dataset:
    """Exactly n_points (state, input) pairs: rollouts of rollout_steps steps, each from a fresh random state."""
    if n_points < 1 or rollout_steps < 1:
        raise ConfigError("dataset.n_points and dataset.rollout_steps must be positive")
    X = np.empty((n_points, system.n_states))
    U = np.empty((n_points, system.n_inputs))
    rollout = np.empty(n_points, dtype=int)
    k, r = 0, 0
    with tqdm(total=n_points, desc=desc, disable=not progress, unit="pt") as bar:
        while k < n_points:
            x = sample_box(rng, lo, hi, 1)[0]
            for t in range(min(rollout_steps, n_points - k)):
                u = expert(x)
                X[k], U[k], rollout[k] = x, u, r
                x = system.step(x[None], u[None], t)[0]
                k += 1
                bar.update(1)
            r += 1
    return Dataset(X, U, rollout)
