"""Why Reach-SDP's LMIs are large on case I's X0 under xi2 (numbers in experiments/README.md, "Reach-SDP").

    python experiments/reach_sdp/diagnostics.py unstable   # unstable ReLUs per layer: CROWN over the sampled box vs the samples
    python experiments/reach_sdp/diagnostics.py lp         # second-layer bounds by LP (triangle relaxation of layer 1)
    python experiments/reach_sdp/diagnostics.py coupling   # one SDP step from the recorded R_1 box: coupling all / layer / none

Samples: 20,000 initial states of the ellipsoid X0 (seed 0), simulated in closed loop.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

from nnltl.config.paths import PROJECT_ROOT
from nnltl.problem.network import NNController
from nnltl.problem.plant import quadrotor
from nnltl.sets import Box, Ellipsoid
from nnltl_plugins.reach.crown import Crown
from nnltl_plugins.reach.sdp_network import LiftedNetwork

HERE = Path(__file__).resolve().parent
SYSTEM = quadrotor(0.1)
CONTROLLER = NNController.load("xi2", PROJECT_ROOT / "experiments/uav/controllers/xi2.onnx")
X0 = Ellipsoid([3.5, 3.5, 2.9, 0, 0, 0], np.diag([0.25, 0.25, 0.25, 0.0025, 0.0025, 0.0025]))
NET = LiftedNetwork.build(CONTROLLER, SYSTEM.u_lo, SYSTEM.u_hi)


def trajectories(steps: int) -> np.ndarray:
    return SYSTEM.simulate(CONTROLLER, X0.sample(20000, np.random.default_rng(0)), steps)


def crown_layers(lo: np.ndarray, hi: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    crown = Crown(
        NET.layers, ((lo + hi) / 2)[None], np.diag((hi - lo) / 2)[None], np.zeros((1, 6, 0)), np.zeros((1, 1, 0))
    )
    return [tuple(a[0] for a in crown.add_layer_bounds()) for _ in NET.layers]


def unstable() -> None:
    traj = trajectories(8)
    for t in (1, 3, 5, 8):
        x = traj[t]
        lo, hi = x.min(axis=0), x.max(axis=0)
        crown = [int(((a < 0) & (b > 0)).sum()) for a, b in crown_layers(lo, hi)]
        h, sampled = x, []
        for W, b, relu in NET.layers:
            p = h @ W.T + b
            sampled.append(int(((p.min(axis=0) < 0) & (p.max(axis=0) > 0)).sum()))
            h = np.maximum(p, 0) if relu else p
        p_lo, p_hi = NET.neuron_bounds(lo, hi, "lp")
        pieces = []
        for corner in np.ndindex(2, 2, 2):  # the box cut in half along each position
            l, u, mid = lo.copy(), hi.copy(), (lo + hi) / 2
            for i, c in enumerate(corner):
                (l if c else u)[i] = mid[i]
            a, b = NET.neuron_bounds(l, u, "lp")
            pieces.append(int(((a < 0) & (b > 0)).sum()))
        print(
            f"step {t}: per layer CROWN {crown}, samples {sampled}; lifted (hidden + clip) unstable {int(((p_lo < 0) & (p_hi > 0)).sum())}, "
            f"per 1/8 piece {pieces}"
        )


def lp() -> None:
    traj = trajectories(8)
    (W1, b1, _), (W2, b2, _), _ = NET.layers
    for t in (3, 5, 8):
        x = traj[t]
        lo, hi = x.min(axis=0), x.max(axis=0)
        (l1, h1), (l2, h2), _ = crown_layers(lo, hi)
        A, rhs, Aeq, beq = [], [], [], []  # variables [x (6), y1 (30)]
        for j in range(len(b1)):
            row = np.zeros(6 + len(b1))
            row[6 + j] = 1.0
            if h1[j] <= 0 or l1[j] >= 0:  # inactive y = 0, active y = W x + b
                row[:6] = 0.0 if h1[j] <= 0 else -W1[j]
                Aeq.append(row), beq.append(0.0 if h1[j] <= 0 else b1[j])
                continue
            below = -row.copy()
            below[:6] = W1[j]
            A.append(below), rhs.append(-b1[j])  # y >= W x + b
            s = h1[j] / (h1[j] - l1[j])
            chord = row.copy()
            chord[:6] = -s * W1[j]
            A.append(chord), rhs.append(s * (b1[j] - l1[j]))  # y <= s (W x + b - lo)
        bounds = [(lo[i], hi[i]) for i in range(6)] + [(0, None)] * len(b1)
        new_lo, new_hi = l2.copy(), h2.copy()
        for k in np.flatnonzero((l2 < 0) & (h2 > 0)):
            c = np.r_[np.zeros(6), W2[k]]
            kw = dict(
                A_ub=np.array(A),
                b_ub=rhs,
                A_eq=np.array(Aeq) if Aeq else None,
                b_eq=beq or None,
                bounds=bounds,
                method="highs",
            )
            new_lo[k] = max(new_lo[k], linprog(c, **kw).fun + b2[k])
            new_hi[k] = min(new_hi[k], -linprog(-c, **kw).fun + b2[k])
        print(
            f"step {t}: second layer unstable, CROWN {int(((l2 < 0) & (h2 > 0)).sum())}, LP {int(((new_lo < 0) & (new_hi > 0)).sum())}"
        )


def coupling() -> None:
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    R1 = json.loads((HERE / "case1_xi2_sdp.json").read_text())["steps"][0]["reach"]
    for mode in ("all", "layer", "none"):
        backend = instantiate(
            OmegaConf.load(PROJECT_ROOT / "conf/reach/sdp.yaml"), output="box", zonotope_bounds=False, coupling=mode
        )
        start = time.perf_counter()
        s = next(backend.reach(SYSTEM, CONTROLLER, Box(R1["lo"], R1["hi"])))
        print(f"coupling={mode}: {time.perf_counter() - start:.1f} s, widths {np.round(s.hi - s.lo, 4).tolist()}")


if __name__ == "__main__":
    {"unstable": unstable, "lp": lp, "coupling": coupling}[sys.argv[1]]()
