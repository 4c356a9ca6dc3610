"""Shared fixtures: small random systems and ReLU controllers."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from nnltl.controllers import NNController, relu_mlp
from nnltl.systems import LinearSystem


def random_controller(rng: np.random.Generator, n: int, m: int, hidden=(8, 8), name: str = "xi1", scale: float = 1.0) -> NNController:
    torch.manual_seed(int(rng.integers(1 << 31)))
    module = relu_mlp([n, *hidden, m])
    with torch.no_grad():
        for p in module.parameters():
            p.mul_(scale)
    return NNController(name, module)


def random_system(rng: np.random.Generator, n: int, m: int) -> LinearSystem:
    A = np.eye(n) + 0.2 * rng.standard_normal((n, n))
    B = 0.5 * rng.standard_normal((n, m))
    c = 0.1 * rng.standard_normal(n)
    u_max = rng.uniform(0.5, 2.0, size=m)
    return LinearSystem.create(A, B, -u_max, u_max, c)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


def affine_controller(K: np.ndarray, c: np.ndarray, name: str = "xi1", noise: float = 0.0,
                      rng: np.random.Generator | None = None, hidden: int = 0) -> NNController:
    """u = K (c - x) as an exact ReLU network (relu(z) - relu(-z)), plus `hidden` random ReLU neurons
    whose outputs are added with weight `noise` (a goal-directed but nonlinear controller)."""
    K, c = np.atleast_2d(np.asarray(K, float)), np.asarray(c, float)
    m, n = K.shape
    extra_in = rng.standard_normal((hidden, n)) if hidden else np.zeros((0, n))
    extra_b = rng.standard_normal(hidden) if hidden else np.zeros(0)
    extra_out = noise * rng.standard_normal((m, hidden)) if hidden else np.zeros((m, 0))
    W1 = np.vstack([-K, K, extra_in])
    b1 = np.concatenate([K @ c, -(K @ c), extra_b])
    W2 = np.hstack([np.eye(m), -np.eye(m), extra_out])
    module = torch.nn.Sequential(torch.nn.Linear(n, len(b1)), torch.nn.ReLU(), torch.nn.Linear(len(b1), m))
    with torch.no_grad():
        module[0].weight.copy_(torch.tensor(W1))
        module[0].bias.copy_(torch.tensor(b1))
        module[2].weight.copy_(torch.tensor(W2))
        module[2].bias.zero_()
    return NNController(name, module)
