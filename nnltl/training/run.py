"""One training run from a config: expert -> datasets -> fit -> ONNX + JSON record."""

from __future__ import annotations

import hashlib
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from nnltl.checks import fits_in_memory, flag, integer, integers, number, numbers
from nnltl.config.stages import resolve_path
from nnltl.errors import ConfigError
from nnltl.problem.activations import activation
from nnltl.problem.network import NNController
from nnltl.problem.plant import LinearSystem, quadrotor
from nnltl.training.dataset import collect
from nnltl.training.fit import FitSettings, fit, fit_metrics
from nnltl.training.geometry import load_regions, rest_state_at
from nnltl.training.mpc import MPCExpert, MPCSettings


def build_expert(cfg: DictConfig) -> tuple[LinearSystem, MPCExpert]:
    """The quadrotor and the MPC expert that drives it to rest at the centre of cfg.controller.region."""
    system = quadrotor(dt=cfg.system.dt, g=cfg.system.g)
    regions, _ = load_regions(cfg.regions_file)
    if cfg.controller.region not in regions:
        raise ConfigError(
            f"controller.region {cfg.controller.region!r} is not in {cfg.regions_file} (has {sorted(regions)})"
        )
    m = cfg.mpc
    settings = MPCSettings(
        integer("mpc.horizon", m.horizon, least=1),
        tuple(numbers("mpc.q", m.q)),
        tuple(numbers("mpc.r", m.r)),
        number("mpc.v_max", m.v_max, positive=True),
        eps_abs=number("mpc.eps_abs", m.eps_abs, positive=True),
        eps_rel=number("mpc.eps_rel", m.eps_rel, positive=True),
    )
    return system, MPCExpert(system, rest_state_at(regions[cfg.controller.region], system.n_states), settings)


def output_paths(cfg: DictConfig) -> tuple[Path, Path, Path]:
    """<out_dir>/<name>.onnx, .pt and .json; an error before any work when one exists and overwrite is false
    (the default out_dir holds the shipped controllers)."""
    out = resolve_path(cfg.out_dir)
    paths = tuple(out / f"{cfg.controller.name}{ext}" for ext in (".onnx", ".pt", ".json"))
    existing = [str(p) for p in paths if p.exists()]
    if existing and not flag("overwrite", cfg.get("overwrite", False)):
        raise ConfigError(
            f"{', '.join(existing)} already exist(s) (shipped controllers live in the default out_dir): "
            "write elsewhere with out_dir=DIR, or replace them with overwrite=true"
        )
    return paths  # type: ignore[return-value]


def train(cfg: DictConfig) -> tuple[Path, Path, Path]:
    """Train the controller cfg.controller.name; write <out_dir>/<name>.onnx, <name>.pt (torch) and <name>.json."""
    start = time.perf_counter()
    onnx_path, torch_path, record_path = output_paths(cfg)
    system, expert = build_expert(cfg)
    d, f = cfg.dataset, cfg.fit
    seed, progress = integer("seed", cfg.seed), flag("progress", cfg.progress)
    settings = FitSettings(
        tuple(integers("fit.hidden", f.hidden)),
        integer("fit.epochs", f.epochs, least=1),
        integer("fit.batch_size", f.batch_size, least=1),
        number("fit.lr", f.lr, positive=True),
        number("fit.weight_decay", f.weight_decay, least=0.0),
        integer("fit.threads", f.threads, least=1),
        activation(str(f.get("activation", "relu"))).name,
        flag("fit.output_scaling", f.get("output_scaling", False)),
    )
    points = {key: integer(f"dataset.{key}", d[key], least=1) for key in ("n_points", "n_val_points")}
    for key, count in points.items():  # each point is a state and an input in float64
        fits_in_memory(f"dataset.{key}", count, 8 * (system.n_states + system.n_inputs + 1), "point")
    train_rng, val_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    common: dict[str, Any] = dict(
        lo=numbers("dataset.sample_lo", d.sample_lo),
        hi=numbers("dataset.sample_hi", d.sample_hi),
        rollout_steps=integer("dataset.rollout_steps", d.rollout_steps, least=1),
        progress=progress,
    )
    data = collect(system, expert, train_rng, n_points=points["n_points"], desc="train rollouts", **common)
    val = collect(system, expert, val_rng, n_points=points["n_val_points"], desc="val rollouts", **common)
    controller, stats = fit(data, settings, seed, cfg.controller.name, progress, (system.u_lo, system.u_hi))
    onnx_path.parent.mkdir(parents=True, exist_ok=True)
    controller.save_onnx(onnx_path)
    controller.save_torch(torch_path)
    reloaded = NNController.load(cfg.controller.name, onnx_path)
    record = {
        "controller": cfg.controller.name,
        "goal_region": cfg.controller.region,
        "mpc_target": expert.x_ref.tolist(),
        "config": OmegaConf.to_container(cfg, resolve=True),
        "dataset": {"points": len(data), "rollouts": int(data.rollout.max()) + 1, "val_points": len(val)},
        "fit": stats,
        "metrics": {"train": fit_metrics(reloaded, data, system), "val": fit_metrics(reloaded, val, system)},
        "onnx_sha256": hashlib.sha256(onnx_path.read_bytes()).hexdigest(),
        "seconds": time.perf_counter() - start,
        "versions": {"python": platform.python_version(), "torch": torch.__version__, "numpy": np.__version__},
    }
    record_path.write_text(json.dumps(record, indent=2) + "\n")
    return onnx_path, torch_path, record_path
