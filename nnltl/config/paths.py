"""The project's root folder and its Hydra config folder, found once for every module and script; the
`${nnltl.cwd:}` resolver that conf/paths/ derives a run's output folder from."""

from __future__ import annotations

import os
from pathlib import Path

from omegaconf import OmegaConf

PROJECT_ROOT: Path = Path(__file__).resolve().parents[2]
CONF_DIR: Path = PROJECT_ROOT / "conf"


def run_cwd() -> str:
    """The folder a run was started from: Hydra's runtime.cwd in a Hydra run (a sweep job launched in another
    process or on another machine keeps its launcher's), else the working directory (a config composed by hand)."""
    from hydra.core.hydra_config import HydraConfig

    return str(HydraConfig.get().runtime.cwd) if HydraConfig.initialized() else os.getcwd()


OmegaConf.register_new_resolver("nnltl.cwd", run_cwd, replace=True)
