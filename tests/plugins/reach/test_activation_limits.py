"""A backend that cannot bound a controller's activation says so in one line naming the activation, the controller
and the backend, before any set is computed; on the command line that is exit status 2."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from nnltl.errors import ConfigError
from nnltl.problem.network import NNController
from nnltl.sets import Box
from nnltl_plugins.reach.interval import IntervalReach
from nnltl_plugins.reach.lp import LPReach
from nnltl_plugins.reach.sdp import SDPReach
from tests.helpers import random_layers, random_system

ROOT = Path(__file__).resolve().parents[3]


def tanh_controller(rng, n: int = 2, m: int = 2, name: str = "pi") -> NNController:
    return NNController(name, random_layers(rng, [n, 6, m], "tanh"))


@pytest.mark.parametrize(
    ("backend", "message"),
    [
        (
            SDPReach(),
            "reach backend sdp cannot bound activation tanh of controller pi: its quadratic constraints "
            "model ReLU layers only (it takes relu)",
        ),
        (
            LPReach(alpha_steps=2),
            "reach backend lp cannot bound activation tanh of controller pi: "
            "reach.alpha_steps > 0 optimises the lower slopes of (leaky) ReLUs only (it takes relu, leaky_relu)",
        ),
        (
            LPReach(unroll_steps=2),
            "reach backend lp cannot bound activation tanh of controller pi: "
            "reach.unroll_steps > 0 carries the state through ReLU layers only (it takes relu)",
        ),
    ],
)
def test_a_backend_refuses_an_activation_it_cannot_bound_before_computing(rng, backend, message):
    system, controller = random_system(rng, 2, 2), tanh_controller(rng)
    with pytest.raises(ConfigError) as info:
        backend.check_controller(controller)
    assert str(info.value) == message
    with pytest.raises(ConfigError, match="cannot bound activation tanh"):
        next(iter(backend.reach(system, controller, Box.from_center(np.zeros(2), np.ones(2)))))


def test_interval_and_plain_lp_take_every_activation(rng):
    for name in ("tanh", "sigmoid", "leaky_relu", "hardtanh", "relu"):
        controller = NNController("pi", random_layers(rng, [2, 4, 2], name))
        for backend in (IntervalReach(), LPReach()):
            backend.check_controller(controller)


def test_the_command_line_refuses_sdp_on_a_tanh_controller_in_one_line_with_status_2(tmp_path, rng):
    path = tmp_path / "tanh.pt"
    tanh_controller(rng, name="xi1").save_torch(path)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "nnltl",
            "+experiment=paper_example",
            "reach=sdp",
            f"controllers.xi1={path}",
            "tracking=none",
            "plots.enabled=false",
            f"hydra.run.dir={tmp_path / 'run'}",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "HYDRA_FULL_ERROR": "0"},
    )
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [
        "error: reach backend sdp cannot bound activation tanh of controller xi1: its quadratic constraints model "
        "ReLU layers only (it takes relu)"
    ]
