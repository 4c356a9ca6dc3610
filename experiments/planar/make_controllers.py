"""Build the planar experiments' controllers as ReLU networks and write them as ONNX.

xi_i(x) = K (g_i - x), a proportional feedback towards the centre g_i of region l_i, written
exactly as a 2-layer ReLU network: K(g - x) = relu(K(g - x)) - relu(-K(g - x)). The system
clips the output to U = [-1, 1]^2. Run: python experiments/planar/make_controllers.py
"""

from __future__ import annotations

import json

import numpy as np
import torch
from torch import nn

from nnltl.config.paths import PROJECT_ROOT
from nnltl.problem.network import NNController

EXPERIMENTS = PROJECT_ROOT / "experiments"
# Controller -> centre of its region, per experiment (conf/spec/<experiment>.yaml).
SUITES = {
    "paper_example": {"xi1": [3.0, 3.0], "xi2": [5.1, 1.0]},
    "search_gap": {"xi1": [3.0, 3.0], "xi2": [3.0, 6.0], "xi3": [0.0, 3.0]},
    "search_dwell": {"xi1": [3.0, 3.0], "xi2": [6.0, 0.0]},
}
GAIN = 1.0


def proportional_relu_network(goal: np.ndarray, gain: float) -> nn.Sequential:
    n = goal.size
    hidden = nn.Linear(n, 2 * n)
    out = nn.Linear(2 * n, n)
    eye = np.eye(n)
    with torch.no_grad():
        hidden.weight.copy_(torch.as_tensor(np.vstack([-gain * eye, gain * eye])))
        hidden.bias.copy_(torch.as_tensor(np.concatenate([gain * goal, -gain * goal])))
        out.weight.copy_(torch.as_tensor(np.hstack([eye, -eye])))
        out.bias.zero_()
    return nn.Sequential(hidden, nn.ReLU(), out)


def main() -> None:
    for suite, goals in SUITES.items():
        out = EXPERIMENTS / suite
        out.mkdir(exist_ok=True)
        for name, goal in goals.items():
            NNController(name, proportional_relu_network(np.asarray(goal), GAIN)).save_onnx(out / f"{name}.onnx")
        record = {
            "goals": goals,
            "gain": GAIN,
            "form": "K (g - x) as relu(.) - relu(-.)",
            "made_by": "experiments/planar/make_controllers.py",
        }
        (out / "controllers.json").write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
