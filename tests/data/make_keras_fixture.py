"""Writes keras3_dense.h5 (a 6-16-8-3 Dense/ReLU model saved by Keras itself, legacy HDF5 format) and the
outputs Keras computes on 20 inputs, for tests/problem/test_network.py. Keras is not an nnltl dependency:

    python -m venv /tmp/kv && /tmp/kv/bin/pip install torch==2.13.0 keras h5py
    /tmp/kv/bin/python tests/data/make_keras_fixture.py tests/data/keras3_dense.h5

(made with Keras 3.16.0 on its torch backend.)
"""

import os
import sys

os.environ["KERAS_BACKEND"] = "torch"

import keras
import numpy as np

out = sys.argv[1]
keras.utils.set_random_seed(0)
model = keras.Sequential(
    [
        keras.Input((6,)),
        keras.layers.Dense(16, activation="relu"),
        keras.layers.Dense(8),
        keras.layers.ReLU(),
        keras.layers.Dense(3, activation="linear"),
    ]
)
model.save(out)
x = np.random.default_rng(0).standard_normal((20, 6))
np.save(out.replace(".h5", "_inputs.npy"), x)
np.save(out.replace(".h5", "_outputs.npy"), np.asarray(model.predict(x, verbose=0), dtype=np.float64))
