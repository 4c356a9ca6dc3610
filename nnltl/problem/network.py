"""Feed-forward ReLU controllers held as float64 numpy affine layers; read from model files by
nnltl.problem.model_files.

Evaluation and the ONNX / Keras readers use numpy only: torch is imported only to read or write
.pt/.pth files, to convert from or to an nn.Sequential, and in training.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from nnltl.errors import ConfigError
from nnltl.problem.layers import Dense

if TYPE_CHECKING:
    from torch import nn

Layer = tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], bool]
"""(W, b, relu_after): one affine layer x -> W x + b, followed by a ReLU when relu_after."""


@dataclass(frozen=True)
class SourceFile:
    """The file a controller was read from and the SHA-256 of the very bytes that were parsed."""

    path: str
    sha256: str


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class NNController:
    """A named ReLU network x -> u: alternating affine layers and ReLUs, evaluated with numpy in float64."""

    def __init__(self, name: str, network: Sequence[Layer] | nn.Sequential):
        """network: a list of (W, b, relu_after) layers or of typed layers (Dense, relu or identity), or a torch
        nn.Sequential of Linear and ReLU layers."""
        raw = list(network) if isinstance(network, (list, tuple)) else _layers_from_torch(name, network)
        raw = [_untyped(name, layer) if isinstance(layer, Dense) else layer for layer in raw]
        if not raw:
            raise ConfigError(f"controller {name} has no Linear layer")
        layers: list[Layer] = []
        for k, (W, b, relu) in enumerate(raw, start=1):
            W, b = _frozen(W), _frozen(b)
            if W.ndim != 2 or b.shape != (W.shape[0],):
                raise ConfigError(f"controller {name}: layer {k} has weight shape {W.shape} and bias shape {b.shape}")
            if layers and W.shape[1] != layers[-1][0].shape[0]:
                raise ConfigError(
                    f"controller {name}: layer {k} takes {W.shape[1]} inputs but layer {k - 1} gives {layers[-1][0].shape[0]}"
                )
            layers.append((W, b, bool(relu)))
        self.name = name
        self._layers = tuple(layers)
        self.source: SourceFile | None = None  # set by load()

    @property
    def in_dim(self) -> int:
        return int(self._layers[0][0].shape[1])

    @property
    def out_dim(self) -> int:
        return int(self._layers[-1][0].shape[0])

    def affine_layers(self) -> list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], bool]]:
        """[(W, b, relu_after)] in float64 (read-only arrays): x -> W_k (... relu(W_1 x + b_1) ...) + b_k."""
        return list(self._layers)

    def layers(self) -> list[Dense]:
        """The network as typed layers (nnltl.problem.layers): each affine layer with its activation (relu or identity)."""
        return [Dense.of(W, b, "relu" if relu else "identity") for W, b, relu in self._layers]

    def nonfinite(self) -> str:
        """'' when every weight and bias is finite, else which Linear layers hold NaN/Inf and how many."""
        return nonfinite_summary(self.affine_layers())

    def weights_sha256(self) -> str:
        """SHA-256 (hex) of the network in a canonical form, the same whatever file format it was read from:
        per layer its shape, W and b as little-endian float64 in C order, and whether a ReLU follows."""
        h = hashlib.sha256(b"nnltl-relu-net-v1")
        for W, b, relu in self._layers:
            h.update(np.asarray(W.shape, dtype="<i8").tobytes())
            h.update(np.ascontiguousarray(W, dtype="<f8").tobytes())
            h.update(np.ascontiguousarray(b, dtype="<f8").tobytes())
            h.update(b"r" if relu else b"l")
        return h.hexdigest()

    def fingerprint(self) -> str:
        """A short weights hash (the first 16 hex digits of weights_sha256), for caches and memos."""
        return self.weights_sha256()[:16]

    def __call__(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """u for each row of x (a single state is taken as one row); always 2-D, float64."""
        h = np.atleast_2d(np.asarray(x, dtype=np.float64))
        for W, b, relu in self._layers:
            h = h @ W.T + b
            if relu:
                np.maximum(h, 0.0, out=h)
        return h

    def to_torch(self) -> nn.Sequential:
        """The same network as a float64 torch nn.Sequential of Linear and ReLU layers (imports torch)."""
        import torch
        from torch import nn

        modules: list[nn.Module] = []
        for W, b, relu in self._layers:
            linear = nn.Linear(W.shape[1], W.shape[0]).double()
            with torch.no_grad():
                linear.weight.copy_(torch.from_numpy(W.copy()))
                linear.bias.copy_(torch.from_numpy(b.copy()))
            modules.append(linear)
            if relu:
                modules.append(nn.ReLU())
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
        relus = [relu for _, _, relu in self._layers]
        if relus == [True] * (len(relus) - 1) + [False]:
            sizes = [self.in_dim] + [W.shape[0] for W, _, _ in self._layers]
            torch.save({"sizes": sizes, "state_dict": module.state_dict()}, Path(path))
        else:
            torch.save(module, Path(path))

    def save_onnx(self, path: str | Path) -> None:
        """Write a Gemm/Relu ONNX graph (opset 13), input `x` [batch, n], output `u` [batch, m]."""
        import onnx
        from onnx import TensorProto, helper, numpy_helper

        nodes, inits = [], []
        current = "x"
        layers = self.affine_layers()
        for k, (W, b, relu) in enumerate(layers):
            inits += [
                numpy_helper.from_array(W.astype(np.float32), f"W{k}"),
                numpy_helper.from_array(b.astype(np.float32), f"b{k}"),
            ]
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


def nonfinite_summary(layers: list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], bool]]) -> str:
    """'' when every entry of every (W, b) is finite, else e.g. 'layer 1 (Linear 2 -> 8): 3 non-finite entries; ...'."""
    parts = []
    for k, (W, b, _) in enumerate(layers, start=1):
        count = int(np.size(W) - np.isfinite(W).sum() + np.size(b) - np.isfinite(b).sum())
        if count:
            parts.append(
                f"layer {k} (Linear {W.shape[1]} -> {W.shape[0]}): {count} non-finite entr{'y' if count == 1 else 'ies'}"
            )
    return "; ".join(parts)


def _untyped(name: str, layer: Dense) -> Layer:
    """(W, b, relu_after) of a typed layer; a controller holds ReLU (or no) activations only."""
    if layer.activation.name not in ("relu", "identity"):
        raise ConfigError(
            f"controller {name}: activation {layer.activation.name} is not supported by controllers (relu or none)"
        )
    return layer.W, layer.b, layer.activation.name == "relu"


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


def _add_relu(layers: list[Layer], name: str, where: str) -> None:
    """Mark a ReLU after the last affine layer (a second ReLU in a row changes nothing)."""
    if not layers:
        raise ConfigError(f"controller {name}: a ReLU before the first affine layer is not supported ({where})")
    W, b, _ = layers[-1]
    layers[-1] = (W, b, True)


def _layers_from_torch(name: str, module: Any) -> list[Layer]:
    """The affine layers of an nn.Sequential of Linear and ReLU layers."""
    from torch import nn

    if not isinstance(module, nn.Sequential):
        raise ConfigError(
            f"controller {name}: expected a list of (W, b, relu) layers or an nn.Sequential, got {type(module).__name__}"
        )
    layers: list[Layer] = []
    for layer in module:
        if isinstance(layer, nn.Linear):
            W = layer.weight.detach().cpu().double().numpy()
            b = layer.bias.detach().cpu().double().numpy() if layer.bias is not None else np.zeros(W.shape[0])
            layers.append((W, b, False))
        elif isinstance(layer, nn.ReLU):
            _add_relu(layers, name, "torch")
        else:
            raise ConfigError(
                f"controller {name}: only Linear and ReLU layers are supported, found {type(layer).__name__}"
            )
    return layers
