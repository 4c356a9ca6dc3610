"""Verification needs no PyTorch: the plain install leaves it out, runs work without it, and what does need it
(a torch controller file, the training command) says in one line how to install it."""

import subprocess
import sys
import tomllib
from pathlib import Path

from nnltl.config.paths import PROJECT_ROOT

# Runs a module as `python -m` would, with torch unimportable (as in an install without the torch extra).
WITHOUT_TORCH = (
    "import runpy, sys; sys.modules['torch'] = None; module = sys.argv.pop(1); "
    "sys.argv[0] = module; runpy.run_module(module, run_name='__main__', alter_sys=True)"
)


def run_without_torch(module: str, *args: str, cwd: Path = PROJECT_ROOT) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", WITHOUT_TORCH, module, *args], cwd=cwd, capture_output=True, text=True, timeout=900
    )


def test_torch_is_not_a_dependency_of_the_plain_install():
    project = tomllib.loads((PROJECT_ROOT / "pyproject.toml").read_text())["project"]
    assert not [d for d in project["dependencies"] if d.split(">")[0].split("=")[0].split("<")[0].strip() == "torch"]
    assert any(d.startswith("torch") for d in project["optional-dependencies"]["torch"])


def test_a_run_verifies_without_torch(tmp_path):
    proc = run_without_torch(
        "nnltl",
        "+experiment=paper_example",
        "tracking=none",
        "plots.enabled=false",
        "validation.samples=500",
        f"hydra.run.dir={tmp_path}",
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "verdict: VERIFIED" in proc.stdout
    assert "torch" not in proc.stderr


def test_a_torch_controller_without_torch_says_how_to_install_it(tmp_path):
    (tmp_path / "xi1.pt").write_bytes(b"not read")
    proc = run_without_torch(
        "nnltl",
        "+experiment=paper_example",
        "tracking=none",
        "plots.enabled=false",
        f"controllers.xi1={tmp_path / 'xi1.pt'}",
        f"hydra.run.dir={tmp_path / 'run'}",
    )
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: controller xi1 (xi1.pt, a torch file) needs PyTorch"), (
        proc.stderr
    )
    assert "pip install 'nnltl[torch]'" in lines[0]


def test_training_without_torch_says_how_to_install_it(tmp_path):
    proc = run_without_torch("nnltl.training.train", f"out_dir={tmp_path}", f"hydra.run.dir={tmp_path / 'run'}")
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: the training command needs PyTorch"), proc.stderr
    assert not list(tmp_path.glob("*.onnx"))
