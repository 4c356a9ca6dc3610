"""Feed-forward controllers held as float64 numpy typed layers (affine map + registered activation); read from
model files by nnltl.problem.model_files.

Evaluation and the ONNX / Keras readers use numpy only: torch is imported only to read or write
.pt/.pth files, to convert from or to an nn.Sequential, and in training.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from nnltl.errors import ConfigError
from nnltl.problem.activations import Activation, activation
from nnltl.problem.layers import Dense

if TYPE_CHECKING:
    from torch import nn

Layer = tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], bool]
"""(W, b, relu_after): one affine layer x -> W x + b, followed by a ReLU when relu_after (the ReLU-only form)."""

# torch module class name -> (activation name, {activation parameter: module attribute})
TORCH_ACTIVATIONS: dict[str, tuple[str, dict[str, str]]] = {
    "ReLU": ("relu", {}),
    "LeakyReLU": ("leaky_relu", {"alpha": "negative_slope"}),
    "Tanh": ("tanh", {}),
    "Sigmoid": ("sigmoid", {}),
    "Hardtanh": ("hardtanh", {"lo": "min_val", "hi": "max_val"}),
}

# ONNX activation operator -> registered activation (Clip: hardtanh with its limits), as written by save_onnx
ONNX_ACTIVATIONS = {"Relu": "relu", "LeakyRelu": "leaky_relu", "Tanh": "tanh", "Sigmoid": "sigmoid", "Clip": "hardtanh"}


@dataclass(frozen=True)
class SourceFile:
    """The file a controller was read from and the SHA-256 of the very bytes that were parsed."""

    path: str
    sha256: str


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class NNController:
    """A named feed-forward network x -> u: affine layers, each followed by a registered activation (identity: none),
    evaluated with numpy in float64."""

    def __init__(self, name: str, network: Sequence[Dense | Layer] | nn.Sequential):
        """network: a list of typed layers (Dense, any registered activation; consecutive affine layers allowed) or
        of (W, b, relu_after) tuples, or a torch nn.Sequential of Linear and ReLU / LeakyReLU / Tanh / Sigmoid /
        Hardtanh modules."""
        raw = list(network) if isinstance(network, (list, tuple)) else _layers_from_torch(name, network)
        if not raw:
            raise ConfigError(f"controller {name} has no Linear layer")
        layers: list[Dense] = []
        for k, layer in enumerate(raw, start=1):
            W, b, act = _typed(name, k, layer)
            W, b = _frozen(W), _frozen(b)
            if W.ndim != 2 or b.shape != (W.shape[0],):
                raise ConfigError(f"controller {name}: layer {k} has weight shape {W.shape} and bias shape {b.shape}")
            if layers and W.shape[1] != layers[-1].W.shape[0]:
                raise ConfigError(
                    f"controller {name}: layer {k} takes {W.shape[1]} inputs but layer {k - 1} gives {layers[-1].W.shape[0]}"
                )
            layers.append(Dense(W, b, act))
        self.name = name
        self._layers = tuple(layers)
        self.source: SourceFile | None = None  # set by load()

    @property
    def in_dim(self) -> int:
        return int(self._layers[0].W.shape[1])

    @property
    def out_dim(self) -> int:
        return int(self._layers[-1].W.shape[0])

    def affine_layers(self) -> list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], bool]]:
        """[(W, b, relu_after)] in float64 (read-only arrays) of a network of ReLU (or no) activations; ConfigError
        naming the activation otherwise (layers() holds every network)."""
        other = sorted({repr(layer.activation) for layer in self._layers} - {"relu()", "identity()"})
        if other:
            raise ConfigError(f"controller {self.name}: activation {', '.join(other)} has no (W, b, relu) form")
        return [(layer.W, layer.b, layer.activation.name == "relu") for layer in self._layers]

    def layers(self) -> list[Dense]:
        """The network as typed layers (nnltl.problem.layers): each affine layer with its activation."""
        return list(self._layers)

    def activations(self) -> list[str]:
        """The distinct non-identity activations of the network, by name (e.g. ['relu'], ['tanh'])."""
        return sorted({layer.activation.name for layer in self._layers if not layer.linear})

    def nonfinite(self) -> str:
        """'' when every weight and bias is finite, else which Linear layers hold NaN/Inf and how many."""
        return nonfinite_summary(self.layers())

    def weights_sha256(self) -> str:
        """SHA-256 (hex) of the network in a canonical form, the same whatever file format it was read from:
        per layer its shape, W and b as little-endian float64 in C order, and its activation (`r` for a ReLU, `l`
        for none, else `a` and its spec as sorted JSON)."""
        h = hashlib.sha256(b"nnltl-relu-net-v1")
        for layer in self._layers:
            h.update(np.asarray(layer.W.shape, dtype="<i8").tobytes())
            h.update(np.ascontiguousarray(layer.W, dtype="<f8").tobytes())
            h.update(np.ascontiguousarray(layer.b, dtype="<f8").tobytes())
            h.update(_activation_tag(layer.activation))
        return h.hexdigest()

    def fingerprint(self) -> str:
        """A short weights hash (the first 16 hex digits of weights_sha256), for caches and memos."""
        return self.weights_sha256()[:16]

    def __call__(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """u for each row of x (a single state is taken as one row); always 2-D, float64."""
        h = np.atleast_2d(np.asarray(x, dtype=np.float64))
        for layer in self._layers:
            h = layer.activation(h @ layer.W.T + layer.b)
        return h

    def to_torch(self) -> nn.Sequential:
        """The same network as a float64 torch nn.Sequential of Linear and activation modules (imports torch)."""
        import torch
        from torch import nn

        modules: list[nn.Module] = []
        for layer in self._layers:
            W, b = layer.W, layer.b
            linear = nn.Linear(W.shape[1], W.shape[0]).double()
            with torch.no_grad():
                linear.weight.copy_(torch.from_numpy(W.copy()))
                linear.bias.copy_(torch.from_numpy(b.copy()))
            modules.append(linear)
            if not layer.linear:
                modules.append(torch_activation(layer.activation))
        return nn.Sequential(*modules).eval()

    # ---- persistence -------------------------------------------------------------------------
    @classmethod
    def load(cls, name: str, path: str | Path) -> NNController:
        """Load from a controller model file: ONNX, Keras (.h5, .keras, or an architecture .json with its weights
        beside it) or torch (.pt/.pth) (nnltl.problem.model_files, docs/controller_files.md)."""
        from nnltl.problem.model_files import read_model_file

        layers, sha256 = read_model_file(name, Path(path))
        controller = cls(name, layers)
        bad = controller.nonfinite()
        if bad:
            raise ConfigError(f"controller {name}: {path} has non-finite weights or biases (NaN or Inf): {bad}")
        controller.source = SourceFile(str(path), sha256)
        return controller

    def save_torch(self, path: str | Path) -> None:
        """Write {'sizes', 'state_dict'} (a ReLU after every layer but the last), else the nn.Sequential itself."""
        import torch

        module = self.to_torch()
        names = [layer.activation.name for layer in self._layers]
        if names == ["relu"] * (len(names) - 1) + ["identity"]:
            sizes = [self.in_dim] + [layer.W.shape[0] for layer in self._layers]
            torch.save({"sizes": sizes, "state_dict": module.state_dict()}, Path(path))
        else:
            torch.save(module, Path(path))

    def save_onnx(self, path: str | Path) -> None:
        """Write an ONNX graph (opset 13) with float32 weights, input `x` [batch, n], output `u` [batch, m]."""
        import onnx

        onnx.save(self.onnx_model(np.float32), str(path))

    def onnx_model(self, dtype: type[np.floating[Any]]) -> Any:
        """The network as a checked ONNX model (opset 13) of Gemm and Relu / LeakyRelu / Tanh / Sigmoid / Clip
        nodes with weights of that dtype (float32 or float64), input `x` [batch, n], output `u` [batch, m]."""
        import onnx
        from onnx import TensorProto, helper, numpy_helper

        nodes, inits, current = [], [], "x"
        for k, layer in enumerate(self._layers):
            last = k == len(self._layers) - 1
            inits += [
                numpy_helper.from_array(layer.W.astype(dtype), f"W{k}"),
                numpy_helper.from_array(layer.b.astype(dtype), f"b{k}"),
            ]
            out = "u" if last and layer.linear else f"h{k}"
            nodes.append(helper.make_node("Gemm", [current, f"W{k}", f"b{k}"], [out], transB=1))
            current = out
            if not layer.linear:
                out = "u" if last else f"a{k}"
                node, extra = _onnx_activation(layer.activation, current, out, f"clip{k}", dtype)
                nodes.append(node)
                inits += extra
                current = out
        elem = TensorProto.DOUBLE if dtype == np.float64 else TensorProto.FLOAT
        graph = helper.make_graph(
            nodes,
            self.name,
            [helper.make_tensor_value_info("x", elem, ["batch", self.in_dim])],
            [helper.make_tensor_value_info("u", elem, ["batch", self.out_dim])],
            inits,
        )
        model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)], producer_name="nnltl")
        onnx.checker.check_model(model)
        return model


def _activation_tag(act: Activation) -> bytes:
    """What weights_sha256 records of a layer's activation (ReLU and none as before other activations existed)."""
    if act.name in ("relu", "identity"):
        return b"r" if act.name == "relu" else b"l"
    return b"a" + json.dumps(act.spec(), sort_keys=True).encode()


