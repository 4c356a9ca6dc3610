from pathlib import Path

import numpy as np
import pytest
import torch

from nnltl.errors import ConfigError
from nnltl.problem.network import NNController
from tests.helpers import random_controller

BENCH = Path(__file__).resolve().parents[2] / "experiments" / "paper_example" / "xi1.onnx"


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
    with pytest.raises(
        ConfigError, match=r"only Linear and ReLU, LeakyReLU, Tanh, Sigmoid, Hardtanh layers .* found ELU"
    ):
        NNController("xi1", torch.nn.Sequential(torch.nn.Linear(2, 2), torch.nn.ELU()))
    with pytest.raises(ConfigError, match="file not found"):
        NNController.load("xi1", tmp_path / "missing.onnx")
    (tmp_path / "junk.onnx").write_bytes(b"not onnx")
    with pytest.raises(ConfigError, match="cannot read ONNX"):
        NNController.load("xi1", tmp_path / "junk.onnx")


def nonfinite_controller(rng, value: float, entries: int = 2, first_bias: bool = False) -> NNController:
    """A 2-4-2 controller with `entries` entries of its second layer set to value, and the first layer's bias[1]
    too if first_bias (in memory: no loader check)."""
    (W1, b1, r1), (W2, b2, r2) = random_controller(rng, 2, 2, hidden=(4,)).affine_layers()
    W2, b1 = W2.copy(), b1.copy()
    W2.reshape(-1)[:entries] = value
    if first_bias:
        b1[1] = value
    return NNController("xi1", [(W1, b1, r1), (W2, b2, r2)])


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("suffix", [".onnx", ".pt"])
def test_non_finite_weights_are_rejected_on_load(tmp_path, rng, value, suffix):
    c = nonfinite_controller(rng, value, entries=3, first_bias=True)
    path = tmp_path / f"c{suffix}"
    c.save_onnx(path) if suffix == ".onnx" else c.save_torch(path)
    with pytest.raises(ConfigError) as err:
        NNController.load("xi1", path)
    message = str(err.value)
    assert "\n" not in message and message.startswith(f"controller xi1: {path} has non-finite")
    assert message.endswith(
        "layer 1 (Linear 2 -> 4): 1 non-finite entry; layer 2 (Linear 4 -> 2): 3 non-finite entries"
    )


def test_a_saved_nn_sequential_with_nan_is_rejected(tmp_path, rng):
    c = nonfinite_controller(rng, np.nan, entries=1)
    torch.save(c.to_torch(), tmp_path / "c.pth")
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
        [
            sys.executable,
            "-m",
            "nnltl",
            "+experiment=paper_example",
            f"controllers.xi1={path}",
            "tracking=none",
            "plots.enabled=false",
            f"hydra.run.dir={tmp_path / 'run'}",
        ],
        capture_output=True,
        text=True,
        cwd=BENCH.parents[2],
        env={**os.environ, "HYDRA_FULL_ERROR": "0"},
    )
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [
        f"error: controller xi1: {path} has non-finite weights or biases (NaN or Inf): layer 2 (Linear 4 -> 2): 2 non-finite entries"
    ]


def test_evaluating_an_onnx_controller_never_imports_torch():
    import subprocess
    import sys

    code = (
        f"import sys, numpy as np; from nnltl.problem.network import NNController; "
        f"c = NNController.load('xi1', {str(BENCH)!r}); c(np.zeros((3, 2))); c.fingerprint(); "
        f"print('torch' in sys.modules)"
    )
    assert (
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
        == "False"
    )


def test_to_torch_computes_the_same_network(rng):
    c = random_controller(rng, 3, 2, hidden=(5, 4))
    x = rng.standard_normal((30, 3))
    with torch.no_grad():
        assert np.allclose(c.to_torch()(torch.as_tensor(x)).numpy(), c(x), rtol=1e-12, atol=1e-12)
    assert NNController("xi1", c.to_torch()).fingerprint() == c.fingerprint()


def test_a_relu_after_the_output_survives_the_torch_round_trip(tmp_path, rng):
    (W1, b1, _), (W2, b2, _) = random_controller(rng, 2, 2, hidden=(4,)).affine_layers()
    c = NNController("xi1", [(W1, b1, True), (W2, b2, True)])
    c.save_torch(tmp_path / "c.pt")
    back = NNController.load("xi1", tmp_path / "c.pt")
    assert back.fingerprint() == c.fingerprint() and (back(rng.standard_normal((20, 2))) >= 0).all()


def test_layers_are_read_only_and_shapes_must_chain(rng):
    c = random_controller(rng, 2, 2)
    with pytest.raises(ValueError):
        c.affine_layers()[0][0][0, 0] = 1.0
    with pytest.raises(ConfigError, match="layer 2 takes 3 inputs but layer 1 gives 4"):
        NNController("xi1", [(np.ones((4, 2)), np.zeros(4), True), (np.ones((1, 3)), np.zeros(1), False)])


