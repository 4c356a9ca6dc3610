"""Fitting a ReLU MLP to (state, input) pairs with torch: seeded, normalised, exported as plain Linear/ReLU."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from nnltl.errors import ConfigError
from nnltl.problem.network import NNController, relu_mlp
from nnltl.problem.plant import LinearSystem
from nnltl.training.dataset import Dataset


@dataclass(frozen=True)
class FitSettings:
    """Architecture and optimiser settings (Adam with a cosine learning-rate schedule)."""

    hidden: tuple[int, ...]
    epochs: int
    batch_size: int
    lr: float
    weight_decay: float = 0.0
    threads: int = 1


def _fold_normalisation(
    module: nn.Sequential, x_mean: torch.Tensor, x_std: torch.Tensor, u_mean: torch.Tensor, u_std: torch.Tensor
) -> nn.Sequential:
    """Absorb x -> (x - mean)/std into the first layer and u = std * y + mean into the last."""
    linears = [layer for layer in module if isinstance(layer, nn.Linear)]
    first, last = linears[0], linears[-1]
    with torch.no_grad():
        W = first.weight / x_std
        first.bias.sub_(W @ x_mean)
        first.weight.copy_(W)
        last.weight.mul_(u_std[:, None])
        last.bias.mul_(u_std).add_(u_mean)
    return module


def fit(
    data: Dataset, settings: FitSettings, seed: int, name: str, progress: bool = True
) -> tuple[NNController, dict[str, float]]:
    """Train a [n, *hidden, m] ReLU network on MSE of normalised inputs; returns it and training stats."""
    if settings.epochs < 1 or settings.batch_size < 1 or settings.lr <= 0 or not settings.hidden:
        raise ConfigError("fit needs epochs >= 1, batch_size >= 1, lr > 0 and at least one hidden layer")
    torch.manual_seed(seed)
    torch.set_num_threads(settings.threads)
    X = torch.as_tensor(data.X, dtype=torch.float64)
    U = torch.as_tensor(data.U, dtype=torch.float64)
    x_mean, u_mean = X.mean(0), U.mean(0)
    x_std = X.std(0).clamp_min(1e-6) if len(X) > 1 else torch.ones(X.shape[1], dtype=torch.float64)
    u_std = U.std(0).clamp_min(1e-6) if len(U) > 1 else torch.ones(U.shape[1], dtype=torch.float64)
    Xn, Un = ((X - x_mean) / x_std).float(), ((U - u_mean) / u_std).float()
    module = relu_mlp([X.shape[1], *settings.hidden, U.shape[1]])
    opt = torch.optim.Adam(module.parameters(), lr=settings.lr, weight_decay=settings.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=settings.epochs)
    gen = torch.Generator().manual_seed(seed)
    start, loss_value = time.perf_counter(), float("nan")
    bar = tqdm(range(settings.epochs), desc=f"fit {name}", disable=not progress, unit="epoch")
    for _ in bar:
        perm = torch.randperm(len(Xn), generator=gen)
        total = 0.0
        for idx in perm.split(settings.batch_size):
            opt.zero_grad()
            loss = nn.functional.mse_loss(module(Xn[idx]), Un[idx])
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        sched.step()
        loss_value = total / len(Xn)
        bar.set_postfix(loss=f"{loss_value:.2e}")
    module = _fold_normalisation(module.double(), x_mean, x_std, u_mean, u_std)
    return NNController(name, module), {
        "final_normalised_train_loss": loss_value,
        "fit_seconds": time.perf_counter() - start,
    }


def fit_metrics(controller: NNController, data: Dataset, system: LinearSystem) -> dict[str, Any]:
    """Errors of the network against the expert on data, per input, raw and after clipping to U."""
    raw = controller(data.X)
    clipped = system.clip(raw)
    err, err_c = raw - data.U, clipped - data.U
    var = data.U.var(0)
    return {
        "points": len(data),
        "mse": (err**2).mean(0).tolist(),
        "mse_clipped": (err_c**2).mean(0).tolist(),
        "max_abs_err_clipped": np.abs(err_c).max(0).tolist(),
        "r2_clipped": [float(1 - e / v) if v > 0 else None for e, v in zip((err_c**2).mean(0), var, strict=True)],
    }
