"""Keras controllers against Keras' own forward pass (Keras 3 on its torch backend: no TensorFlow), on files Keras
writes: a .keras zip, a whole-model .h5, and nfl_veripy's pair, model.json (model.to_json()) with the weights-only
model.h5 beside it in Keras 2's layout (layer groups with weight_names, as Keras 2.3-2.8 wrote nfl_veripy's
controllers; Keras 3 writes that layout with its legacy HDF5 writer) or Keras 3's model.weights.h5."""

import os
import sys

import numpy as np
import pytest

os.environ.setdefault("KERAS_BACKEND", "torch")
keras = pytest.importorskip("keras")
# Keras imports absl, whose logging handler keeps the sys.stderr of its import (here pytest's capture stream) and
# closes it when a later logging.config.dictConfig (Hydra's, in other tests of this process) shuts every handler down:
# every later test of the process then fails on a closed file. Point it at the real stderr, which it never closes.
pytest.importorskip("absl.logging").get_absl_handler().python_handler.stream = sys.__stderr__

from nnltl.errors import ConfigError  # noqa: E402
from nnltl.problem.layers import forward  # noqa: E402
from nnltl.problem.model_files import read_model_file  # noqa: E402

ACTS = ["relu", "tanh", "sigmoid", "leaky_relu", "hard_sigmoid", "linear"]


def model(act: str):
    keras.utils.set_random_seed(0)
    m = keras.Sequential(
        [
            keras.Input((4,)),
            keras.layers.Dense(8, activation=act),
            keras.layers.Dropout(0.3),
            keras.layers.Dense(6),
            keras.layers.LeakyReLU(negative_slope=0.1),
            keras.layers.Dense(5),
            keras.layers.ReLU(max_value=0.7),
            keras.layers.Dense(3),
            keras.layers.Activation(act),
            keras.layers.Dense(2, activation="linear"),
        ]
    )
    return m


def keras_out(m, x):
    return np.asarray(m(x.astype(np.float32)).detach().cpu().numpy(), dtype=np.float64)


def tolerance(m, x):
    """Keras computes in float32: a bound of the float32 round-off, 4 eps * (|W| ... |x| forward of magnitudes)."""
    h = np.abs(x)
    for layer in m.layers:
        if isinstance(layer, keras.layers.Dense):
            W, b = (np.abs(np.asarray(v)) for v in layer.get_weights())
            h = h @ W + b
    return 8 * len(m.layers) * np.finfo(np.float32).eps * h


@pytest.mark.parametrize("act", ACTS)
@pytest.mark.parametrize("kind", ["keras", "h5", "json+h5", "json+weights.h5"])
def test_a_keras_file_computes_what_keras_computes(tmp_path, act, kind):
    m = model(act)
    if kind == "keras":
        path = tmp_path / "c.keras"
        m.save(path)
    elif kind == "h5":
        path = tmp_path / "c.h5"
        m.save(path)
    else:
        path = tmp_path / "model.json"
        path.write_text(m.to_json())
        if kind == "json+h5":  # nfl_veripy's model.h5: Keras 2's save_weights layout
            import h5py
            from keras.src.legacy.saving import legacy_h5_format

            with h5py.File(tmp_path / "model.h5", "w") as f:
                legacy_h5_format.save_weights_to_hdf5_group(f, m)
        else:
            m.save_weights(tmp_path / "model.weights.h5")
    layers, _ = read_model_file("c", path)
    x = np.random.default_rng(2).standard_normal((100, 4)) * 2
    diff = np.abs(forward(layers, x) - keras_out(m, x))
    assert (diff <= tolerance(m, x)).all(), diff.max()


def test_the_json_pair_needs_exactly_one_weights_file(tmp_path):
    m = model("relu")
    (tmp_path / "model.json").write_text(m.to_json())
    with pytest.raises(ConfigError, match=r"model\.h5 or model\.weights\.h5 beside it; neither found"):
        read_model_file("c", tmp_path / "model.json")


def test_hard_sigmoid_of_keras_2_is_not_keras_3s(tmp_path):
    """Keras 2's hard_sigmoid is clip(0.2 x + 0.5, 0, 1), Keras 3's clip(x / 6 + 0.5, 0, 1): the version decides."""
    import json

    m = keras.Sequential([keras.Input((1,)), keras.layers.Dense(1, activation="hard_sigmoid")])
    m.set_weights([np.ones((1, 1), np.float32), np.zeros(1, np.float32)])
    config = json.loads(m.to_json())
    for version, slope in (("2.8.0", 0.2), ("3.16.0", 1 / 6)):
        config["keras_version"] = version
        (tmp_path / "model.json").write_text(json.dumps(config))
        m.save_weights(tmp_path / "model.weights.h5")
        layers, _ = read_model_file("c", tmp_path / "model.json")
        assert forward(layers, np.array([[1.0]]))[0, 0] == pytest.approx(0.5 + slope)


def test_a_controller_of_nfl_veripy_computes_what_keras_computes():
    """A model.json + model.h5 pair nfl_veripy ships (Keras 2.8), loaded the way its load_controller loads it."""
    from pathlib import Path

    folder = Path(__file__).parents[2] / "data" / "nfl_veripy"
    layers, _ = read_model_file("c", folder / "model.json")
    assert [(layer.W.shape, layer.activation.name) for layer in layers] == [
        ((20, 6), "relu"),
        ((20, 20), "relu"),
        ((3, 20), "identity"),
    ]
    m = keras.models.model_from_json(
        (folder / "model.json").read_text(), custom_objects={"Sequential": keras.Sequential}
    )
    m.load_weights(folder / "model.h5")
    x = np.random.default_rng(0).standard_normal((50, 6))
    diff = np.abs(forward(layers, x) - keras_out(m, x))
    assert (diff <= tolerance(m, x)).all(), diff.max()
