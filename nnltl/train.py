"""`python -m nnltl.train train_controller=NAME`: train one controller by imitating the MPC expert."""

from __future__ import annotations

import json
import sys

import hydra
from omegaconf import DictConfig

from nnltl.errors import NNLTLError, import_torch
from nnltl.paths import CONF_DIR


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="train")
def main(cfg: DictConfig) -> None:
    """Hydra entry: user errors are reported as one line and a non-zero exit."""
    try:
        import_torch("the training command")
        from nnltl.training.run import train  # imports torch

        paths = train(cfg)
    except NNLTLError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    print(fit_summary(json.loads(paths[-1].read_text())))
    for path in paths:
        print(f"wrote {path}")


def fit_summary(record: dict) -> str:
    """The fit metrics of a training record, per network output: held-out MSE and R^2 after clipping to U."""
    val, train_ = record["metrics"]["val"], record["metrics"]["train"]
    r2 = ", ".join("-" if v is None else f"{v:.3f}" for v in val["r2_clipped"])
    mse = ", ".join(f"{v:.2e}" for v in val["mse_clipped"])
    return (f"{record['controller']} (goal {record['goal_region']}): {record['dataset']['points']} training points, "
            f"{record['seconds']:.0f} s; per output, held-out ({val['points']} points) R^2 {r2}, MSE {mse} "
            f"(training MSE {', '.join(f'{v:.2e}' for v in train_['mse_clipped'])})")


if __name__ == "__main__":
    main()
