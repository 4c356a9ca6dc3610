"""The training command end to end on a tiny dataset."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from nnltl.config.paths import PROJECT_ROOT
from nnltl.errors import ConfigError
from nnltl.problem.network import NNController
from nnltl.training.run import train

TINY = ["dataset.n_points=60", "dataset.rollout_steps=20", "dataset.n_val_points=20", "fit.epochs=3", "progress=false"]


def tiny_cfg(out: Path, *extra: str):
    with initialize_config_dir(config_dir=str(PROJECT_ROOT / "conf"), version_base="1.3"):
        return compose("train", overrides=["train_controller=xi2", f"out_dir={out}", *TINY, *extra])


def test_tiny_training_writes_a_loadable_onnx_and_its_record(tmp_path):
    onnx_path, torch_path, record_path = train(tiny_cfg(tmp_path))
    assert torch_path == tmp_path / "xi2.pt"
    ctrl = NNController.load("xi2", onnx_path)
    assert (ctrl.in_dim, ctrl.out_dim) == (6, 3)
    assert [W.shape for W, _, _ in ctrl.affine_layers()] == [(30, 6), (30, 30), (3, 30)]
    record = json.loads(record_path.read_text())
    assert record["dataset"] == {"points": 60, "rollouts": 3, "val_points": 20}
    assert record["config"]["controller"] == {"name": "xi2", "region": "l2"}
    assert record["mpc_target"] == [2.1, 3.0, 1.5, 0.0, 0.0, 0.0]
    assert len(record["metrics"]["val"]["mse_clipped"]) == 3
    torch_ctrl = NNController.load("xi2", tmp_path / "xi2.pt")
    x = np.random.default_rng(0).uniform(-1, 4, (50, 6))
    np.testing.assert_allclose(ctrl(x), torch_ctrl(x), atol=1e-4)


def test_same_seed_same_weights_other_seed_other_weights(tmp_path):
    a, *_ = train(tiny_cfg(tmp_path / "a"))
    b, *_ = train(tiny_cfg(tmp_path / "b"))
    c, *_ = train(tiny_cfg(tmp_path / "c", "seed=1"))
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() != c.read_bytes()


def test_unknown_region_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match=r"controller\.region 'l9'"):
        train(tiny_cfg(tmp_path, "controller.region=l9"))


def test_existing_controllers_are_not_overwritten_unless_asked(tmp_path):
    shipped = tmp_path / "xi2.onnx"
    shipped.write_bytes(b"shipped")
    with pytest.raises(ConfigError, match=r"already exist.*overwrite=true"):
        train(tiny_cfg(tmp_path))  # refused before any rollout
    assert shipped.read_bytes() == b"shipped"
    onnx_path, *_ = train(tiny_cfg(tmp_path, "overwrite=true"))
    assert NNController.load("xi2", onnx_path).out_dim == 3


def test_the_default_out_dir_holds_the_shipped_controllers_and_is_refused():
    with initialize_config_dir(config_dir=str(PROJECT_ROOT / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=["train_controller=xi2", *TINY])
    with pytest.raises(ConfigError, match=r"xi2\.onnx"):
        train(cfg)


@pytest.mark.slow
def test_command_line_entry(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "nnltl.training.train",
        "train_controller=xi1_poor",
        f"out_dir={tmp_path}",
        f"hydra.run.dir={tmp_path / 'run'}",
        *TINY,
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "xi1_poor.onnx").is_file() and (tmp_path / "run" / ".hydra" / "config.yaml").is_file()
    out = done.stdout
    assert (
        "held-out" in out
        and "R^2" in out
        and all(f"wrote {tmp_path / ('xi1_poor' + e)}" in out for e in (".onnx", ".pt", ".json"))
    )
    bad = subprocess.run([*cmd, "controller.region=l9", "overwrite=true"], capture_output=True, text=True, timeout=1800)
    assert bad.returncode == 2 and bad.stderr.strip().splitlines()[-1].startswith("error: controller.region")


@pytest.mark.parametrize(
    "override, message",
    [
        ("dataset.n_points=0", "n_points"),
        ("regions_file=/nonexistent.yaml", "regions file not found"),
        ("fit.epochs=0", "epochs"),
        ("mpc.q=[1,1,1]", "mpc.q"),
        ("dataset.sample_lo=[0,0]", "sampling box"),
    ],
)
def test_bad_settings_are_one_line_config_errors(tmp_path, override, message):
    with pytest.raises(ConfigError, match=message):
        train(tiny_cfg(tmp_path, override))


@pytest.mark.parametrize(("act", "scaling"), [("tanh", True), ("sigmoid", False), ("leaky_relu", True)])
def test_the_activation_and_the_tanh_output_scaling_are_settings(tmp_path, act, scaling):
    onnx_path, torch_path, _ = train(tiny_cfg(tmp_path, f"fit.activation={act}", f"fit.output_scaling={scaling}"))
    ctrl, torch_ctrl = NNController.load("xi2", onnx_path), NNController.load("xi2", torch_path)
    expected = [act, act, "tanh", "identity"] if scaling else [act, act, "identity"]
    assert [layer.activation.name for layer in torch_ctrl.layers()] == expected
    x = np.random.default_rng(0).uniform(-1, 4, (200, 6))
    np.testing.assert_allclose(ctrl(x), torch_ctrl(x), atol=1e-4)
    if scaling:  # u = a tanh(z) + b never leaves the input bounds, whatever x
        from nnltl.problem.plant import quadrotor

        system = quadrotor(dt=0.1, g=9.8)
        last = torch_ctrl.layers()[-1]
        np.testing.assert_allclose(np.diag(last.W), (system.u_hi - system.u_lo) / 2)
        u, ulp = torch_ctrl(100 * x), 4 * np.finfo(float).eps * np.abs(system.u_hi)  # a tanh + b rounds
        assert np.all(u >= system.u_lo - ulp) and np.all(u <= system.u_hi + ulp)


def test_an_unknown_activation_is_a_config_error_before_any_rollout(tmp_path):
    with pytest.raises(ConfigError, match="activation 'swish' is not registered"):
        train(tiny_cfg(tmp_path, "fit.activation=swish"))
