"""Activations with parameters: equal and hashed by (name, parameters), described by spec(), and refused with one
line naming the name or parameter when unknown or out of range."""

import numpy as np
import pytest

from nnltl.errors import ConfigError
from nnltl.problem.activations import activation, from_spec


def test_activations_compare_and_hash_by_name_and_parameters():
    a, b = activation("leaky_relu", alpha=0.2), activation("leaky_relu", alpha=0.2)
    assert a == b and hash(a) == hash(b)
    assert a != activation("leaky_relu", alpha=0.1) and a != activation("relu")
    assert activation("leaky_relu") == activation("leaky_relu", alpha=0.01)
    assert activation("hardtanh", lo=0, hi=1) == activation("hardtanh", hi=1.0, lo=0.0)
    assert activation("tanh") != activation("sigmoid")
    assert len({activation("tanh"), activation("tanh"), activation("hardtanh")}) == 2


@pytest.mark.parametrize(
    ("name", "params", "spec"),
    [
        ("relu", {}, {"name": "relu"}),
        ("tanh", {}, {"name": "tanh"}),
        ("sigmoid", {}, {"name": "sigmoid"}),
        ("identity", {}, {"name": "identity"}),
        ("leaky_relu", {"alpha": 0.3}, {"name": "leaky_relu", "alpha": 0.3}),
        ("hardtanh", {}, {"name": "hardtanh", "hi": 1.0, "lo": -1.0}),
        ("hardtanh", {"lo": 0, "hi": 1}, {"name": "hardtanh", "hi": 1.0, "lo": 0.0}),
    ],
)
def test_spec_names_the_activation_and_its_parameters_and_rebuilds_it(name, params, spec):
    act = activation(name, **params)
    assert act.spec() == spec
    assert from_spec(act.spec()) == act


@pytest.mark.parametrize(
    ("name", "params", "message"),
    [
        ("swish", {}, r"activation 'swish' is not registered"),
        ("tanh", {"alpha": 0.1}, r"activation tanh: unknown parameter alpha \(tanh takes no parameters\)"),
        ("leaky_relu", {"slope": 0.1}, r"activation leaky_relu: unknown parameter slope \(leaky_relu takes alpha\)"),
        ("leaky_relu", {"alpha": 1.5}, r"activation leaky_relu: alpha must be in \[0, 1\] \(alpha=1.5\)"),
        ("leaky_relu", {"alpha": -0.1}, r"alpha must be in \[0, 1\]"),
        ("leaky_relu", {"alpha": "big"}, r"activation leaky_relu: parameter alpha = 'big' is not a number"),
        ("leaky_relu", {"alpha": float("nan")}, r"parameter alpha = nan is not finite"),
        ("hardtanh", {"lo": 1.0, "hi": 1.0}, r"activation hardtanh: lo must be below hi \(lo=1.0, hi=1.0\)"),
        ("hardtanh", {"lo": 0.0, "hi": True}, r"parameter hi = True is not a number"),
    ],
)
def test_an_unknown_name_or_bad_parameter_is_one_line_naming_it(name, params, message):
    with pytest.raises(ConfigError, match=message) as info:
        activation(name, **params)
    assert "\n" not in str(info.value)


def test_a_spec_without_a_name_is_refused():
    with pytest.raises(ConfigError, match="has no name"):
        from_spec({"alpha": 0.1})


def test_the_parameters_shape_the_values():
    p = np.array([-2.0, -0.5, 0.5, 2.0])
    assert np.array_equal(activation("leaky_relu", alpha=0.5)(p), [-1.0, -0.25, 0.5, 2.0])
    assert np.array_equal(activation("hardtanh", lo=0.0, hi=1.0)(p), [0.0, 0.0, 0.5, 1.0])
