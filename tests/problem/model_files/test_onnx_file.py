"""ONNX controllers against the frameworks that wrote them: both torch exporters (the TorchScript-based
torch.onnx.export and dynamo=True), compared with the torch module they were exported from in float64, and
tf2onnx-shaped graphs built by hand (tf2onnx needs TensorFlow, too heavy to install for tests): MatMul by a
transposed initializer, Add, Identity, Cast, Reshape, nodes out of order, as tf2onnx writes a Keras Dense model."""

import copy
import warnings

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

from nnltl.errors import ConfigError
from nnltl.problem.layers import forward
from nnltl.problem.model_files import read_model_file
from tests.helpers import run_with_controller

torch = pytest.importorskip("torch")
from torch import nn  # noqa: E402

ACTIVATIONS = {
    "relu": nn.ReLU,
    "leaky_relu": lambda: nn.LeakyReLU(0.07),
    "tanh": nn.Tanh,
    "sigmoid": nn.Sigmoid,
    "hardtanh": lambda: nn.Hardtanh(-0.5, 0.8),
    "hardsigmoid": nn.Hardsigmoid,
    "relu6": nn.ReLU6,
}


def module(act: str) -> nn.Module:
    """3 -> 6 -> 5 -> 2 with `act` after both hidden layers, a BatchNorm (eval) and an output scaling 2 u - 1."""

    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            self.body = nn.Sequential(
                nn.Linear(3, 6),
                ACTIVATIONS[act](),
                nn.Linear(6, 5),
                nn.BatchNorm1d(5),
                ACTIVATIONS[act](),
                nn.Linear(5, 2),
            )

        def forward(self, x):
            return self.body(x) * 2.0 - 1.0

    torch.manual_seed(0)
    net = Net()
    with torch.no_grad():
        bn = net.body[3]
        bn.running_mean.copy_(torch.randn(5))
        bn.running_var.copy_(torch.rand(5) + 0.5)
        bn.weight.copy_(torch.randn(5))
        bn.bias.copy_(torch.randn(5))
    return net.eval()


class HardSigmoid32(nn.Module):
    """ONNX HardSigmoid clip(alpha x + 1/2, 0, 1) with alpha the float32 attribute torch writes for 1/6."""

    def forward(self, x):
        return torch.clamp(x * float(np.float32(1 / 6)) + 0.5, 0.0, 1.0)


def as_written(net: nn.Module, act: str) -> nn.Module:
    """The float64 network an ONNX file of net holds: ONNX keeps activation parameters as float32 (LeakyRelu's
    alpha and HardSigmoid's attributes, Clip's limits as float32 tensors), so 0.07, 0.8 and 1/6 become their float32
    roundings; the weights are float32 already."""
    ref = copy.deepcopy(net).double()
    f32 = lambda v: float(np.float32(v))  # noqa: E731
    for k, layer in enumerate(ref.body):
        if isinstance(layer, nn.LeakyReLU):
            ref.body[k] = nn.LeakyReLU(f32(layer.negative_slope))
        elif isinstance(layer, nn.Hardtanh) and not isinstance(layer, nn.ReLU6):
            ref.body[k] = nn.Hardtanh(f32(layer.min_val), f32(layer.max_val))
        elif isinstance(layer, nn.Hardsigmoid):
            ref.body[k] = HardSigmoid32()
    return ref


def with_folded_batchnorm(ref: nn.Module, model: onnx.ModelProto) -> nn.Module:
    """ref with its BatchNorm replaced by the fold the dynamo exporter's optimiser wrote into the Linear before it,
    after checking that fold is the float32 rounding of the exact one: W' = g W, b' = g (b - mean) + beta with
    g = gamma / sqrt(var + eps), each entry a few float32 operations (sqrt, divide, multiply, add: at most 5
    roundings of relative size 2^-24, the subtraction's scaled by |b - mean|, which the bound below covers)."""
    linear, bn = ref.body[2], ref.body[3]
    inits = {i.name: numpy_helper.to_array(i).astype(np.float64) for i in model.graph.initializer}
    gemm = next(n for n in model.graph.node if n.op_type == "Gemm" and inits[n.input[1]].shape == (5, 6))
    W_file, b_file = inits[gemm.input[1]], inits[gemm.input[2]]
    g = (bn.weight / torch.sqrt(bn.running_var + bn.eps)).detach().numpy()
    W, b = linear.weight.detach().numpy(), linear.bias.detach().numpy()
    mean, beta = bn.running_mean.detach().numpy(), bn.bias.detach().numpy()
    u = 2.0**-24
    np.testing.assert_array_less(np.abs(W_file - g[:, None] * W), 5 * u * np.abs(g[:, None] * W) + 1e-300)
    exact_b = g * (b - mean) + beta
    np.testing.assert_array_less(np.abs(b_file - exact_b), 5 * u * (np.abs(g * (b - mean)) + np.abs(beta)) + 1e-300)
    with torch.no_grad():
        linear.weight.copy_(torch.from_numpy(W_file))
        linear.bias.copy_(torch.from_numpy(b_file))
    ref.body[3] = nn.Identity()
    return ref