def torch_activation(act: Activation) -> nn.Module:
    """The torch module of a registered activation (ConfigError for one torch has no module for here)."""
    from torch import nn

    for cls_name, (name, attrs) in TORCH_ACTIVATIONS.items():
        if name == act.name:
            module: nn.Module = getattr(nn, cls_name)(**{attrs[k]: v for k, v in act.params.items()})
            return module
    raise ConfigError(f"activation {act.name} has no torch module")


def _onnx_activation(
    act: Activation, x: str, out: str, prefix: str, dtype: type[np.floating[Any]]
) -> tuple[Any, list[Any]]:
    """The ONNX node computing act(x) into out, and the initializers it needs (Clip's limits)."""
    from onnx import helper, numpy_helper

    if act.name == "leaky_relu":
        return helper.make_node("LeakyRelu", [x], [out], alpha=act.params["alpha"]), []
    if act.name == "hardtanh":
        limits = [
            numpy_helper.from_array(np.asarray(act.params[k], dtype=dtype), f"{prefix}_{k}") for k in ("lo", "hi")
        ]
        return helper.make_node("Clip", [x, f"{prefix}_lo", f"{prefix}_hi"], [out]), limits
    ops = {a: op for op, a in ONNX_ACTIVATIONS.items()}
    if act.name not in ops:
        raise ConfigError(f"activation {act.name} has no ONNX operator here")
    return helper.make_node(ops[act.name], [x], [out]), []


