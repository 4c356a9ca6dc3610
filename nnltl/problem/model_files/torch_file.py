"""torch controllers (.pt/.pth): an nn.Sequential saved whole, a state dict with its activation named beside it,
or a TorchScript module (scripted or traced) of an nn.Sequential.

Nothing in the file is run: pickles are read with torch's weights-only unpickler (tensors, containers and the
stock layer classes allowed here), a TorchScript archive's module tree with a restricted unpickler that only
records class names and tensors; its code is never compiled or called. The layer types come from the class
names of torch.nn (Sequential, Linear and the activations of MODULES); the parameters of LeakyReLU and Hardtanh,
which TorchScript keeps in code, are read from the one call of that module's forward.
"""

from __future__ import annotations

import io
import pickle
import re
import warnings
import zipfile
from collections import OrderedDict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from nnltl.errors import ConfigError, import_torch
from nnltl.problem.activations import activation
from nnltl.problem.layers import Dense

MODULES = ("Linear", "ReLU", "LeakyReLU", "Tanh", "Sigmoid", "Hardtanh", "Identity")
STATE_DICT_HINT = "torch.save({'state_dict': model.state_dict(), 'activation': 'relu'}, path)"
_STORAGES = {"FloatStorage": "<f4", "DoubleStorage": "<f8", "HalfStorage": "<f2"}
_NUMBER = r"([-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:e[-+]?[0-9]+)?)"
_MANGLE = re.compile(r"\.___torch_mangle_\d+")


def read_torch(data: bytes, path: Path, name: str) -> list[Dense]:
    """The layers of a .pt/.pth file (ConfigError, one line, for what it cannot take)."""
    torch = import_torch(f"controller {name} ({path.name}, a torch file)")
    where = f"controller {name}: {path}"
    if _is_torchscript(data):
        return _from_torchscript(data, where)
    from torch import nn

    advice = "refused, a controller file must not run code; save a state_dict or an nn.Sequential of stock layers"
    allowed = [nn.Sequential, *(getattr(nn, m) for m in MODULES)]
    try:
        with torch.serialization.safe_globals(allowed), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            obj = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        found = re.search(r"GLOBAL (\S+)", str(exc))
        calls = f" (it calls {found.group(1)})" if found else ""
        raise ConfigError(f"{where} is not a weights-only torch file{calls}: {advice}") from None
    except Exception as exc:  # noqa: BLE001 - zip and format errors of every kind
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(f"{where}: cannot read torch file: {first}") from None
    if isinstance(obj, nn.Sequential):
        return _sequential([(type(m).__name__, _module_params(m)) for m in obj], where)
    if isinstance(obj, Mapping) and "state_dict" in obj:
        return _from_state_dict(obj, where)
    if isinstance(obj, Mapping) and all(isinstance(k, str) for k in obj):
        raise ConfigError(
            f"{where} is a bare state dict, which does not name its activation: save it as {STATE_DICT_HINT}"
        )
    raise ConfigError(f"{where} holds a {type(obj).__name__}, not an nn.Sequential or {{'state_dict', 'activation'}}")


def _module_params(module: Any) -> dict[str, Any]:
    """What a layer of an nn.Sequential needs: its weights, or an activation's parameters."""
    if type(module).__name__ == "Linear":
        W = module.weight.detach().cpu().double().numpy()
        b = module.bias.detach().cpu().double().numpy() if module.bias is not None else np.zeros(W.shape[0])
        return {"W": W, "b": b}
    return {k: getattr(module, k) for k in ("negative_slope", "min_val", "max_val") if hasattr(module, k)}


def _activation(kind: str, params: dict[str, Any], where: str) -> Any:
    if kind == "ReLU":
        return activation("relu")
    if kind == "Tanh":
        return activation("tanh")
    if kind == "Sigmoid":
        return activation("sigmoid")
    if kind == "LeakyReLU":
        return activation("leaky_relu", alpha=float(params["negative_slope"]))
    if kind == "Hardtanh":
        return activation("hardtanh", lo=float(params["min_val"]), hi=float(params["max_val"]))
    raise ConfigError(f"{where}: torch layer {kind} is not supported (supported: Sequential of {', '.join(MODULES)})")


