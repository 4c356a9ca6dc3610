"""How steep are the size controllers along their closed-loop trajectories?

Per controller: the product of its layers' spectral norms (a Lipschitz bound) and, over 2,000 states
sampled from case I's ellipsoid and simulated for 30 steps, the spectral norm of the network's Jacobian
at every state: its median and its largest value over all steps; and how many linear pieces of the
network the samples meet: their distinct ReLU activation patterns at t = 0, and the hidden neurons that
change sign among them at t = 0 / over all steps.

    .venv/bin/python experiments/scaling/steepness.py
"""

from __future__ import annotations

import numpy as np
from piece_size import X0, simulate  # this folder is on sys.path when run as a script

from nnltl.problem.network import NNController
from nnltl.problem.plant import quadrotor
from nnltl.sets import make_set

CONTROLLERS = ["experiments/uav/controllers/xi2.onnx"] + [
    f"experiments/scaling/controllers/xi2_{size}.onnx"
    for size in ("3x64", "4x128", "4x256", "3x64_wd", "4x128_wd", "4x256_wd")
]


def jacobians(layers, x: np.ndarray) -> np.ndarray:
    """The network's Jacobian at each row of x, (N, m, n) (ReLU derivative 0 at 0)."""
    J = np.broadcast_to(np.eye(x.shape[1]), (len(x), x.shape[1], x.shape[1]))
    h = x
    for W, b, relu in layers:
        h = h @ W.T + b
        J = np.einsum("ij,njk->nik", W, J)
        if relu:
            J = J * (h > 0)[:, :, None]
            h = np.maximum(h, 0.0)
    return J


def activations(layers, x: np.ndarray) -> np.ndarray:
    """Which hidden ReLUs are active at each row of x, (N, hidden neurons)."""
    h, active = x, []
    for W, b, relu in layers:
        h = h @ W.T + b
        if relu:
            active.append(h > 0)
            h = np.maximum(h, 0.0)
    return np.concatenate(active, axis=1)


def switching(active: np.ndarray) -> np.ndarray:
    """Neurons active on some rows and inactive on others, (hidden neurons,)."""
    return active.any(axis=0) & ~active.all(axis=0)


def main() -> None:
    system = quadrotor(dt=0.1)
    x0 = make_set(X0).sample(2000, np.random.default_rng(0))
    print(
        "| controller | product of spectral norms | Jacobian norm: median | largest (step) | activation patterns at t = 0 "
        "| neurons switching at t = 0 / any step |\n|---|---|---|---|---|---|"
    )
    for path in CONTROLLERS:
        controller = NNController.load(path, path)
        layers = controller.affine_layers()
        bound = np.prod([np.linalg.norm(W, 2) for W, _, _ in layers])
        states = simulate(controller, system, x0, 30)
        norms = np.array([np.linalg.norm(jacobians(layers, x), 2, axis=(1, 2)) for x in states])
        step = int(np.argmax(norms.max(axis=1)))
        active = [activations(layers, x) for x in states]
        patterns = len({row.tobytes() for row in np.packbits(active[0], axis=1)})
        anywhere = np.any([switching(a) for a in active], axis=0)
        print(
            f"| {path.split('/')[-1]} | {bound:.3g} | {np.median(norms):.2f} | {norms.max():.2f} ({step}) | {patterns} "
            f"| {switching(active[0]).sum()} / {anywhere.sum()} of {active[0].shape[1]} |"
        )


if __name__ == "__main__":
    main()
