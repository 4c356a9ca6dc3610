"""One training run from a config: expert -> datasets -> fit -> ONNX + JSON record."""

from __future__ import annotations

import hashlib
import json
import platform
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from nnltl.controllers import NNController
from nnltl.errors import ConfigError
from nnltl.systems import LinearSystem, quadrotor
from nnltl.training.dataset import collect
from nnltl.training.fit import FitSettings, fit, fit_metrics
from nnltl.training.geometry import load_regions, rest_state_at
from nnltl.stages import resolve_path
from nnltl.training.mpc import MPCExpert, MPCSettings


def build_expert(cfg: DictConfig) -> tuple[LinearSystem, MPCExpert]:
    """The quadrotor and the MPC expert that drives it to rest at the centre of cfg.controller.region."""
    system = quadrotor(dt=cfg.system.dt, g=cfg.system.g)
    regions, _ = load_regions(cfg.regions_file)
    if cfg.controller.region not in regions:
        raise ConfigError(f"controller.region {cfg.controller.region!r} is not in {cfg.regions_file} (has {sorted(regions)})")
    m = cfg.mpc
    settings = MPCSettings(int(m.horizon), tuple(m.q), tuple(m.r), float(m.v_max), eps_abs=float(m.eps_abs), eps_rel=float(m.eps_rel))
    return system, MPCExpert(system, rest_state_at(regions[cfg.controller.region], system.n_states), settings)


def output_paths(cfg: DictConfig) -> tuple[Path, Path, Path]:
    """<out_dir>/<name>.onnx, .pt and .json; an error before any work when one exists and overwrite is false
    (the default out_dir holds the shipped controllers)."""
    out = resolve_path(cfg.out_dir)
    paths = tuple(out / f"{cfg.controller.name}{ext}" for ext in (".onnx", ".pt", ".json"))
    existing = [str(p) for p in paths if p.exists()]
    if existing and not bool(cfg.get("overwrite", False)):
        raise ConfigError(f"{', '.join(existing)} already exist(s) (shipped controllers live in the default out_dir): "
                          "write elsewhere with out_dir=DIR, or replace them with overwrite=true")
    return paths  # type: ignore[return-value]


def train(cfg: DictConfig) -> tuple[Path, Path, Path]:
    """Train the controller cfg.controller.name; write <out_dir>/<name>.onnx, <name>.pt (torch) and <name>.json."""
    start = time.perf_counter()
    onnx_path, torch_path, record_path = output_paths(cfg)
    system, expert = build_expert(cfg)
    d = cfg.dataset
    train_rng, val_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(int(cfg.seed)).spawn(2))
    common = dict(lo=list(d.sample_lo), hi=list(d.sample_hi), rollout_steps=int(d.rollout_steps), progress=bool(cfg.progress))
    data = collect(system, expert, train_rng, n_points=int(d.n_points), desc="train rollouts", **common)
    val = collect(system, expert, val_rng, n_points=int(d.n_val_points), desc="val rollouts", **common)
    f = cfg.fit
    settings = FitSettings(tuple(f.hidden), int(f.epochs), int(f.batch_size), float(f.lr), float(f.weight_decay), int(f.threads))
    controller, stats = fit(data, settings, int(cfg.seed), cfg.controller.name, progress=bool(cfg.progress))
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
