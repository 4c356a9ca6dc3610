"""One nnltl.reach.bench run in-process, printing the per-step width ratios (against the sampled boxes):
    .venv/bin/python experiments/scaling/probe_size.py benchmark=size_xi2_3x64 reach.alpha_steps=20 ...
(the same record as `python -m nnltl.reach.bench` with those overrides; nothing is written)."""

import sys

from hydra import compose, initialize_config_dir

from nnltl.config.paths import CONF_DIR
from nnltl.reach.bench import run

with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
    cfg = compose(config_name="bench", overrides=["runs=1", *sys.argv[1:]])
r = run(cfg)
ratios = r["sampled_width_ratio"]
print(
    " ".join(sys.argv[1:]),
    f"| {r['seconds']:.2f} s | max {max(ratios):.4g} (step {ratios.index(max(ratios)) + 1}) | sound {r['sound']}",
)
print("  ratios:", " ".join(f"{x:.3g}" for x in ratios))
