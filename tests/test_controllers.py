from pathlib import Path

import numpy as np
import pytest
import torch

from nnltl.controllers import NNController
from nnltl.errors import ConfigError
from tests.conftest import random_controller

BENCH = Path(__file__).resolve().parents[1] / "experiments" / "paper_example" / "xi1.onnx"


def test_onnx_round_trip_preserves_outputs(tmp_path, rng):
    c = random_controller(rng, 4, 2, hidden=(7, 5))
    c.save_onnx(tmp_path / "c.onnx")
    back = NNController.load("xi1", tmp_path / "c.onnx")
    x = rng.standard_normal((100, 4))
    assert np.allclose(back(x), c(x), atol=1e-5)  # ONNX stores float32 weights


def test_torch_round_trip_is_exact(tmp_path, rng):
    c = random_controller(rng, 3, 1)
    c.save_torch(tmp_path / "c.pt")
    back = NNController.load("xi1", tmp_path / "c.pt")
    x = rng.standard_normal((50, 3))
    assert np.array_equal(back(x), c(x))


def test_affine_layers_reproduce_the_network(rng):
    c = random_controller(rng, 3, 2, hidden=(6, 4))
    x = rng.standard_normal((20, 3))
    h = x
    for W, b, relu in c.affine_layers():
        h = h @ W.T + b
        if relu:
            h = np.maximum(h, 0)
    assert np.allclose(h, c(x))


def test_shipped_paper_example_controller_loads():
    c = NNController.load("xi1", BENCH)
    assert (c.in_dim, c.out_dim) == (2, 2)
    assert np.allclose(c(np.array([[3.0, 3.0]])), 0)  # proportional feedback is zero at its goal


def test_bad_controllers_are_rejected(tmp_path):
    with pytest.raises(ConfigError, match="only Linear and ReLU"):
        NNController("xi1", torch.nn.Sequential(torch.nn.Linear(2, 2), torch.nn.Tanh()))
    with pytest.raises(ConfigError, match="file not found"):
        NNController.load("xi1", tmp_path / "missing.onnx")
    (tmp_path / "junk.onnx").write_bytes(b"not onnx")
    with pytest.raises(ConfigError, match="cannot read ONNX"):
        NNController.load("xi1", tmp_path / "junk.onnx")


def nonfinite_controller(rng, value: float, entries: int = 2) -> NNController:
    """A 2-4-2 controller with `entries` entries of its second layer set to value (in memory: no loader check)."""
    c = random_controller(rng, 2, 2, hidden=(4,))
    with torch.no_grad():
        c.module[2].weight.view(-1)[:entries] = value
    return c


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("suffix", [".onnx", ".pt"])
def test_non_finite_weights_are_rejected_on_load(tmp_path, rng, value, suffix):
    c = nonfinite_controller(rng, value, entries=3)
    with torch.no_grad():
        c.module[0].bias[1] = value
    path = tmp_path / f"c{suffix}"
    c.save_onnx(path) if suffix == ".onnx" else c.save_torch(path)
    with pytest.raises(ConfigError) as err:
        NNController.load("xi1", path)
    message = str(err.value)
    assert "\n" not in message and message.startswith(f"controller xi1: {path} has non-finite")
    assert message.endswith("layer 1 (Linear 2 -> 4): 1 non-finite entry; layer 2 (Linear 4 -> 2): 3 non-finite entries")


def test_a_saved_nn_sequential_with_nan_is_rejected(tmp_path, rng):
    c = nonfinite_controller(rng, np.nan, entries=1)
    torch.save(c.module, tmp_path / "c.pth")
    with pytest.raises(ConfigError, match=r"layer 2 \(Linear 4 -> 2\): 1 non-finite entry$"):
        NNController.load("xi2", tmp_path / "c.pth")


def test_finite_controllers_report_nothing(rng):
    assert random_controller(rng, 3, 2).nonfinite() == ""
    assert NNController.load("xi1", BENCH).nonfinite() == ""


def test_command_line_refuses_a_nan_controller_with_one_line(tmp_path, rng):
    import os
    import subprocess
    import sys

    path = tmp_path / "nan.onnx"
    nonfinite_controller(rng, np.nan).save_onnx(path)
    proc = subprocess.run(
        [sys.executable, "-m", "nnltl", "+experiment=paper_example", f"controllers.xi1={path}", "tracking=none",
         "plots.enabled=false", f"hydra.run.dir={tmp_path / 'run'}"],
        capture_output=True, text=True, cwd=BENCH.parents[2], env={**os.environ, "HYDRA_FULL_ERROR": "0"},
    )
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [
        f"error: controller xi1: {path} has non-finite weights or biases (NaN or Inf): layer 2 (Linear 4 -> 2): 2 non-finite entries"
    ]
