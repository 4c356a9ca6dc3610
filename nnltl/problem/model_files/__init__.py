"""Controller model files: which reader takes which file, and the Dense layers it reads (docs/controller_files.md).

Every reader works on the bytes read once here, so the recorded SHA-256 is of exactly what was parsed (for a
Keras architecture JSON: of the JSON's bytes followed by its weights file's).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from nnltl.errors import ConfigError
from nnltl.problem.layers import Dense

SUFFIXES = (".onnx", ".h5", ".keras", ".json", ".pt", ".pth")
READERS = {
    ".onnx": "nnltl.problem.model_files.onnx_file",
    ".h5": "h5py",
    ".keras": "h5py",
    ".json": "h5py",
    ".pt": "torch",
    ".pth": "torch",
}  # the module each file type is read with (imported ahead of a run by nnltl.config.stages.preload_stages)


def _read(name: str, path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"controller {name}: cannot read {path}: {exc.strerror or exc}") from None


def read_model_file(name: str, path: Path) -> tuple[list[Dense], str]:
    """The layers of controller `name`'s file and the SHA-256 (hex) of the bytes parsed."""
    if not path.is_file():
        raise ConfigError(f"controller {name}: file not found: {path}")
    if path.suffix not in SUFFIXES:
        raise ConfigError(f"controller {name}: unknown file type {path.suffix!r} (use {', '.join(SUFFIXES)})")
    data = _read(name, path)
    digest = hashlib.sha256(data)
    if path.suffix == ".onnx":
        from nnltl.problem.model_files.onnx_file import read_onnx

        layers = read_onnx(data, path, name)
    elif path.suffix in (".h5", ".keras", ".json"):
        from nnltl.problem.model_files import keras_file

        if path.suffix == ".h5":
            layers = keras_file.read_keras_h5(data, path, name)
        elif path.suffix == ".keras":
            layers = keras_file.read_keras_zip(data, path, name)
        else:
            weights = _read(name, keras_file.weights_beside(path, name))
            digest.update(weights)
            layers = keras_file.read_keras_json(data, weights, path, name)
    else:
        from nnltl.problem.model_files.torch_file import read_torch

        layers = read_torch(data, path, name)
    return layers, digest.hexdigest()