def nonfinite_summary(layers: Sequence[Dense]) -> str:
    """'' when every entry of every (W, b) is finite, else e.g. 'layer 1 (Linear 2 -> 8): 3 non-finite entries; ...'."""
    parts = []
    for k, layer in enumerate(layers, start=1):
        W, b = layer.W, layer.b
        count = int(np.size(W) - np.isfinite(W).sum() + np.size(b) - np.isfinite(b).sum())
        if count:
            parts.append(
                f"layer {k} (Linear {W.shape[1]} -> {W.shape[0]}): {count} non-finite entr{'y' if count == 1 else 'ies'}"
            )
    return "; ".join(parts)


def _typed(name: str, k: int, layer: Any) -> tuple[Any, Any, Activation]:
    """(W, b, activation) of a Dense layer or a (W, b, relu_after) tuple (ConfigError for anything else)."""
    if isinstance(layer, Dense):
        if not isinstance(layer.activation, Activation):
            raise ConfigError(f"controller {name}: layer {k} has activation {layer.activation!r}, not a registered one")
        return layer.W, layer.b, layer.activation
    if isinstance(layer, tuple) and len(layer) == 3:
        return layer[0], layer[1], activation("relu" if layer[2] else "identity")
    raise ConfigError(f"controller {name}: layer {k} is a {type(layer).__name__}, not a Dense or (W, b, relu) layer")


def relu_mlp(sizes: list[int]) -> nn.Sequential:
    """Torch Linear/ReLU network with the given layer sizes [in, hidden..., out] (no ReLU after the last)."""
    from torch import nn

    layers: list[nn.Module] = []
    for k in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[k], sizes[k + 1]))
        if k < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def _frozen(a: Any) -> npt.NDArray[np.float64]:
    """A read-only C-contiguous float64 copy."""
    out = np.array(a, dtype=np.float64, order="C")
    out.flags.writeable = False
    return out


def add_activation(layers: list[Dense], act: Activation, name: str, where: str) -> None:
    """Put act after the last layer: as its activation when it has none, nothing when it is the same idempotent
    one (a second ReLU in a row changes nothing), else after an identity affine layer."""
    if not layers:
        raise ConfigError(
            f"controller {name}: an activation ({act.name}) before the first affine layer is not supported ({where})"
        )
    last = layers[-1]
    if last.linear:
        layers[-1] = Dense(last.W, last.b, act)
    elif not (last.activation == act and act.idempotent):
        h = last.W.shape[0]
        layers.append(Dense(np.eye(h), np.zeros(h), act))


def _layers_from_torch(name: str, module: Any) -> list[Dense]:
    """The typed layers of an nn.Sequential of Linear and activation (TORCH_ACTIVATIONS) modules."""
    from torch import nn

    if not isinstance(module, nn.Sequential):
        raise ConfigError(
            f"controller {name}: expected a list of Dense or (W, b, relu) layers or an nn.Sequential, got {type(module).__name__}"
        )
    layers: list[Dense] = []
    for layer in module:
        kind = type(layer).__name__
        if isinstance(layer, nn.Linear):
            W = layer.weight.detach().cpu().double().numpy()
            b = layer.bias.detach().cpu().double().numpy() if layer.bias is not None else np.zeros(W.shape[0])
            layers.append(Dense(W, b, activation("identity")))
        elif kind in TORCH_ACTIVATIONS and type(layer) is getattr(nn, kind):
            act_name, attrs = TORCH_ACTIVATIONS[kind]
            act = activation(act_name, **{k: float(getattr(layer, attr)) for k, attr in attrs.items()})
            add_activation(layers, act, name, "torch")
        else:
            raise ConfigError(
                f"controller {name}: only Linear and {', '.join(TORCH_ACTIVATIONS)} layers are supported, found {kind}"
            )
    return layers