def _sequential(modules: list[tuple[str, dict[str, Any]]], where: str) -> list[Dense]:
    """Dense layers of an nn.Sequential given as (class name, parameters); an activation with no Linear before it
    acts on the identity map."""
    layers: list[Dense] = []
    W: np.ndarray | None = None
    b: np.ndarray | None = None
    for kind, params in modules:
        if kind == "Identity":
            continue
        if kind == "Linear":
            if W is not None and b is not None:
                layers.append(Dense(W, b, activation("identity")))
            W, b = np.asarray(params["W"], dtype=np.float64), np.asarray(params["b"], dtype=np.float64)
            continue
        act = _activation(kind, params, where)
        if W is None or b is None:
            if not layers:
                raise ConfigError(f"{where}: an activation before the first Linear layer is not supported")
            n = layers[-1].W.shape[0]
            W, b = np.eye(n), np.zeros(n)
        layers.append(Dense(W, b, act))
        W = b = None
    if W is not None and b is not None:
        layers.append(Dense(W, b, activation("identity")))
    if not layers:
        raise ConfigError(f"{where}: no Linear layer")
    return layers


def _from_state_dict(obj: Mapping[str, Any], where: str) -> list[Dense]:
    """{'state_dict': the Linear layers' weights ("<k>.weight", "<k>.bias", in order), 'activation': after every
    layer but the last (default relu), 'output_activation': after the last (default identity), 'sizes': optional,
    checked}."""
    state = obj["state_dict"]
    names = list(dict.fromkeys(key.rsplit(".", 1)[0] for key in state))
    hidden, output = str(obj.get("activation", "relu")), str(obj.get("output_activation", "identity"))
    layers = []
    for k, prefix in enumerate(names):
        if f"{prefix}.weight" not in state or set(state) & {f"{prefix}.{p}" for p in ("running_mean", "weight_orig")}:
            raise ConfigError(f"{where}: state dict entry {prefix!r} is not a Linear layer (weight and bias)")
        W = state[f"{prefix}.weight"].detach().cpu().double().numpy()
        bias = state.get(f"{prefix}.bias")
        b = bias.detach().cpu().double().numpy() if bias is not None else np.zeros(W.shape[0])
        layers.append(Dense(W, b, activation(output if k == len(names) - 1 else hidden)))
    sizes = obj.get("sizes")
    if sizes is not None and list(sizes) != [layers[0].W.shape[1], *(layer.W.shape[0] for layer in layers)]:
        raise ConfigError(f"{where}: 'sizes' {list(sizes)} does not match the state dict's weight shapes")
    if not layers:
        raise ConfigError(f"{where}: the state dict holds no Linear layer")
    return layers


def _is_torchscript(data: bytes) -> bool:
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            return any(n.endswith("/constants.pkl") for n in z.namelist())
    except zipfile.BadZipFile:
        return False


class _Module:
    """A TorchScript module as its pickle holds it: its class (module path and name) and attributes."""

    qualified = ""
    state: dict[str, Any] = {}  # noqa: RUF012 - replaced per object by __setstate__

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.state = state


class _ScriptUnpickler(pickle.Unpickler):
    """Only module records, tensors (read into numpy) and OrderedDict: any other global is refused."""

    def __init__(self, file: io.BytesIO, archive: zipfile.ZipFile, root: str):
        super().__init__(file)
        self.archive, self.root = archive, root

    def find_class(self, module: str, name: str) -> Any:
        if module.startswith("__torch__."):
            return type(name, (_Module,), {"qualified": f"{module}.{name}"})
        if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
            return _rebuild_tensor
        if (module, name) == ("collections", "OrderedDict"):
            return OrderedDict
        if module == "torch" and name in _STORAGES:
            return name
        raise pickle.UnpicklingError(f"GLOBAL {module}.{name}")

    def persistent_load(self, pid: Any) -> np.ndarray:
        _, storage, key, _, _ = pid
        return np.frombuffer(self.archive.read(f"{self.root}/data/{key}"), dtype=_STORAGES[storage])


