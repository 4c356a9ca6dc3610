"""torch controller files against the torch module they were saved from, in float64: TorchScript archives
(scripted and traced nn.Sequential, read without running their code), state dicts naming their activation, and
the one-line refusal of a bare state dict, which does not say what comes between its Linear layers."""

import numpy as np
import pytest

from nnltl.errors import ConfigError
from nnltl.problem.layers import forward
from nnltl.problem.model_files import read_model_file
from nnltl.problem.model_files.torch_file import STATE_DICT_HINT
from tests.helpers import run_with_controller

torch = pytest.importorskip("torch")
from torch import nn  # noqa: E402

ACTIVATIONS = {
    "relu": nn.ReLU,
    "leaky_relu": lambda: nn.LeakyReLU(0.07),
    "tanh": nn.Tanh,
    "sigmoid": nn.Sigmoid,
    "hardtanh": lambda: nn.Hardtanh(-0.5, 0.8),
}


def sequential(act: str) -> nn.Sequential:
    """3 -> 6 -> 5 -> 2 with `act` after both hidden layers (float32, as torch trains)."""
    torch.manual_seed(0)
    return nn.Sequential(
        nn.Linear(3, 6), ACTIVATIONS[act](), nn.Linear(6, 5), ACTIVATIONS[act](), nn.Linear(5, 2)
    ).eval()


def torch_forward(net: nn.Module, x: np.ndarray) -> np.ndarray:
    """net's own forward pass in float64 (its float32 weights widened exactly)."""
    with torch.no_grad():
        return net.double()(torch.from_numpy(x)).numpy()


@pytest.mark.parametrize("how", ["scripted", "traced"])
@pytest.mark.parametrize("act", list(ACTIVATIONS))
def test_a_torchscript_sequential_computes_what_the_module_computes(tmp_path, rng, act, how):
    net = sequential(act)
    archive = torch.jit.script(net) if how == "scripted" else torch.jit.trace(net, torch.zeros(1, 3))
    torch.jit.save(archive, str(tmp_path / "c.pt"))
    layers, _ = read_model_file("c", tmp_path / "c.pt")
    x = rng.standard_normal((200, 3)) * 3
    np.testing.assert_allclose(forward(layers, x), torch_forward(net, x), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("act", ["relu", "tanh", "sigmoid"])
def test_a_state_dict_with_its_activation_computes_what_the_module_computes(tmp_path, rng, act):
    net = sequential(act)
    torch.save({"state_dict": net.state_dict(), "activation": act}, tmp_path / "c.pt")
    layers, _ = read_model_file("c", tmp_path / "c.pt")
    assert [layer.activation.name for layer in layers] == [act, act, "identity"]
    x = rng.standard_normal((200, 3)) * 3
    np.testing.assert_allclose(forward(layers, x), torch_forward(net, x), rtol=1e-12, atol=1e-12)


def test_a_state_dict_with_an_output_activation_applies_it_after_the_last_layer(tmp_path, rng):
    net = sequential("relu")
    torch.save({"state_dict": net.state_dict(), "activation": "relu", "output_activation": "tanh"}, tmp_path / "c.pt")
    layers, _ = read_model_file("c", tmp_path / "c.pt")
    x = rng.standard_normal((50, 3)) * 3
    np.testing.assert_allclose(forward(layers, x), np.tanh(torch_forward(net, x)), rtol=1e-12, atol=1e-12)


def test_a_torchscript_leaky_relu_slope_is_read_from_its_code(tmp_path, rng):
    """The slope lives only in the archive's code: a reader taking the default (0.01) would be caught here."""
    net = nn.Sequential(nn.Linear(2, 4), nn.LeakyReLU(0.3), nn.Linear(4, 1)).eval()
    torch.jit.save(torch.jit.script(net), str(tmp_path / "c.pt"))
    layers, _ = read_model_file("c", tmp_path / "c.pt")
    assert layers[0].activation.params == {"alpha": pytest.approx(0.3, rel=0, abs=0)}


def test_a_torchscript_module_that_is_not_a_sequential_is_refused(tmp_path):
    class Net(nn.Module):
        def __init__(self):
            super().__init__()
            self.fc = nn.Linear(2, 1)

        def forward(self, x):
            return self.fc(x).exp()

    torch.jit.save(torch.jit.script(Net()), str(tmp_path / "c.pt"))
    with pytest.raises(ConfigError, match=r"the TorchScript module is a .*Net; only a torch.nn.Sequential") as err:
        read_model_file("c", tmp_path / "c.pt")
    assert "\n" not in str(err.value)


def test_a_bare_state_dict_is_refused_with_one_line_and_exit_2(tmp_path):
    path = tmp_path / "bare.pt"
    torch.save(sequential("relu").state_dict(), path)
    with pytest.raises(ConfigError, match="is a bare state dict, which does not name its activation"):
        read_model_file("xi1", path)
    proc = run_with_controller(path, tmp_path / "run")
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert lines == [
        f"error: controller xi1: {path} is a bare state dict, which does not name its activation: "
        f"save it as {STATE_DICT_HINT}"
    ], proc.stderr
