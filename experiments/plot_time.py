"""Seconds spent writing one run's figures (every attempted edge and the DFA): case I by default.

Run: python experiments/plot_time.py [+experiment=NAME ...]  (config overrides; tracking and validation off)
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from hydra import compose, initialize_config_dir

from nnltl.app import write_plots
from nnltl.orchestrator import run
from nnltl.paths import CONF_DIR


def main() -> None:
    overrides = sys.argv[1:] or ["+experiment=case1"]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=[*overrides, "tracking=none", "validation.samples=0"])
    result = run(cfg)
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        names = write_plots(cfg, result, Path(out))
        print(f"{len(names)} figures in {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
