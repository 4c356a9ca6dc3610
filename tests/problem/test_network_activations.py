"""Controllers of every registered activation: typed layers in, the same network out of the forward pass, torch,
saved torch files and ONNX graphs; weights hashes tell activations and their parameters apart."""

import numpy as np
import onnx
import pytest
import torch
from onnx import numpy_helper

from nnltl.errors import ConfigError
from nnltl.problem.activations import activation
from nnltl.problem.layers import Dense
from nnltl.problem.network import NNController

SPECS = [
    ("relu", {}),
    ("leaky_relu", {"alpha": 0.2}),
    ("tanh", {}),
    ("sigmoid", {}),
    ("hardtanh", {}),
    ("hardtanh", {"lo": 0.0, "hi": 1.0}),
]
TORCH = {
    "relu": lambda p: torch.relu(p),
    "leaky_relu": lambda p, alpha: torch.nn.functional.leaky_relu(p, alpha),
    "tanh": torch.tanh,
    "sigmoid": torch.sigmoid,
    "hardtanh": lambda p, lo=-1.0, hi=1.0: torch.nn.functional.hardtanh(p, lo, hi),
}


def scaled_tanh_net(rng, name: str, params: dict) -> list[Dense]:
    """3 -> 6 -> 5 -> 2 with that activation, then u = a * tanh(z) + b: a tanh layer and a diagonal affine one."""
    return [
        Dense(rng.normal(size=(6, 3)), rng.normal(size=6), activation(name, **params)),
        Dense(rng.normal(size=(5, 6)), rng.normal(size=5), activation(name, **params)),
        Dense.of(rng.normal(size=(2, 5)), rng.normal(size=2), "tanh"),
        Dense.of(np.diag([2.0, 0.5]), np.array([0.5, -1.0])),
    ]


def by_hand(layers: list[Dense], x: np.ndarray, name: str, params: dict) -> np.ndarray:
    """The same network with torch's own activation functions (not the registry's)."""
    h = torch.from_numpy(x)
    for k, layer in enumerate(layers):
        h = h @ torch.from_numpy(layer.W).T + torch.from_numpy(layer.b)
        h = TORCH[name](h, **params) if k < 2 else torch.tanh(h) if k == 2 else h
    return h.numpy()


@pytest.mark.parametrize(("name", "params"), SPECS)
def test_forward_pass_torch_and_saved_files_compute_the_same_network(tmp_path, rng, name, params):
    layers = scaled_tanh_net(rng, name, params)
    c = NNController("xi1", layers)
    x = rng.normal(scale=2.0, size=(200, 3))
    assert np.allclose(c(x), by_hand(layers, x, name, params), rtol=1e-12, atol=1e-12)
    assert [layer.activation for layer in c.layers()] == [layer.activation for layer in layers]
    module = c.to_torch()
    with torch.no_grad():
        assert np.allclose(module(torch.from_numpy(x)).numpy(), c(x), rtol=1e-12, atol=1e-12)
    again = NNController("xi1", module)
    assert again.weights_sha256() == c.weights_sha256()
    c.save_torch(tmp_path / "c.pt")
    back = NNController.load("xi1", tmp_path / "c.pt")
    assert np.array_equal(back(x), c(x)) and back.weights_sha256() == c.weights_sha256()


@pytest.mark.parametrize(("name", "params"), SPECS)
def test_save_onnx_writes_the_activation_nodes_with_their_parameters(tmp_path, rng, name, params):
    c = NNController("xi1", scaled_tanh_net(rng, name, params))
    c.save_onnx(tmp_path / "c.onnx")
    model = onnx.load(str(tmp_path / "c.onnx"))
    ops = [n.op_type for n in model.graph.node]
    op = {"relu": "Relu", "leaky_relu": "LeakyRelu", "tanh": "Tanh", "sigmoid": "Sigmoid", "hardtanh": "Clip"}[name]
    assert ops == ["Gemm", op, "Gemm", op, "Gemm", "Tanh", "Gemm"]
    nodes = {n.op_type: n for n in model.graph.node}
    inits = {i.name: numpy_helper.to_array(i) for i in model.graph.initializer}
    if name == "leaky_relu":
        assert nodes["LeakyRelu"].attribute[0].f == pytest.approx(0.2)
    if name == "hardtanh":
        lo, hi = (float(inits[i]) for i in nodes["Clip"].input[1:])
        assert (lo, hi) == (params.get("lo", -1.0), params.get("hi", 1.0))
    back = NNController.load("xi1", tmp_path / "c.onnx")
    for got, want in zip(back.layers(), c.layers(), strict=True):  # ONNX attributes are float32
        assert got.activation.name == want.activation.name
        assert got.activation.params == pytest.approx(want.activation.params, rel=1e-7)
    x = rng.normal(size=(100, 3))
    assert np.allclose(back(x), c(x), atol=1e-5)  # float32 weights


def test_an_activation_after_an_activation_gets_its_own_identity_layer(rng):
    module = torch.nn.Sequential(
        torch.nn.Linear(3, 4), torch.nn.Tanh(), torch.nn.ReLU(), torch.nn.ReLU(), torch.nn.Linear(4, 1)
    ).double()
    c = NNController("xi1", module)
    assert [(layer.W.shape, layer.activation.name) for layer in c.layers()] == [
        ((4, 3), "tanh"),
        ((4, 4), "relu"),  # relu(tanh(.)) through an identity affine layer; the second ReLU changes nothing
        ((1, 4), "identity"),
    ]
    x = rng.normal(size=(50, 3))
    with torch.no_grad():
        assert np.allclose(c(x), module(torch.from_numpy(x)).numpy(), rtol=1e-12, atol=1e-12)


def test_weights_hashes_tell_activations_and_parameters_apart_and_keep_relu_hashes(rng):
    W, b = rng.normal(size=(2, 2)), rng.normal(size=2)
    hashes = {
        NNController("xi1", [Dense(W, b, activation(n, **p)), Dense.of(W, b)]).weights_sha256()
        for n, p in [("relu", {}), ("tanh", {}), ("sigmoid", {}), ("leaky_relu", {}), ("leaky_relu", {"alpha": 0.5})]
    }
    assert len(hashes) == 5
    typed = NNController("xi1", [Dense.of(W, b, "relu"), Dense.of(W, b)])
    assert typed.weights_sha256() == NNController("xi1", [(W, b, True), (W, b, False)]).weights_sha256()


def test_a_tanh_network_has_no_relu_tuple_form_and_says_so(rng):
    c = NNController("pi", scaled_tanh_net(rng, "tanh", {}))
    assert c.activations() == ["tanh"]
    with pytest.raises(ConfigError, match=r"controller pi: activation tanh\(\) has no \(W, b, relu\) form"):
        c.affine_layers()


def test_a_layer_that_is_neither_dense_nor_a_tuple_is_refused():
    with pytest.raises(ConfigError, match="layer 1 is a str"):
        NNController("xi1", ["tanh"])
