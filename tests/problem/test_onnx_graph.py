"""The protobuf reader of ONNX controllers against the onnx package, which stays the oracle (and the writer)."""

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

from nnltl.config.paths import PROJECT_ROOT
from nnltl.errors import ConfigError
from nnltl.problem.network import NNController
from nnltl.problem.onnx_graph import OnnxDecodeError, read_graph

SHIPPED = sorted(p for p in PROJECT_ROOT.glob("experiments/**/*.onnx"))


def reference_graph(path):
    """The onnx package's reading: initializers, nodes (op, name, inputs, outputs, attributes), inputs, outputs."""
    model = onnx.load(str(path))
    g = model.graph
    inits = {t.name: numpy_helper.to_array(t).astype(np.float64) for t in g.initializer}
    nodes = [
        (n.op_type, n.name, list(n.input), list(n.output), {a.name: helper.get_attribute_value(a) for a in n.attribute})
        for n in g.node
    ]
    return inits, nodes, [i.name for i in g.input], [o.name for o in g.output]


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(PROJECT_ROOT)))
def test_every_shipped_controller_reads_as_the_onnx_package_reads_it(path):
    inits, nodes, inputs, outputs = reference_graph(path)
    graph = read_graph(path.read_bytes())
    assert graph.inputs == inputs and graph.outputs == outputs
    assert graph.initializers.keys() == inits.keys()
    for name, array in inits.items():
        assert graph.initializers[name].shape == array.shape and np.array_equal(graph.initializers[name], array)
    assert [(n.op_type, n.name, n.inputs, n.outputs) for n in graph.nodes] == [n[:4] for n in nodes]
    for node, (*_, attributes) in zip(graph.nodes, nodes, strict=True):
        assert node.attributes.keys() == attributes.keys()
        for key, value in attributes.items():
            assert node.attributes[key] == pytest.approx(value)
    assert len(SHIPPED) >= 20


def save(path, nodes, inits, output="u"):
    graph = helper.make_graph(
        nodes,
        "g",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 3])],
        [helper.make_tensor_value_info(output, TensorProto.FLOAT, [1, 2])],
        inits,
    )
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)]), str(path))


def test_every_tensor_encoding_and_gemm_attribute_gives_the_same_network(tmp_path, rng):
    W1, b1 = rng.standard_normal((3, 4)), rng.standard_normal(4)  # x @ W1 + b1 (transB = 0)
    W2, b2 = rng.standard_normal((2, 4)), rng.standard_normal(2)  # W2 x + b2 (transB = 1)
    x = rng.standard_normal((7, 3))
    expected = 0.5 * (np.maximum(x @ W1 + b1, 0) @ W2.T) + 2.0 * b2
    encodings = {
        "raw float": lambda a, n: numpy_helper.from_array(a.astype(np.float32), n),
        "raw double": lambda a, n: numpy_helper.from_array(a.astype(np.float64), n),
        "float_data": lambda a, n: helper.make_tensor(
            n, TensorProto.FLOAT, a.shape, a.astype(np.float32).ravel().tolist()
        ),
        "double_data": lambda a, n: helper.make_tensor(n, TensorProto.DOUBLE, a.shape, a.ravel().tolist()),
    }
    for label, tensor in encodings.items():
        path = tmp_path / f"{label.replace(' ', '_')}.onnx"
        nodes = [
            helper.make_node("Constant", [], ["W1"], value=tensor(W1, "W1")),
            helper.make_node("MatMul", ["x", "W1"], ["m"]),
            helper.make_node("Add", ["m", "b1"], ["h"]),
            helper.make_node("Relu", ["h"], ["r"]),
            helper.make_node("Gemm", ["r", "W2", "b2"], ["u"], transB=1, alpha=0.5, beta=2.0),
        ]
        save(path, nodes, [tensor(b1, "b1"), tensor(W2, "W2"), tensor(b2, "b2")])
        tol = 1e-5 if "float" in label and "double" not in label else 1e-12
        assert np.allclose(NNController.load("c", path)(x), expected, rtol=tol, atol=tol), label


def test_bytes_that_are_not_a_model_are_a_decode_error(tmp_path):
    for data in (b"", b"not onnx", b"\x3a\x05abc", b"\xff" * 12, b"\x0b"):
        with pytest.raises(OnnxDecodeError):
            read_graph(data)
    path = tmp_path / "ext.onnx"
    tensor = numpy_helper.from_array(np.ones((3, 2), np.float32), "W")
    tensor.data_location = TensorProto.EXTERNAL
    tensor.ClearField("raw_data")
    save(path, [helper.make_node("MatMul", ["x", "W"], ["u"])], [tensor])
    with pytest.raises(ConfigError, match="external file, which is not supported"):
        NNController.load("c", path)


def test_reading_an_onnx_controller_never_imports_the_onnx_package():
    import subprocess
    import sys

    path = PROJECT_ROOT / "experiments" / "uav" / "controllers" / "xi2.onnx"
    code = f"import sys; from nnltl.problem.network import NNController; NNController.load('xi2', {str(path)!r}); print('onnx' in sys.modules)"
    assert (
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
        == "False"
    )
