"""Feed-forward ReLU controllers: a torch nn.Sequential of Linear / ReLU layers, with ONNX and torch I/O."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from nnltl.errors import ConfigError


class NNController:
    """A named ReLU network x -> u. Analysis sees it as alternating affine layers and ReLUs."""

    def __init__(self, name: str, module: nn.Sequential):
        for layer in module:
            if not isinstance(layer, (nn.Linear, nn.ReLU)):
                raise ConfigError(f"controller {name}: only Linear and ReLU layers are supported, found {type(layer).__name__}")
        linears = [layer for layer in module if isinstance(layer, nn.Linear)]
        if not linears:
            raise ConfigError(f"controller {name} has no Linear layer")
        self.name = name
        self.module = module.double().eval()

    @property
    def in_dim(self) -> int:
        return next(layer for layer in self.module if isinstance(layer, nn.Linear)).in_features

    @property
    def out_dim(self) -> int:
        return [layer for layer in self.module if isinstance(layer, nn.Linear)][-1].out_features

    def affine_layers(self) -> list[tuple[np.ndarray, np.ndarray, bool]]:
        """[(W, b, relu_after)] in float64: the network is x -> W_k (... relu(W_1 x + b_1) ...) + b_k."""
        layers: list[tuple[np.ndarray, np.ndarray, bool]] = []
        for layer in self.module:
            if isinstance(layer, nn.Linear):
                W = layer.weight.detach().cpu().numpy().astype(float)
                b = layer.bias.detach().cpu().numpy().astype(float) if layer.bias is not None else np.zeros(W.shape[0])
                layers.append((W, b, False))
            elif layers and not layers[-1][2]:
                W, b, _ = layers[-1]
                layers[-1] = (W, b, True)
        return layers

    def nonfinite(self) -> str:
        """'' when every weight and bias is finite, else which Linear layers hold NaN/Inf and how many."""
        return nonfinite_summary(self.affine_layers())

    def fingerprint(self) -> str:
        """Content hash of the weights (for caches and records)."""
        import hashlib

        h = hashlib.sha256()
        for W, b, relu in self.affine_layers():
            h.update(np.ascontiguousarray(W).tobytes())
            h.update(np.ascontiguousarray(b).tobytes())
            h.update(b"r" if relu else b"l")
        return h.hexdigest()[:16]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.module(torch.as_tensor(np.atleast_2d(x), dtype=torch.float64)).numpy()

    # ---- persistence -------------------------------------------------------------------------
    @classmethod
    def load(cls, name: str, path: str | Path) -> "NNController":
        """Load from .onnx, or from torch weights (.pt/.pth: a saved nn.Sequential or its state dict with 'layers')."""
        path = Path(path)
        if not path.is_file():
            raise ConfigError(f"controller {name}: file not found: {path}")
        controller = cls(name, cls._read_module(name, path))
        bad = controller.nonfinite()
        if bad:
            raise ConfigError(f"controller {name}: {path} has non-finite weights or biases (NaN or Inf): {bad}")
        return controller

    @staticmethod
    def _read_module(name: str, path: Path) -> nn.Sequential:
        """The nn.Sequential stored in an .onnx, .pt or .pth file."""
        if path.suffix == ".onnx":
            return _sequential_from_onnx(path, name)
        if path.suffix in (".pt", ".pth"):
            obj = torch.load(path, map_location="cpu", weights_only=False)
            if isinstance(obj, nn.Sequential):
                return obj
            if isinstance(obj, dict) and "sizes" in obj and "state_dict" in obj:
                module = relu_mlp(obj["sizes"])
                module.load_state_dict(obj["state_dict"])
                return module
            raise ConfigError(f"controller {name}: {path} holds neither an nn.Sequential nor {{'sizes', 'state_dict'}}")
        raise ConfigError(f"controller {name}: unknown file type {path.suffix!r} (use .onnx, .pt or .pth)")

    def save_torch(self, path: str | Path) -> None:
        sizes = [self.in_dim] + [W.shape[0] for W, _, _ in self.affine_layers()]
        torch.save({"sizes": sizes, "state_dict": self.module.state_dict()}, Path(path))

    def save_onnx(self, path: str | Path) -> None:
        """Write a Gemm/Relu ONNX graph (opset 13), input `x` [batch, n], output `u` [batch, m]."""
        import onnx
        from onnx import TensorProto, helper, numpy_helper

        nodes, inits = [], []
        current = "x"
        layers = self.affine_layers()
        for k, (W, b, relu) in enumerate(layers):
            inits += [numpy_helper.from_array(W.astype(np.float32), f"W{k}"), numpy_helper.from_array(b.astype(np.float32), f"b{k}")]
            out = "u" if (k == len(layers) - 1 and not relu) else f"h{k}"
            nodes.append(helper.make_node("Gemm", [current, f"W{k}", f"b{k}"], [out], transB=1))
            current = out
            if relu:
                out = "u" if k == len(layers) - 1 else f"r{k}"
                nodes.append(helper.make_node("Relu", [current], [out]))
                current = out
        graph = helper.make_graph(
            nodes,
            self.name,
            [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["batch", self.in_dim])],
            [helper.make_tensor_value_info("u", TensorProto.FLOAT, ["batch", self.out_dim])],
            inits,
        )
        model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)], producer_name="nnltl")
        onnx.checker.check_model(model)
        onnx.save(model, str(path))


def nonfinite_summary(layers: list[tuple[np.ndarray, np.ndarray, bool]]) -> str:
    """'' when every entry of every (W, b) is finite, else e.g. 'layer 1 (Linear 2 -> 8): 3 non-finite entries; ...'."""
    parts = []
    for k, (W, b, _) in enumerate(layers, start=1):
        count = int(np.size(W) - np.isfinite(W).sum() + np.size(b) - np.isfinite(b).sum())
        if count:
            parts.append(f"layer {k} (Linear {W.shape[1]} -> {W.shape[0]}): {count} non-finite entr{'y' if count == 1 else 'ies'}")
    return "; ".join(parts)


def relu_mlp(sizes: list[int]) -> nn.Sequential:
    """Linear/ReLU network with the given layer sizes [in, hidden..., out] (no ReLU after the last)."""
    layers: list[nn.Module] = []
    for k in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[k], sizes[k + 1]))
        if k < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def _sequential_from_onnx(path: Path, name: str) -> nn.Sequential:
    """Read a chain of Gemm | MatMul(+Add) | Relu | Identity | Flatten nodes into Linear/ReLU layers."""
    import onnx
    from onnx import numpy_helper

    try:
        model = onnx.load(str(path))
    except Exception as exc:  # onnx raises DecodeError and friends
        raise ConfigError(f"controller {name}: cannot read ONNX file {path}: {exc}") from None
    inits = {t.name: numpy_helper.to_array(t).astype(np.float64) for t in model.graph.initializer}
    for node in model.graph.node:
        if node.op_type == "Constant":
            inits[node.output[0]] = numpy_helper.to_array(node.attribute[0].t).astype(np.float64)
    layers: list[nn.Module] = []
    pending: nn.Linear | None = None

    def linear(W: np.ndarray, b: np.ndarray) -> nn.Linear:
        lin = nn.Linear(W.shape[1], W.shape[0]).double()
        with torch.no_grad():
            lin.weight.copy_(torch.as_tensor(W))
            lin.bias.copy_(torch.as_tensor(b))
        return lin

    for node in model.graph.node:
        op = node.op_type
        attrs = {a.name: onnx.helper.get_attribute_value(a) for a in node.attribute}
        if op == "Constant":
            continue
        if op == "Gemm":
            W = inits[node.input[1]]
            if attrs.get("transA", 0):
                raise ConfigError(f"controller {name}: Gemm with transA is not supported")
            W = W if attrs.get("transB", 0) else W.T  # stored as x @ W + b -> nn.Linear weight is W^T
            W = W * attrs.get("alpha", 1.0)
            b = inits[node.input[2]].reshape(-1) * attrs.get("beta", 1.0) if len(node.input) > 2 else np.zeros(W.shape[0])
            layers.append(linear(W, np.broadcast_to(b, (W.shape[0],)).copy()))
        elif op == "MatMul":
            W = inits[node.input[1]].T
            pending = linear(W, np.zeros(W.shape[0]))
            layers.append(pending)
        elif op == "Add":
            other = node.input[1] if node.input[1] in inits else node.input[0]
            if pending is None or other not in inits:
                raise ConfigError(f"controller {name}: an Add node that is not a bias after MatMul is not supported")
            with torch.no_grad():
                pending.bias.copy_(torch.as_tensor(np.broadcast_to(inits[other].reshape(-1), pending.bias.shape)))
            pending = None
        elif op == "Relu":
            layers.append(nn.ReLU())
        elif op in ("Identity", "Flatten"):
            continue
        else:
            raise ConfigError(f"controller {name}: ONNX operator {op} is not supported (only Gemm, MatMul, Add, Relu)")
    if not layers:
        raise ConfigError(f"controller {name}: the ONNX graph in {path} has no layers")
    return nn.Sequential(*layers)
