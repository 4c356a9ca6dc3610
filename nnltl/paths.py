"""The project's root folder and its Hydra config folder, found once for every module and script."""

from __future__ import annotations

from pathlib import Path

PROJECT_ROOT: Path = Path(__file__).resolve().parents[1]
CONF_DIR: Path = PROJECT_ROOT / "conf"