def _rebuild_tensor(storage: np.ndarray, offset: int, size: tuple[int, ...], stride: tuple[int, ...], *_: Any) -> Any:
    flat = storage[offset:]
    return np.lib.stride_tricks.as_strided(flat, size, [s * flat.itemsize for s in stride]).astype(np.float64)


def _from_torchscript(data: bytes, where: str) -> list[Dense]:
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            root = archive.namelist()[0].split("/")[0]
            top = _ScriptUnpickler(io.BytesIO(archive.read(f"{root}/data.pkl")), archive, root).load()
            code = {n: archive.read(n).decode("utf8") for n in archive.namelist() if n.endswith(".py")}
    except (pickle.UnpicklingError, KeyError, ValueError, TypeError) as exc:
        raise ConfigError(f"{where}: cannot read the TorchScript archive ({exc})") from None
    top_class = _MANGLE.sub("", top.qualified) if isinstance(top, _Module) else ""
    if top_class != "__torch__.torch.nn.modules.container.Sequential":
        kind = top_class.removeprefix("__torch__.") if isinstance(top, _Module) else type(top).__name__
        raise ConfigError(f"{where}: the TorchScript module is a {kind}; only a torch.nn.Sequential is supported")
    children = [v for k, v in top.state.items() if isinstance(v, _Module)]
    modules = []
    for child in children:
        module_path, kind = child.qualified.rsplit(".", 1)
        if not re.fullmatch(r"__torch__\.torch\.nn\.modules\.\w+(\.___torch_mangle_\d+)?", module_path):
            raise ConfigError(f"{where}: TorchScript layer {child.qualified} is not a torch.nn layer")
        params: dict[str, Any] = {}
        if kind == "Linear":
            W = child.state["weight"]
            b = child.state.get("bias")
            params = {"W": W, "b": b if b is not None else np.zeros(W.shape[0])}
        elif kind in ("LeakyReLU", "Hardtanh"):
            params = _script_params(kind, code, module_path, root, where)
        modules.append((kind, params))
    return _sequential(modules, where)


def _script_params(kind: str, code: dict[str, str], module_path: str, root: str, where: str) -> dict[str, float]:
    """negative_slope or (min_val, max_val) of a LeakyReLU/Hardtanh, from the one call in its class's forward:
    `torch.leaky_relu(x, a)` as traced, or `_0(x, a, False, )` with `_0 = __torch__.torch.nn.functional.leaky_relu`
    as scripted (likewise hardtanh with two numbers)."""
    source = code.get(f"{root}/code/{module_path.replace('.', '/')}.py", "")
    block = re.search(rf"^class {kind}\(Module\):\n((?:  .*\n?)*)", source, re.MULTILINE)
    body = block.group(1) if block else ""
    function = "leaky_relu" if kind == "LeakyReLU" else "hardtanh"
    aliases = re.findall(rf"(\w+) = __torch__\.torch\.nn\.functional\.{function}$", body, re.MULTILINE)
    callee = "|".join([rf"torch\.{function}", *map(re.escape, aliases)])
    numbers = 1 if kind == "LeakyReLU" else 2
    calls = re.findall(rf"(?<![\w.])(?:{callee})\(\w+, {', '.join([_NUMBER] * numbers)}[,)]", body)
    if len(calls) != 1:
        raise ConfigError(f"{where}: cannot read the parameters of TorchScript layer {kind} from its code")
    values = [float(v) for v in np.atleast_1d(calls[0])]
    if kind == "LeakyReLU":
        return {"negative_slope": values[0]}
    return {"min_val": values[0], "max_val": values[1]}
