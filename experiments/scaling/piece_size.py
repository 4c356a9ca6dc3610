"""How small must one piece of X0 be for lp's sets to stay bounded?

Boxes of position radius R and velocity radius V about points sampled from case I's ellipsoid, each
carried alone by lp (partition none, the other settings default or as given) for 30 steps; per step, the piece's
bounding-box width over its own 3,000 simulated states (the largest ratio over the positions).
A piece whose ratio keeps growing has entered the relaxation's feedback (a wider set has more
unstable neurons, hence a wider gap, hence a wider next set); one whose ratio levels off has not.

    .venv/bin/python experiments/scaling/piece_size.py CONTROLLER.onnx R V [TRIALS [SETTING=VALUE ...]]

(SETTING=VALUE: LPReach's keyword arguments, as in conf/reach/lp.yaml, e.g. alpha_steps=20 alpha_layers=all.)
"""

from __future__ import annotations

import sys
from itertools import islice

import numpy as np
import yaml

from nnltl.problem.network import NNController
from nnltl.problem.plant import quadrotor
from nnltl.sets import Box, make_set
from nnltl_plugins.reach.lp import LPReach

X0 = {
    "type": "ellipsoid",
    "center": [3.5, 3.5, 2.9, 0.0, 0.0, 0.0],
    "shape": [0.25, 0.25, 0.25, 0.0025, 0.0025, 0.0025],
}
STEPS, SAMPLES = 30, 3000


def simulate(controller: NNController, system, x: np.ndarray, steps: int) -> list[np.ndarray]:
    """The states of the rows of x at t = 0..steps under the clipped controller."""
    states = [x]
    for t in range(steps):
        x = system.step(x, np.clip(controller(x), system.u_lo, system.u_hi), t)
        states.append(x)
    return states


def main(path: str, position_radius: float, velocity_radius: float, trials: int, settings: dict) -> None:
    system, controller = quadrotor(dt=0.1), NNController.load(path, path)
    rng = np.random.default_rng(1)
    radius = np.r_[np.full(3, position_radius), np.full(3, velocity_radius)]
    print(
        f"{path}: pieces of position radius {position_radius}, velocity radius {velocity_radius}; "
        f"lp settings {settings or 'default'}; reach / sampled width per step (max over the positions)"
    )
    for trial in range(trials):
        x0 = make_set(X0).sample(1, rng)[0]
        piece = Box(x0 - radius, x0 + radius)
        states = simulate(controller, system, piece.sample(SAMPLES, rng), STEPS)
        ratios = []
        for k, reach_set in enumerate(
            islice(LPReach(**{"partition": "none", **settings}).reach(system, controller, piece), STEPS)
        ):
            lo, hi = reach_set.bounds()
            sampled = states[k + 1].max(axis=0) - states[k + 1].min(axis=0)
            ratios.append(float(((hi - lo) / sampled)[:3].max()))
        print(f"  piece {trial}: max {max(ratios):.3g} | " + " ".join(f"{r:.3g}" for r in ratios))


if __name__ == "__main__":
    if len(sys.argv) < 4 or any("=" not in arg for arg in sys.argv[5:]):
        sys.exit("usage: piece_size.py CONTROLLER.onnx R V [TRIALS [SETTING=VALUE ...]]")
    overrides = dict(arg.split("=", 1) for arg in sys.argv[5:])
    main(
        sys.argv[1],
        float(sys.argv[2]),
        float(sys.argv[3]),
        int(sys.argv[4]) if len(sys.argv) > 4 else 3,
        {key: yaml.safe_load(value) for key, value in overrides.items()},
    )
