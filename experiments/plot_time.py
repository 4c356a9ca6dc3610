"""Seconds spent writing one run's figures (every attempted edge and the DFA): case I by default.

Run: python experiments/plot_time.py [--repeat N] [+experiment=NAME ...]  (config overrides; tracking and
validation off). Prints the matplotlib import (nnltl.figures.plots), then the seconds of each repetition of
write_plots (the figures of the run's search, drawn as the figure worker draws them).
"""

from __future__ import annotations

import argparse
import importlib
import tempfile
import time
from pathlib import Path

from hydra import compose, initialize_config_dir

from nnltl.config.paths import CONF_DIR
from nnltl.run.app import write_plots
from nnltl.run.orchestrator import run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1)
    args, overrides = parser.parse_known_args()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            "config", overrides=[*(overrides or ["+experiment=case1"]), "tracking=none", "validation.samples=0"]
        )
    result = run(cfg)
    tick = time.perf_counter()
    importlib.import_module("nnltl.figures.plots")
    print(f"import nnltl.figures.plots (matplotlib): {time.perf_counter() - tick:.2f} s")
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            names = write_plots(cfg, result, Path(out))
            print(f"{len(names)} figures in {time.perf_counter() - start:.2f} s", flush=True)


if __name__ == "__main__":
    main()
