"""Fitting an MLP (ReLU, tanh, sigmoid, ... hidden layers) to (state, input) pairs with torch: seeded, normalised,
exported as plain Linear and activation layers; optionally with a tanh output scaled to the input bounds."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from nnltl.errors import ConfigError
from nnltl.problem.activations import activation
from nnltl.problem.network import NNController, torch_activation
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
    activation: str = "relu"  # the hidden layers' registered activation (default parameters)
    output_scaling: bool = False  # u = a tanh(z) + b with [b - a, b + a] the input bounds


def mlp(sizes: list[int], act: str) -> nn.Sequential:
    """Linear layers of these sizes [in, hidden..., out] with that activation after each but the last."""
    layers: list[nn.Module] = []
    for k in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[k], sizes[k + 1]))
        if k < len(sizes) - 2:
            layers.append(torch_activation(activation(act)))
    return nn.Sequential(*layers)


def scaled_tanh(u_lo: np.ndarray, u_hi: np.ndarray) -> list[nn.Module]:
    """u = a tanh(z) + b onto [u_lo, u_hi]: a Tanh and a fixed diagonal Linear layer (no gradient)."""
    if not (np.all(np.isfinite(u_lo)) and np.all(np.isfinite(u_hi))):
        raise ConfigError(f"fit.output_scaling needs finite input bounds, the system has u_lo {u_lo}, u_hi {u_hi}")
    scale = nn.Linear(len(u_lo), len(u_lo)).double()
    with torch.no_grad():
        scale.weight.copy_(torch.diag(torch.as_tensor((u_hi - u_lo) / 2)))
        scale.bias.copy_(torch.as_tensor((u_hi + u_lo) / 2))
    scale.requires_grad_(False)
    return [nn.Tanh(), scale]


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
    data: Dataset,
    settings: FitSettings,
    seed: int,
    name: str,
    progress: bool = True,
    u_bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[NNController, dict[str, float]]:
    """Train a [n, *hidden, m] network (settings.activation after each hidden layer) on MSE of normalised inputs;
    with settings.output_scaling its output is u_bounds' scaled tanh and the loss is on u normalised the same way.
    Returns it and training stats."""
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
    module = mlp([X.shape[1], *settings.hidden, U.shape[1]], settings.activation)
    if settings.output_scaling:
        if u_bounds is None:
            raise ConfigError("fit.output_scaling needs the system's input bounds")
        module = nn.Sequential(*module, *scaled_tanh(*u_bounds)).float()
    shift, spread = u_mean.float(), u_std.float()  # with scaling, the loss on (u - mean) / std, as without

    def forward(x: torch.Tensor) -> torch.Tensor:
        y: torch.Tensor = module(x)
        return (y - shift) / spread if settings.output_scaling else y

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
            loss = nn.functional.mse_loss(forward(Xn[idx]), Un[idx])
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        sched.step()
        loss_value = total / len(Xn)
        bar.set_postfix(loss=f"{loss_value:.2e}")
    if settings.output_scaling and u_bounds is not None:  # the input normalisation folds into the first layer,
        ones, zeros = torch.ones_like(u_mean), torch.zeros_like(u_mean)  # the scaling is rebuilt in float64
        body = _fold_normalisation(nn.Sequential(*list(module)[:-2]).double(), x_mean, x_std, zeros, ones)
        module = nn.Sequential(*body, *scaled_tanh(*u_bounds))
    else:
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
