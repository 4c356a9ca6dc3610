"""Write controller.onnx: a saturated linear feedback for the 6-D quadrotor as a 6-30-30-3 ReLU network.

Per axis i the desired acceleration is a_i = -kp p_i - kd v_i (goal: the origin, at rest);
the inputs are u = (a_x / g, -a_y / g, a_z + g), each saturated to the quadrotor's input box:
  sat(z) = lo + relu(z - lo) - relu(z - hi)      (layer 1: the two ReLUs of each input)
         = lo + relu(relu(z - lo) - relu(z - hi)) (layer 2: the difference is >= 0)
Each unit is split into equal copies (weights divided, outputs summed) to fill 30 units per
layer; the function is unchanged. Run: python experiments/benchmarks/quadrotor_30/make_controller.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from nnltl.problem.network import NNController, relu_mlp
from nnltl.problem.plant import quadrotor

KP, KD = 1.0, 1.6  # closed-loop poles of each axis (unsaturated): |lambda| = 0.92 per step at dt = 0.1
COPIES_1, COPIES_2 = 5, 10  # 3 inputs x 2 ReLUs x 5 = 30 units; 3 inputs x 10 = 30 units


def gains(g: float) -> tuple[np.ndarray, np.ndarray]:
    """u = K x + k0 before saturation."""
    K = np.zeros((3, 6))
    for axis, scale in enumerate((1.0 / g, -1.0 / g, 1.0)):
        K[axis, axis], K[axis, 3 + axis] = -KP * scale, -KD * scale
    return K, np.array([0.0, 0.0, g])


def saturated_feedback(K: np.ndarray, k0: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> torch.nn.Sequential:
    m, n = K.shape
    W1 = np.vstack([np.repeat(K, COPIES_1, axis=0), np.repeat(K, COPIES_1, axis=0)]) / COPIES_1
    b1 = np.r_[np.repeat(k0 - lo, COPIES_1), np.repeat(k0 - hi, COPIES_1)] / COPIES_1
    W2 = np.zeros((m * COPIES_2, 2 * m * COPIES_1))
    for i in range(m):
        rows = slice(i * COPIES_2, (i + 1) * COPIES_2)
        W2[rows, i * COPIES_1 : (i + 1) * COPIES_1] = 1.0 / COPIES_2
        W2[rows, m * COPIES_1 + i * COPIES_1 : m * COPIES_1 + (i + 1) * COPIES_1] = -1.0 / COPIES_2
    W3 = np.kron(np.eye(m), np.ones((1, COPIES_2)))
    module = relu_mlp([n, 2 * m * COPIES_1, m * COPIES_2, m]).double()
    with torch.no_grad():
        for layer, (W, b) in zip(module[::2], [(W1, b1), (W2, np.zeros(m * COPIES_2)), (W3, lo)], strict=True):
            layer.weight.copy_(torch.as_tensor(W))
            layer.bias.copy_(torch.as_tensor(b))
    return module


def main() -> None:
    system = quadrotor()
    g = 9.8
    K, k0 = gains(g)
    controller = NNController("quadrotor_30", saturated_feedback(K, k0, system.u_lo, system.u_hi))
    x = np.random.default_rng(0).uniform(-6, 6, size=(10000, 6))
    expected = np.clip(x @ K.T + k0, system.u_lo, system.u_hi)
    assert np.allclose(controller(x), expected, atol=1e-12), "network differs from the saturated feedback"
    out = Path(__file__).with_name("controller.onnx")
    controller.save_onnx(out)
    reloaded = NNController.load("quadrotor_30", out)
    print(f"wrote {out}; max |onnx - feedback| = {np.abs(reloaded(x) - expected).max():.2e} (float32 weights)")


if __name__ == "__main__":
    main()
