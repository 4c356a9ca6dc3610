"""Keras controllers, read with h5py and json (no Keras, no TensorFlow): a Sequential of Dense and activation
layers, from

- a whole model in HDF5 (`model.save("m.h5")`, Keras 2 or Keras 3's legacy format): the `model_config`
  attribute and the `model_weights` group;
- a whole model in a `.keras` zip (Keras 3): `config.json` and `model.weights.h5` (`layers/<layer>/vars/<k>`);
- an architecture JSON (`model.to_json()`) with its weights-only HDF5 beside it, named like the JSON with `.h5`
  (`save_weights` of Keras 2, layer groups at the root) or `.weights.h5` (Keras 3's `save_weights`).

Activations (of a Dense layer, or an Activation / ReLU / LeakyReLU layer): relu, linear, tanh, sigmoid,
leaky_relu, hard_sigmoid (Keras 2: clip(0.2 x + 0.5, 0, 1); Keras 3: clip(x / 6 + 0.5, 0, 1)).
InputLayer, Flatten and Dropout (inactive at inference) pass the features on.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from nnltl.errors import ConfigError
from nnltl.problem.activations import activation
from nnltl.problem.layers import Dense

ACTIVATIONS = ("relu", "linear", "tanh", "sigmoid", "leaky_relu", "hard_sigmoid")
NO_OPS = ("InputLayer", "Flatten", "Dropout")
LAYERS = ("Dense", "Activation", "ReLU", "LeakyReLU", *NO_OPS)


def weights_beside(json_path: Path, name: str) -> Path:
    """The weights file of an architecture JSON: <stem>.h5 (Keras 2's save_weights) or <stem>.weights.h5 (Keras 3's);
    ConfigError when neither or both exist."""
    found = [p for p in (json_path.with_suffix(".h5"), json_path.with_suffix(".weights.h5")) if p.is_file()]
    if len(found) != 1:
        what = "neither" if not found else "both"
        raise ConfigError(
            f"controller {name}: the weights of the Keras model JSON {json_path} are read from {json_path.with_suffix('.h5').name} or "
            f"{json_path.with_suffix('.weights.h5').name} beside it; {what} found"
        )
    return found[0]


def read_keras_h5(data: bytes, path: Path, name: str) -> list[Dense]:
    """A whole model saved to HDF5; a weights-only file is refused (name its JSON instead)."""
    where = f"controller {name}: {path}"
    with _h5(data, where) as f:
        raw = f.attrs.get("model_config")
        if raw is None or "model_weights" not in f:
            raise ConfigError(
                f"{where} has no model_config and model_weights (a weights-only file?): name the model's "
                "architecture JSON (model.to_json()) in the config, with this file beside it, or save the whole model"
            )
        config = json.loads(raw.decode("utf8") if isinstance(raw, bytes) else str(raw))
        return _layers(config, _Keras2Weights(f["model_weights"]), _major(f.attrs.get("keras_version")), where)


def read_keras_zip(data: bytes, path: Path, name: str) -> list[Dense]:
    """A `.keras` zip: config.json, metadata.json and model.weights.h5."""
    where = f"controller {name}: {path}"
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            config = json.loads(z.read("config.json"))
            meta = json.loads(z.read("metadata.json")) if "metadata.json" in z.namelist() else {}
            weights = z.read("model.weights.h5")
    except (zipfile.BadZipFile, KeyError, ValueError) as exc:
        raise ConfigError(f"{where}: not a Keras .keras archive ({exc})") from None
    with _h5(weights, where) as f:
        return _layers(config, _Keras3Weights(f), _major(meta.get("keras_version", "3")), where)


def read_keras_json(data: bytes, weights: bytes, path: Path, name: str) -> list[Dense]:
    """An architecture JSON (model.to_json()) and the weights-only HDF5 beside it."""
    where = f"controller {name}: {path}"
    try:
        config = json.loads(data)
    except ValueError as exc:
        raise ConfigError(f"{where}: not a JSON file ({exc})") from None
    if not isinstance(config, dict) or "class_name" not in config:
        raise ConfigError(f"{where}: not a Keras model JSON (model.to_json()): no class_name")
    with _h5(weights, where) as f:
        store: _Weights = _Keras3Weights(f) if "layers" in f and "layer_names" not in f.attrs else _Keras2Weights(f)
        version = (
            config.get("keras_version")
            or f.attrs.get("keras_version")
            or ("3" if isinstance(store, _Keras3Weights) else "2")
        )
        return _layers(config, store, _major(version), where)


def _h5(data: bytes, where: str) -> Any:
    import h5py

    try:
        return h5py.File(io.BytesIO(data), "r")
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read HDF5 file: {exc}") from None


def _major(version: Any) -> int:
    text = version.decode("utf8") if isinstance(version, bytes) else str(version or "2")
    return int(text.split(".")[0]) if text.split(".")[0].isdigit() else 2


class _Weights:
    def dense(self, layer: str, index: int, use_bias: bool, where: str) -> tuple[np.ndarray, np.ndarray | None]:
        """(kernel [in, out], bias or None) of a Dense layer."""
        raise NotImplementedError


class _Keras2Weights(_Weights):
    """Keras 2 layout: <root>/<layer> with a weight_names attribute naming its datasets (<layer>/kernel:0, ...)."""

    def __init__(self, root: Any):
        self.root = root

    def dense(self, layer: str, index: int, use_bias: bool, where: str) -> tuple[np.ndarray, np.ndarray | None]:
        if layer not in self.root:
            raise ConfigError(f"{where} has no weights for Dense layer {layer!r}")
        group = self.root[layer]
        names = _h5_strings(group, "weight_names")
        found = {n.split("/")[-1].split(":")[0]: np.asarray(group[n], dtype=np.float64) for n in names}
        return _checked(found.get("kernel"), found.get("bias"), set(found) - {"kernel", "bias"}, use_bias, layer, where)


class _Keras3Weights(_Weights):
    """Keras 3 layout: layers/<name>/vars/0 (kernel), vars/1 (bias), the k-th Dense layer (from 0) named dense_k
    (dense for the first) whatever its configured name (Keras 3 names a model's layers by class and count)."""

    def __init__(self, root: Any):
        self.root = root

    def dense(self, layer: str, index: int, use_bias: bool, where: str) -> tuple[np.ndarray, np.ndarray | None]:
        key = f"layers/{'dense' if index == 0 else f'dense_{index}'}/vars"
        if key not in self.root:
            raise ConfigError(f"{where} has no weights for Dense layer {layer!r}")
        group = self.root[key]
        values = [np.asarray(group[str(k)], dtype=np.float64) for k in range(len(group))]
        extra = {f"vars/{k}" for k in range(2 if use_bias else 1, len(values))}
        kernel = values[0] if values else None
        bias = values[1] if use_bias and len(values) > 1 else None
        return _checked(kernel, bias, extra, use_bias, layer, where)


def _checked(
    kernel: np.ndarray | None, bias: np.ndarray | None, extra: set[str], use_bias: bool, layer: str, where: str
) -> tuple[np.ndarray, np.ndarray | None]:
    if kernel is None or kernel.ndim != 2 or extra or (use_bias and (bias is None or bias.shape != kernel.shape[1:])):
        expected = "a 2-D kernel and a bias" if use_bias else "a 2-D kernel"
        raise ConfigError(f"{where}: Dense layer {layer!r} should hold {expected} and nothing else")
    return kernel, bias


def _h5_strings(group: Any, key: str) -> list[str]:
    """A Keras string-list attribute, also when Keras split it into key0, key1, ... (large models)."""
    if key in group.attrs:
        chunks = [group.attrs[key]]
    else:
        chunks, k = [], 0
        while f"{key}{k}" in group.attrs:
            chunks.append(group.attrs[f"{key}{k}"])
            k += 1
    return [s.decode("utf8") if isinstance(s, bytes) else str(s) for chunk in chunks for s in np.atleast_1d(chunk)]


def _layers(config: dict[str, Any], weights: _Weights, major: int, where: str) -> list[Dense]:
    """The Dense layers of a Sequential model config (Keras 2's {"config": {"layers": [...]}}, older Keras 2's
    {"config": [...]}, Keras 3's with "module" keys)."""
    if config.get("class_name") != "Sequential":
        raise ConfigError(f"{where} holds a Keras {config.get('class_name')} model; only Sequential is supported")
    inner = config.get("config")
    specs = inner if isinstance(inner, list) else (inner or {}).get("layers", [])
    layers: list[Dense] = []
    dense_count = 0
    pending: tuple[np.ndarray, np.ndarray] | None = None  # the affine map of a Dense whose activation is not known yet
    for spec in specs:
        kind, cfg = spec.get("class_name"), spec.get("config", {})
        label = f"Keras layer {kind} ({cfg.get('name')!r})"
        if kind in NO_OPS:
            continue
        if kind == "Dense":
            if pending is not None:
                layers.append(Dense(*pending, activation("identity")))
            kernel, bias = weights.dense(str(cfg.get("name")), dense_count, bool(cfg.get("use_bias", True)), where)
            dense_count += 1
            pending = (kernel.T, bias if bias is not None else np.zeros(kernel.shape[1]))
            act = _activation(_name(cfg.get("activation", "linear")), {}, major, label, where)
        elif kind == "Activation":
            act = _activation(_name(cfg.get("activation")), {}, major, label, where)
        elif kind in ("ReLU", "LeakyReLU"):
            act = _relu_layer(kind, cfg, label, where)
        else:
            raise ConfigError(f"{where}: {label} is not supported (supported: {', '.join(LAYERS)})")
        if act is None:
            continue
        if pending is None:
            if not layers:
                raise ConfigError(f"{where}: {label}: an activation before the first Dense layer is not supported")
            n = layers[-1].W.shape[0]
            pending = (np.eye(n), np.zeros(n))
        if act[0] == "hard_sigmoid":  # clip(slope x + 1/2, 0, 1): the affine part folded into the layer
            slope = act[1]["slope"]
            pending = (slope * pending[0], slope * pending[1] + 0.5)
            act = ("hardtanh", {"lo": 0.0, "hi": 1.0})
        layers.append(Dense(*pending, activation(act[0], **act[1])))
        pending = None
    if pending is not None:
        layers.append(Dense(*pending, activation("identity")))
    if not layers:
        raise ConfigError(f"{where}: the Keras model has no Dense layer")
    return layers


def _name(act: Any) -> Any:
    """An activation as Keras 3 may serialise it ({"class_name": "function", "config": "relu", ...}) or by name."""
    if isinstance(act, dict):
        return act.get("config") if isinstance(act.get("config"), str) else act.get("class_name")
    return act


def _activation(
    act: Any, params: dict[str, Any], major: int, label: str, where: str
) -> tuple[str, dict[str, float]] | None:
    """(registry name, parameters), None for linear."""
    if act == "linear":
        return None
    if act in ("relu", "tanh", "sigmoid"):
        return str(act), {}
    if act == "leaky_relu":  # the function's default negative slope (Keras 3 and tf.nn)
        return "leaky_relu", {"alpha": 0.2}
    if act == "hard_sigmoid":
        return "hard_sigmoid", {"slope": 0.2 if major < 3 else 1 / 6}
    raise ConfigError(f"{where}: {label} has activation {act!r}; supported: {', '.join(ACTIVATIONS)}")


def _relu_layer(kind: str, cfg: dict[str, Any], label: str, where: str) -> tuple[str, dict[str, float]]:
    """A ReLU layer (max_value: clipped; negative_slope: leaky) or a LeakyReLU layer (Keras 2 alpha, Keras 3
    negative_slope, default 0.3)."""
    if kind == "LeakyReLU":
        return "leaky_relu", {"alpha": float(cfg.get("negative_slope", cfg.get("alpha", 0.3)))}
    top, slope, threshold = (
        cfg.get("max_value"),
        float(cfg.get("negative_slope") or 0.0),
        float(cfg.get("threshold") or 0.0),
    )
    if threshold != 0.0 or (top is not None and slope != 0.0):
        raise ConfigError(f"{where}: {label} with a threshold, or max_value with negative_slope, is not supported")
    if top is not None:
        return "hardtanh", {"lo": 0.0, "hi": float(top)}
    return ("leaky_relu", {"alpha": slope}) if slope else ("relu", {})
