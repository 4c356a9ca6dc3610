"""`python -m nnltl.training.train train_controller=NAME`: train one controller by imitating the MPC expert."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig

from nnltl.config.paths import CONF_DIR
from nnltl.errors import hydra_command, import_torch, run_command


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="train")
def main(cfg: DictConfig) -> None:
    """Hydra entry: bad input is one line `error: ...` and exit 2 (run_command here for what training finds,
    nnltl.errors.hydra_command around it for what Hydra rejects while composing)."""
    run_command(lambda: report(train_controller(cfg)))


def train_controller(cfg: DictConfig) -> tuple[Path, ...]:
    """The training run, once PyTorch is known to be there (one line saying how to install it if not)."""
    import_torch("the training command")
    from nnltl.training.run import train  # imports torch

    return train(cfg)


def report(paths: tuple[Path, ...]) -> None:
    """The fit summary of the training record (the last path), then every file written."""
    print(fit_summary(json.loads(paths[-1].read_text())))
    for path in paths:
        print(f"wrote {path}")


def fit_summary(record: dict[str, Any]) -> str:
    """The fit metrics of a training record, per network output: held-out MSE and R^2 after clipping to U."""
    val, train_ = record["metrics"]["val"], record["metrics"]["train"]
    r2 = ", ".join("-" if v is None else f"{v:.3f}" for v in val["r2_clipped"])
    mse = ", ".join(f"{v:.2e}" for v in val["mse_clipped"])
    return (
        f"{record['controller']} (goal {record['goal_region']}): {record['dataset']['points']} training points, "
        f"{record['seconds']:.0f} s; per output, held-out ({val['points']} points) R^2 {r2}, MSE {mse} "
        f"(training MSE {', '.join(f'{v:.2e}' for v in train_['mse_clipped'])})"
    )


if __name__ == "__main__":
    hydra_command(main)
