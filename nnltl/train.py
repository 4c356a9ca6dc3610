"""`python -m nnltl.train train_controller=NAME`: train one controller by imitating the MPC expert."""

from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig

from nnltl.errors import NNLTLError
from nnltl.paths import CONF_DIR
from nnltl.training.run import train


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="train")
def main(cfg: DictConfig) -> None:
    """Hydra entry: user errors are reported as one line and a non-zero exit."""
    try:
        onnx_path, record_path = train(cfg)
    except NNLTLError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    print(f"wrote {onnx_path}\nwrote {record_path}")


if __name__ == "__main__":
    main()