@pytest.mark.parametrize("dynamo", [False, True], ids=["torchscript-exporter", "dynamo-exporter"])
@pytest.mark.parametrize("act", list(ACTIVATIONS))
def test_a_torch_export_computes_what_the_torch_module_computes(tmp_path, act, dynamo):
    net = module(act)
    path = tmp_path / "c.onnx"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        kwargs = {"dynamo": True} if dynamo else {"dynamo": False, "opset_version": 11}
        torch.onnx.export(net, (torch.zeros(1, 3),), str(path), input_names=["x"], output_names=["u"], **kwargs)
    layers, _ = read_model_file("c", path)
    x = np.random.default_rng(1).standard_normal((200, 3)) * 3
    # torch in float64 on the network the file holds: the float32 weights and activation parameters; the
    # TorchScript exporter keeps the BatchNormalization node, the dynamo exporter's optimiser folds it into the
    # Linear before it in float32 (checked to be that fold, then taken from the file). Equal to float64 round-off.
    ref = as_written(net, act)
    if dynamo:
        ref = with_folded_batchnorm(ref, onnx.load(str(path)))
    expected = ref(torch.from_numpy(x)).detach().numpy()
    np.testing.assert_allclose(forward(layers, x), expected, rtol=1e-11, atol=1e-11)


def tf2onnx_dense_graph(rng, order):
    """A Keras Dense(4, relu) -> Dense(2, tanh) model as tf2onnx writes it: a Cast of the input, MatMul by the
    kernel (an initializer [in, out]), Add of the bias, Identity on the output, the batch a symbolic dim; the nodes
    in the given order."""
    K1, c1 = rng.standard_normal((3, 4)), rng.standard_normal(4)
    K2, c2 = rng.standard_normal((4, 2)), rng.standard_normal(2)
    nodes = [
        helper.make_node("Cast", ["input_1"], ["cast"], to=TensorProto.FLOAT, name="Cast"),
        helper.make_node("MatMul", ["cast", "dense/kernel"], ["m1"], name="sequential/dense/MatMul"),
        helper.make_node("Add", ["m1", "dense/bias"], ["a1"], name="sequential/dense/BiasAdd"),
        helper.make_node("Relu", ["a1"], ["r1"], name="sequential/dense/Relu"),
        helper.make_node("Reshape", ["r1", "shape"], ["r1r"], name="Reshape"),
        helper.make_node("MatMul", ["r1r", "dense_1/kernel"], ["m2"], name="sequential/dense_1/MatMul"),
        helper.make_node("Add", ["dense_1/bias", "m2"], ["a2"], name="sequential/dense_1/BiasAdd"),
        helper.make_node("Tanh", ["a2"], ["t2"], name="sequential/dense_1/Tanh"),
        helper.make_node("Identity", ["t2"], ["dense_1"], name="Identity"),
    ]
    inits = [
        numpy_helper.from_array(K1.astype(np.float32), "dense/kernel"),
        numpy_helper.from_array(c1.astype(np.float32), "dense/bias"),
        numpy_helper.from_array(K2.astype(np.float32), "dense_1/kernel"),
        numpy_helper.from_array(c2.astype(np.float32), "dense_1/bias"),
        numpy_helper.from_array(np.array([-1, 4], np.int64), "shape"),
    ]
    graph = helper.make_graph(
        [nodes[k] for k in order],
        "tf2onnx",
        [helper.make_tensor_value_info("input_1", TensorProto.DOUBLE, ["unk__6", 3])],
        [helper.make_tensor_value_info("dense_1", TensorProto.FLOAT, ["unk__7", 2])],
        inits,
    )
    weights = [a.astype(np.float32).astype(np.float64) for a in (K1, c1, K2, c2)]
    return helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)]), weights