# ---- Keras .h5 --------------------------------------------------------------------------------
def write_keras_h5(
    path: Path, layers: list[dict], weights: dict[str, dict[str, np.ndarray]], listed: bool = False, suffix: str = ":0"
) -> None:
    """An .h5 file in Keras' model.save layout, written with h5py: model_config (JSON) and
    model_weights/<layer>/<layer>/<weight><suffix>. listed: older Keras 2's {"config": [layers]}."""
    import json

    import h5py

    config = {"class_name": "Sequential", "config": layers if listed else {"name": "sequential", "layers": layers}}
    with h5py.File(path, "w") as f:
        f.attrs["model_config"] = json.dumps(config).encode("utf8")
        f.attrs["keras_version"] = b"2.4.0"
        group = f.create_group("model_weights")
        group.attrs["layer_names"] = [spec["config"]["name"].encode("utf8") for spec in layers]
        for spec in layers:
            layer = spec["config"]["name"]
            g = group.create_group(layer)
            names = [f"{layer}/{w}{suffix}" for w in weights.get(layer, {})]
            g.attrs["weight_names"] = [n.encode("utf8") for n in names]
            for n, w in zip(names, weights.get(layer, {}).values(), strict=True):
                g.create_dataset(n, data=w)


def dense(name: str, units: int, activation: str = "relu", use_bias: bool = True) -> dict:
    return {
        "class_name": "Dense",
        "config": {"name": name, "units": units, "activation": activation, "use_bias": use_bias},
    }


def test_a_file_saved_by_keras_itself_computes_what_keras_computed():
    data = Path(__file__).parents[1] / "data"  # written by tests/data/make_keras_fixture.py with Keras 3.16
    c = NNController.load("k", data / "keras3_dense.h5")
    assert [(W.shape, relu) for W, _, relu in c.affine_layers()] == [((16, 6), True), ((8, 16), True), ((3, 8), False)]
    x, keras_out = np.load(data / "keras3_dense_inputs.npy"), np.load(data / "keras3_dense_outputs.npy")
    assert np.allclose(c(x), keras_out, rtol=1e-5, atol=1e-6)  # Keras computed in float32


@pytest.mark.parametrize("listed, suffix", [(False, ":0"), (True, ":0"), (False, "")])
def test_a_keras_h5_controller_loads_and_matches_a_numpy_forward_pass(tmp_path, rng, listed, suffix):
    K1, c1 = rng.standard_normal((3, 8)).astype(np.float32), rng.standard_normal(8).astype(np.float32)
    K2 = rng.standard_normal((8, 6)).astype(np.float32)
    K3, c3 = rng.standard_normal((6, 2)).astype(np.float32), rng.standard_normal(2).astype(np.float32)
    layers = [
        {"class_name": "InputLayer", "config": {"name": "input_1", "batch_input_shape": [None, 3]}},
        dense("dense", 8),
        dense("dense_1", 6, "linear", use_bias=False),
        {"class_name": "Activation", "config": {"name": "activation", "activation": "relu"}},
        dense("dense_2", 2, "linear"),
    ]
    weights = {"dense": {"kernel": K1, "bias": c1}, "dense_1": {"kernel": K2}, "dense_2": {"kernel": K3, "bias": c3}}
    write_keras_h5(tmp_path / "c.h5", layers, weights, listed, suffix)
    c = NNController.load("xi1", tmp_path / "c.h5")
    x = rng.standard_normal((50, 3))
    K1, c1, K2, K3, c3 = (a.astype(np.float64) for a in (K1, c1, K2, K3, c3))
    expected = np.maximum(np.maximum(x @ K1 + c1, 0) @ K2, 0) @ K3 + c3
    assert (c.in_dim, c.out_dim) == (3, 2)
    assert np.allclose(c(x), expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "spec, match",
    [
        (dense("dense", 2, "softmax"), r"Keras layer Dense \('dense'\) has activation 'softmax'; supported: relu"),
        (
            {"class_name": "Conv1D", "config": {"name": "conv1d"}},
            r"Keras layer Conv1D \('conv1d'\) is not supported",
        ),
        (
            {"class_name": "ReLU", "config": {"name": "re_lu", "threshold": 1.0}},
            r"Keras layer ReLU \('re_lu'\) with a threshold",
        ),
    ],
)
def test_unsupported_keras_layers_are_refused_with_one_line(tmp_path, rng, spec, match):
    first = dense("dense_0", 2, "linear")
    weights = {
        "dense_0": {"kernel": np.eye(2, dtype=np.float32), "bias": np.zeros(2, np.float32)},
        "dense": {"kernel": np.eye(2, dtype=np.float32), "bias": np.zeros(2, np.float32)},
    }
    write_keras_h5(tmp_path / "c.h5", [first, spec], weights)
    with pytest.raises(ConfigError, match=match) as err:
        NNController.load("xi1", tmp_path / "c.h5")
    assert "\n" not in str(err.value)


