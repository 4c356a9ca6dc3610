"""Imitation data: closed-loop rollouts of the MPC expert from random initial states."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from nnltl.errors import ConfigError
from nnltl.problem.plant import LinearSystem


@dataclass(frozen=True)
class Dataset:
    """States X (k, n), expert inputs U (k, m), and the rollout each pair came from."""

    X: np.ndarray
    U: np.ndarray
    rollout: np.ndarray

    def __len__(self) -> int:
        return len(self.X)


def sample_box(rng: np.random.Generator, lo, hi, k: int) -> np.ndarray:
    """k states drawn uniformly from the box [lo, hi]."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if lo.shape != hi.shape or lo.ndim != 1 or np.any(lo > hi):
        raise ConfigError(f"dataset sampling box is malformed: lo {lo.tolist()} hi {hi.tolist()}")
    return lo + (hi - lo) * rng.random((k, lo.size))


def collect(
    system: LinearSystem,
    expert: Callable[[np.ndarray], np.ndarray],
    rng: np.random.Generator,
    lo,
    hi,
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