@pytest.mark.parametrize("order", [range(9), [8, 3, 7, 0, 5, 2, 6, 1, 4]], ids=["file-order", "shuffled"])
def test_a_tf2onnx_shaped_graph_computes_its_dense_layers_in_any_node_order(tmp_path, rng, order):
    model, (K1, c1, K2, c2) = tf2onnx_dense_graph(rng, list(order))
    onnx.save(model, str(tmp_path / "tf.onnx"))
    layers, _ = read_model_file("c", tmp_path / "tf.onnx")
    x = rng.standard_normal((50, 3))
    np.testing.assert_allclose(
        forward(layers, x), np.tanh(np.maximum(x @ K1 + c1, 0) @ K2 + c2), rtol=1e-13, atol=1e-13
    )


def graph_file(path, nodes, inits, opset=13, dims=(1, 2)):
    graph = helper.make_graph(
        nodes,
        "g",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, list(dims))],
        [helper.make_tensor_value_info("u", TensorProto.FLOAT, [dims[0], 2])],
        [numpy_helper.from_array(np.asarray(v, np.float32), k) for k, v in inits.items()],
    )
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)]), str(path))
    return path


def test_clip_bounds_as_attributes_and_as_inputs_fork_and_activation_first(tmp_path, rng):
    W = rng.standard_normal((2, 2))
    x = rng.standard_normal((40, 2)) * 3
    W32 = W.astype(np.float32).astype(np.float64)
    old = graph_file(  # opset 6: Clip's bounds are attributes; a Relu straight on the input
        tmp_path / "old.onnx",
        [
            helper.make_node("Relu", ["x"], ["r"]),
            helper.make_node("Gemm", ["r", "W"], ["g"], transB=1),
            helper.make_node("Clip", ["g"], ["u"], min=-0.5, max=0.25),
        ],
        {"W": W},
        opset=6,
    )
    expected = np.clip(np.maximum(x, 0) @ W32.T, -0.5, 0.25)
    np.testing.assert_allclose(forward(read_model_file("c", old)[0], x), expected, rtol=1e-13, atol=1e-13)
    new = graph_file(  # opset 13: as inputs, max left out ("" input); a dead branch off the input is ignored
        tmp_path / "new.onnx",
        [
            helper.make_node("Gemm", ["x", "W"], ["g"], transB=1),
            helper.make_node("Clip", ["g", "lo", ""], ["u"]),
            helper.make_node("Tanh", ["x"], ["dead"]),
        ],
        {"W": W, "lo": np.float32(0.0)},
    )
    np.testing.assert_allclose(
        forward(read_model_file("c", new)[0], x), np.maximum(x @ W32.T, 0), rtol=1e-13, atol=1e-13
    )
    residual = graph_file(
        tmp_path / "res.onnx",
        [helper.make_node("Gemm", ["x", "W"], ["g"], transB=1), helper.make_node("Add", ["g", "x"], ["u"])],
        {"W": W},
    )
    with pytest.raises(ConfigError, match=r"Add node '': two network values meet here"):
        read_model_file("c", residual)


def test_an_unsupported_operator_is_one_line_naming_it_and_its_node_and_exit_2(tmp_path):
    path = graph_file(
        tmp_path / "softmax.onnx",
        [helper.make_node("Gemm", ["x", "W"], ["g"], transB=1), helper.make_node("Softmax", ["g"], ["u"], name="head")],
        {"W": np.eye(2)},
    )
    proc = run_with_controller(path, tmp_path / "run")
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(
        f"error: controller xi1: {path}: Softmax node 'head': ONNX operator Softmax is not supported"
    )


def test_the_reader_is_checked_by_a_wrong_fold(tmp_path, rng, monkeypatch):
    """The comparison with torch catches a reader that folds BatchNormalization without its epsilon."""
    from nnltl.problem.model_files import onnx_file

    net = module("relu")
    path = tmp_path / "c.onnx"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(net, (torch.zeros(1, 3),), str(path), dynamo=False, opset_version=11)
    real = onnx_file._Reader._affine

    def no_epsilon(self, node, args):
        if node.op_type == "BatchNormalization":
            node.attributes["epsilon"] = 0.0
        return real(self, node, args)

    monkeypatch.setattr(onnx_file._Reader, "_affine", no_epsilon)
    x = rng.standard_normal((50, 3))
    expected = net.double()(torch.from_numpy(x)).detach().numpy()
    assert not np.allclose(forward(read_model_file("c", path)[0], x), expected, rtol=1e-11, atol=1e-11)