def test_keras_files_without_a_model_or_unreadable_are_refused(tmp_path):
    import h5py

    with h5py.File(tmp_path / "weights.h5", "w") as f:  # model.save_weights: no model_config
        f.attrs["layer_names"] = [b"dense"]
    with pytest.raises(ConfigError, match="weights-only file"):
        NNController.load("xi1", tmp_path / "weights.h5")
    (tmp_path / "junk.h5").write_bytes(b"not hdf5")
    with pytest.raises(ConfigError, match="cannot read HDF5 file"):
        NNController.load("xi1", tmp_path / "junk.h5")


@pytest.mark.parametrize("op", ["Gemm", "MatMul+Add"])
def test_an_onnx_bias_of_the_wrong_shape_is_bad_input(tmp_path, op):
    """A bias with 3 entries on a 2-output layer: a one-line ConfigError (before: numpy's broadcast ValueError, exit 4)."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    inits = [
        numpy_helper.from_array(np.eye(2, dtype=np.float32), "W"),
        numpy_helper.from_array(np.zeros(3, np.float32), "b"),
    ]
    nodes = (
        [helper.make_node("Gemm", ["x", "W", "b"], ["u"])]
        if op == "Gemm"
        else [helper.make_node("MatMul", ["x", "W"], ["h"]), helper.make_node("Add", ["h", "b"], ["u"])]
    )
    graph = helper.make_graph(
        nodes,
        "g",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 2])],
        [helper.make_tensor_value_info("u", TensorProto.FLOAT, [1, 2])],
        inits,
    )
    path = tmp_path / "bias.onnx"
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)]), str(path))
    node, expected = (
        ("Gemm", r"has a bias of shape \[3\] for a weight of shape \[2, 2\]")
        if op == "Gemm"
        else ("Add", r"shape \[3\] does not act on the 2 features")
    )
    with pytest.raises(ConfigError, match=rf"bias.onnx: {node} node '.*': .*{expected}"):
        NNController.load("xi1", path)


class _CreatesAFile:
    """Unpickled, it opens (creates) the file at `path`: code a controller file must never run."""

    def __init__(self, path: Path):
        self.path = path

    def __reduce__(self):
        return (open, (str(self.path), "w"))


@pytest.mark.parametrize("payload", ["dict", "module"])
def test_a_torch_file_that_would_run_code_is_refused_and_runs_nothing(tmp_path, rng, payload):
    marker = tmp_path / "pwned"
    c = random_controller(rng, 2, 1)
    if payload == "dict":
        sizes = [c.in_dim] + [W.shape[0] for W, _, _ in c.affine_layers()]
        obj = {"sizes": sizes, "state_dict": c.to_torch().state_dict(), "extra": _CreatesAFile(marker)}
    else:
        obj = c.to_torch()
        obj.hook = _CreatesAFile(marker)  # an attribute of an otherwise plain nn.Sequential
    torch.save(obj, tmp_path / "evil.pt")
    assert not marker.exists()
    try:
        NNController.load("xi1", tmp_path / "evil.pt")
        message = ""
    except ConfigError as exc:
        message = str(exc)
    assert not marker.exists()  # nothing ran
    assert "\n" not in message and message.startswith(
        f"controller xi1: {tmp_path / 'evil.pt'} is not a weights-only torch file"
    )


def test_a_saved_nn_sequential_of_linear_and_relu_layers_still_loads(tmp_path, rng):
    c = random_controller(rng, 3, 2)
    torch.save(c.to_torch(), tmp_path / "c.pt")
    assert NNController.load("xi1", tmp_path / "c.pt").weights_sha256() == c.weights_sha256()


def test_load_records_the_sha256_of_the_bytes_it_read_and_the_weights_hash_is_format_free(tmp_path, rng):
    import hashlib

    from nnltl.deploy.export import save_onnx_float64

    c = random_controller(rng, 3, 2, hidden=(5,))
    c.save_torch(tmp_path / "c.pt")
    save_onnx_float64(c, tmp_path / "c.onnx")
    pt, onnx = NNController.load("xi1", tmp_path / "c.pt"), NNController.load("xi1", tmp_path / "c.onnx")
    assert pt.source.sha256 == hashlib.sha256((tmp_path / "c.pt").read_bytes()).hexdigest()
    assert pt.source.path == str(tmp_path / "c.pt") and pt.source.sha256 != onnx.source.sha256
    assert pt.weights_sha256() == onnx.weights_sha256() == c.weights_sha256()
    assert c.fingerprint() == c.weights_sha256()[:16] and c.source is None
    other = NNController(
        "xi1", [(W.copy(), b + (k == 1) * 1e-12, relu) for k, (W, b, relu) in enumerate(c.affine_layers())]
    )
    assert other.weights_sha256() != c.weights_sha256()
