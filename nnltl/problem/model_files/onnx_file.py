"""ONNX controllers: the graph evaluated symbolically, from its one input to its one output, into Dense layers.

Each value of the graph is either a constant (an initializer, a Constant node, or an operator on constants) or
the network so far: its finished layers and the affine map pending since the last activation. Affine operators
(Gemm, MatMul, Add/Sub/Mul/Div by a constant, BatchNormalization) compose into the pending map, an activation
closes it into a layer, shape operators that leave the feature axis alone pass the value on. The nodes are taken
in the order their inputs become available, not in file order; a value used twice (a fork) is fine, two network
values meeting in one node (a residual Add) is refused, as is every operator not listed in SUPPORTED.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from nnltl.errors import ConfigError
from nnltl.problem.activations import activation
from nnltl.problem.layers import Dense
from nnltl.problem.onnx_graph import Graph, Node, OnnxDecodeError, read_graph

Array = npt.NDArray[np.float64]

ACTIVATIONS = ("Relu", "LeakyRelu", "Tanh", "Sigmoid", "Clip", "HardSigmoid")
AFFINE = ("Gemm", "MatMul", "Add", "Sub", "Mul", "Div", "BatchNormalization")
SHAPE = ("Identity", "Cast", "Flatten", "Reshape", "Squeeze", "Unsqueeze")
SUPPORTED = (*ACTIVATIONS, *AFFINE, *SHAPE, "Constant", "Transpose")  # Transpose: of constants only
_FLOAT_TYPES = (1, 10, 11, 16)  # TensorProto float, float16, double, bfloat16: a Cast to these keeps the value


@dataclass(frozen=True)
class Net:
    """The network up to a value: finished layers, then x -> A x + c (A None: the identity on `dim` features),
    on a tensor of `rank` axes (None: unknown) whose last axis holds the features."""

    layers: tuple[Dense, ...]
    A: Array | None
    c: Array | None
    dim: int | None
    rank: int | None

    def affine(self, M: Array, d: Array) -> Net:
        """Followed by y -> M y + d."""
        A = M if self.A is None else M @ self.A
        c = d if self.c is None else M @ self.c + d
        return Net(self.layers, A, c, M.shape[0], self.rank)

    def closed(self, act: Any, where: str) -> Net:
        """The pending map closed into a layer with activation `act` (the identity map when nothing is pending)."""
        n = self.features(where)
        A = np.eye(n) if self.A is None else self.A
        c = np.zeros(n) if self.c is None else self.c
        return Net((*self.layers, Dense(A, c, act)), None, None, n, self.rank)

    def features(self, where: str) -> int:
        if self.dim is None:
            raise ConfigError(
                f"{where}: the number of input features is not known (the graph input has no fixed shape)"
            )
        return self.dim


def read_onnx(data: bytes, path: Path, name: str) -> list[Dense]:
    """The layers of an ONNX controller file (ConfigError, one line, for what it cannot take)."""
    try:
        graph = read_graph(data)
    except OnnxDecodeError as exc:
        raise ConfigError(f"controller {name}: cannot read ONNX file {path}: {exc}") from None
    return _Reader(graph, path, name).run()


class _Reader:
    def __init__(self, graph: Graph, path: Path, name: str):
        self.graph, self.where = graph, f"controller {name}: {path}"
        self.values: dict[str, Array | Net] = dict(graph.initializers)

    def fail(self, node: Node, message: str) -> ConfigError:
        return ConfigError(f"{self.where}: {node.op_type} node {node.name!r}: {message}")

    def run(self) -> list[Dense]:
        graph = self.graph
        produced = {out for node in graph.nodes for out in node.outputs}
        data_inputs = [i for i in graph.inputs if i not in graph.initializers]
        if len(data_inputs) != 1 or len(graph.outputs) != 1:
            raise ConfigError(
                f"{self.where}: the ONNX graph has {len(data_inputs)} data inputs and {len(graph.outputs)} outputs, "
                "a controller has one of each"
            )
        shape = graph.input_shapes.get(data_inputs[0])
        dim = shape[-1] if shape else None
        self.values[data_inputs[0]] = Net((), None, None, dim, len(shape) if shape is not None else None)
        needed = self._needed(graph.outputs[0])
        pending = [node for node in graph.nodes if id(node) in needed]
        while pending:
            ready = [n for n in pending if all(i in self.values for i in n.inputs if i)]
            if not ready:
                missing = sorted(
                    {i for n in pending for i in n.inputs if i and i not in self.values and i not in produced}
                )
                raise ConfigError(f"{self.where}: the ONNX graph uses values nothing produces: {missing}")
            for node in ready:
                self._evaluate(node)
            pending = [n for n in pending if all(id(n) != id(r) for r in ready)]
        out = self.values.get(graph.outputs[0])
        if not isinstance(out, Net):
            raise ConfigError(
                f"{self.where}: the ONNX graph's output {graph.outputs[0]!r} does not depend on its input"
            )
        if out.A is not None:
            out = out.closed(activation("identity"), self.where)
        if not out.layers:
            raise ConfigError(f"{self.where}: the ONNX graph has no layers")
        return list(out.layers)

    def _needed(self, output: str) -> set[int]:
        """The ids of the nodes the output depends on."""
        producer = {out: node for node in self.graph.nodes for out in node.outputs}
        needed: set[int] = set()
        stack = [output]
        while stack:
            node = producer.get(stack.pop())
            if node is not None and id(node) not in needed:
                needed.add(id(node))
                stack.extend(i for i in node.inputs if i)
        return needed

    def _evaluate(self, node: Node) -> None:
        op = node.op_type
        if op not in SUPPORTED:
            raise self.fail(node, f"ONNX operator {op} is not supported (supported: {', '.join(sorted(SUPPORTED))})")
        args = [self.values[i] if i else None for i in node.inputs]
        nets = [a for a in args if isinstance(a, Net)]
        if len(nets) > 1:
            raise self.fail(node, "two network values meet here (a residual or a product of layers); not supported")
        if op == "Constant":
            result: Array | Net = self._constant(node)
        elif not nets:
            result = self._fold(node, [a for a in args if a is not None])
        elif op in ACTIVATIONS:
            result = self._activation(node, nets[0], args)
        elif op in AFFINE:
            result = self._affine(node, args)
        else:
            result = self._shape(node, nets[0], args)
        self.values[node.outputs[0]] = result
        if op == "BatchNormalization" and len(node.outputs) > 1 and any(node.outputs[1:]):
            raise self.fail(
                node, "a BatchNormalization in training mode (running statistics as outputs) is not supported"
            )

    def _constant(self, node: Node) -> Array:
        attrs = node.attributes
        for key in ("value", "value_float", "value_floats", "value_int", "value_ints"):
            if attrs.get(key) is not None:
                return np.asarray(attrs[key], dtype=np.float64)
        raise self.fail(node, "has no numeric value")

    def _fold(self, node: Node, args: list[Any]) -> Array:
        """An operator on constants only, computed here."""
        op, attrs = node.op_type, node.attributes
        x = args[0]
        folds: dict[str, Callable[[], Array]] = {
            "Identity": lambda: x,
            "Cast": lambda: x,
            "Transpose": lambda: np.transpose(x, attrs.get("perm")),
            "Reshape": lambda: np.reshape(x, [int(s) if s else x.shape[k] for k, s in enumerate(args[1])]),
            "Flatten": lambda: np.reshape(x, (int(np.prod(x.shape[: attrs.get("axis", 1)])), -1)),
            "Squeeze": lambda: (
                np.squeeze(x, tuple(self._axes(node, args))) if self._axes(node, args) else np.squeeze(x)
            ),
            "Unsqueeze": lambda: np.expand_dims(x, tuple(self._axes(node, args))),
            "Add": lambda: x + args[1],
            "Sub": lambda: x - args[1],
            "Mul": lambda: x * args[1],
            "Div": lambda: x / args[1],
            "MatMul": lambda: x @ args[1],
        }
        if op not in folds:
            raise self.fail(node, f"{op} on constants only is not supported")
        return np.asarray(folds[op](), dtype=np.float64)

    def _axes(self, node: Node, args: list[Any]) -> list[int]:
        """Squeeze/Unsqueeze axes: an attribute up to opset 12, the second input from 13."""
        if len(args) > 1 and args[1] is not None:
            return [int(a) for a in np.ravel(args[1])]
        return [int(a) for a in node.attributes.get("axes", [])]

    def _const(self, node: Node, value: Any, what: str) -> Array:
        if not isinstance(value, np.ndarray):
            raise self.fail(node, f"its {what} must be a constant")
        return value

    def _vector(self, node: Node, value: Any, net: Net, what: str) -> Array:
        """A constant acting on the features one by one: a scalar or one entry per feature (broadcast shapes)."""
        value = self._const(node, value, what)
        if value.size == 1:
            n = net.features(f"{self.where}: {node.op_type} node {node.name!r}") if net.A is None else net.A.shape[0]
            return np.full(n, float(value.ravel()[0]))
        n = net.dim if net.A is None else net.A.shape[0]
        if value.shape[-1] != (n if n is not None else value.shape[-1]) or value.size != value.shape[-1]:
            raise self.fail(
                node, f"its {what} of shape {list(value.shape)} does not act on the {n} features one by one"
            )
        return np.asarray(value.reshape(-1), dtype=np.float64)

    def _affine(self, node: Node, args: list[Any]) -> Net:
        op, attrs = node.op_type, node.attributes
        net_first = isinstance(args[0], Net)
        net: Net = args[0] if net_first else args[1]
        other = args[1] if net_first else args[0]
        if op == "Gemm":
            if not net_first or attrs.get("transA", 0):
                raise self.fail(
                    node, "only a Gemm of the network value (not transposed) by constant weights is supported"
                )
            B = self._const(node, other, "weight")
            W = (B if attrs.get("transB", 0) else B.T) * attrs.get("alpha", 1.0)
            if len(args) > 2 and args[2] is not None:
                b = self._const(node, args[2], "bias") * attrs.get("beta", 1.0)
                b = np.broadcast_to(b, (W.shape[0],)) if b.size in (1, W.shape[0]) else self._bad_bias(node, b, W)
            else:
                b = np.zeros(W.shape[0])
            return self._checked(node, net, W).affine(W, np.array(b, dtype=np.float64))
        if op == "MatMul":
            if not net_first:
                raise self.fail(node, "a MatMul of a constant by the network value is not supported")
            C = self._const(node, other, "weight")
            if C.ndim != 2:
                raise self.fail(node, f"its weight has shape {list(C.shape)}, a 2-D matrix is supported")
            return self._checked(node, net, C.T).affine(C.T, np.zeros(C.shape[1]))
        if op == "BatchNormalization":
            scale, bias, mean, var = (self._vector(node, a, net, "statistics") for a in args[1:5])
            gain = scale / np.sqrt(var + attrs.get("epsilon", 1e-5))
            return net.affine(np.diag(gain), bias - gain * mean)
        v = self._vector(node, other, net, "constant")
        n = v.size
        if op == "Add":
            return net.affine(np.eye(n), v)
        if op == "Sub":
            return net.affine(np.eye(n), -v) if net_first else net.affine(-np.eye(n), v)
        if op == "Mul":
            return net.affine(np.diag(v), np.zeros(n))
        if not net_first:
            raise self.fail(node, "a constant divided by the network value is not affine; not supported")
        return net.affine(np.diag(1.0 / v), np.zeros(n))

    def _bad_bias(self, node: Node, b: Array, W: Array) -> Array:
        raise self.fail(
            node,
            f"has a bias of shape {list(b.shape)} for a weight of shape {list(W.shape)} (one entry per output expected)",
        )

    def _checked(self, node: Node, net: Net, W: Array) -> Net:
        n = net.dim if net.A is None else net.A.shape[0]
        if n is not None and W.shape[1] != n:
            raise self.fail(node, f"its weight takes {W.shape[1]} features, the value it gets has {n}")
        return net

    def _activation(self, node: Node, net: Net, args: list[Any]) -> Net:
        op, attrs = node.op_type, node.attributes
        where = f"{self.where}: {op} node {node.name!r}"
        if op == "Relu":
            return net.closed(activation("relu"), where)
        if op == "LeakyRelu":
            return net.closed(activation("leaky_relu", alpha=float(attrs.get("alpha", 0.01))), where)
        if op == "Tanh":
            return net.closed(activation("tanh"), where)
        if op == "Sigmoid":
            return net.closed(activation("sigmoid"), where)
        if op == "HardSigmoid":  # clip(alpha x + beta, 0, 1)
            n = net.features(where) if net.A is None else net.A.shape[0]
            alpha, beta = float(attrs.get("alpha", 0.2)), float(attrs.get("beta", 0.5))
            scaled = net.affine(alpha * np.eye(n), np.full(n, beta))
            return scaled.closed(activation("hardtanh", lo=0.0, hi=1.0), where)
        # Clip: min and max as attributes up to opset 6, as optional inputs from opset 11
        bounds = [attrs.get("min"), attrs.get("max")]
        for k in (0, 1):
            if len(args) > k + 1 and args[k + 1] is not None:
                bounds[k] = float(self._const(node, args[k + 1], "bound").ravel()[0])
        lo, hi = (-np.inf if bounds[0] is None else bounds[0]), (np.inf if bounds[1] is None else bounds[1])
        if lo == 0.0 and hi == np.inf:
            return net.closed(activation("relu"), where)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
            raise self.fail(node, f"a Clip to [{lo}, {hi}] is not supported (both bounds finite, or min 0 and no max)")
        return net.closed(activation("hardtanh", lo=float(lo), hi=float(hi)), where)

    def _shape(self, node: Node, net: Net, args: list[Any]) -> Net:
        """Identity, Cast, Flatten, Reshape, Squeeze, Unsqueeze: the value passed on where the features stay the
        last axis, else refused."""
        op, attrs = node.op_type, node.attributes
        n = net.dim if net.A is None else net.A.shape[0]
        rank = net.rank
        if op == "Identity":
            return net
        if op == "Cast":
            if attrs.get("to") not in _FLOAT_TYPES:
                raise self.fail(node, f"a Cast of the network value to data type {attrs.get('to')} is not supported")
            return net
        if op == "Flatten":
            axis = int(attrs.get("axis", 1))
            if rank != 2 or axis not in (1, -1):
                raise self.fail(
                    node, f"a Flatten (axis {axis}) of a value of rank {rank} is supported only as rank 2, axis 1"
                )
            return net
        if op == "Reshape":
            shape = [int(s) for s in np.ravel(self._const(node, args[1], "shape"))]
            if len(shape) not in (1, 2) or shape[-1] not in (-1, n) or (len(shape) == 2 and shape[0] not in (-1, 0, 1)):
                raise self.fail(node, f"a Reshape to {shape} of a value with {n} features is not supported")
            return Net(net.layers, net.A, net.c, net.dim, len(shape))
        axes = self._axes(node, args)
        if rank is None:
            raise self.fail(node, f"a {op} of a value of unknown rank is not supported")
        new_rank = rank - len(axes) if op == "Squeeze" else rank + len(axes)
        last = (rank if op == "Squeeze" else new_rank) - 1
        if not axes or any(a % (rank if op == "Squeeze" else new_rank) == last for a in axes):
            raise self.fail(node, f"a {op} over axes {axes or 'all'} would move the features; not supported")
        return Net(net.layers, net.A, net.c, net.dim, new_rank)
