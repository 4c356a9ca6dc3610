"""Instantiate stage configs (`_target_`) and read the problem's parts from the config."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from nnltl.config.nodes import plain_dict
from nnltl.config.paths import PROJECT_ROOT
from nnltl.errors import ConfigError, NNLTLError
from nnltl.problem.model_files import READERS
from nnltl.problem.network import NNController
from nnltl.stage import stage_class


def instantiate_stage(node: Any, what: str, **kwargs: Any) -> Any:
    """hydra.utils.instantiate, with the user's error surfaced as one line instead of Hydra's wrapper."""
    from hydra.errors import InstantiationException
    from hydra.utils import instantiate

    if node is None or (isinstance(node, DictConfig) and "_target_" not in node):
        raise ConfigError(f"{what} config has no _target_; choose one with {what}=NAME")
    try:
        return instantiate(node, **kwargs)
    except InstantiationException as exc:
        cause = exc.__cause__
        while cause is not None and not isinstance(cause, NNLTLError) and cause.__cause__ is not None:
            cause = cause.__cause__
        if isinstance(cause, NNLTLError):
            raise cause from None
        message = str(exc).strip().splitlines()[0].rstrip(":")
        if cause is not None:  # e.g. int("abc") in a constructor: say what went wrong, not only where
            detail = str(cause).strip().splitlines()
            message += f": {type(cause).__name__}" + (f": {detail[0]}" if detail else "")
        raise ConfigError(f"cannot build the {what} stage: {message}") from None


def preload_stages(cfg: DictConfig, groups: tuple[str, ...]) -> float:
    """Import the classes the groups' `_target_`s name, what each stage class declares in its static
    `preload()` (nnltl.stage.Stage: a dependency it would otherwise import on first use) and the configured
    controllers' file readers; returns the seconds it took.
    Once per process: a sweep's later jobs find everything imported, so their timings do not carry it."""
    import importlib
    import time

    from hydra.utils import get_object

    start = time.perf_counter()
    for group in groups:
        target = OmegaConf.select(cfg, f"{group}._target_")
        if not target:
            continue
        try:
            stage = get_object(str(target))
        except Exception:  # noqa: BLE001 - reported with its one-line message where the stage is built
            continue
        declared = stage_class(stage)
        if declared is not None:
            declared.preload()
    files = OmegaConf.select(cfg, "controllers") or {}
    for module in sorted({READERS[Path(str(f)).suffix] for f in files.values() if Path(str(f)).suffix in READERS}):
        # an optional reader (torch) that is not installed: its controller's load says how to install it
        with contextlib.suppress(ModuleNotFoundError):
            importlib.import_module(module)  # the controllers' file readers (onnx, h5py, torch)
    return time.perf_counter() - start


def config_dirs() -> list[tuple[Path, bool]]:
    """The folders of Hydra's config search path, in search order, each with True for nnltl's own conf/ and False
    for one added with `--config-dir` or `hydra.searchpath` (file:// entries); none outside a Hydra run."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return []
    sources = HydraConfig.get().runtime.config_sources
    return [(Path(s.path).expanduser(), s.provider == "main") for s in sources if s.schema == "file"]


def user_config_dirs() -> list[Path]:
    """The folders added to Hydra's config search path (`--config-dir`, `hydra.searchpath` file:// entries), in
    search order; none outside a Hydra run."""
    return [folder for folder, own in config_dirs() if not own]


def shadowed_configs() -> list[str]:
    """One line per config file that a user's config folder and nnltl's conf/ both hold under the same name
    (`experiment/case1.yaml`): Hydra reads only the one of the folder it searches first, the other is lost."""
    folders = config_dirs()
    own = next((folder for folder, is_own in folders if is_own), None)
    if own is None or len(folders) < 2:
        return []
    lines = []
    for name in sorted(p.relative_to(own) for p in own.rglob("*.yaml")):
        holders = [(folder, is_own) for folder, is_own in folders if (folder / name).is_file()]
        (read, read_own), *lost = holders
        for folder, is_own in lost:
            lines.append(
                f"config {name.with_suffix('')}: {_whose(is_own)} {folder / name} is not read, "
                f"{_whose(read_own)} {read / name} of the same name is (the first config folder that has it wins)"
                + ("" if is_own else "; give yours another name")
            )
    return lines


def _whose(own: bool) -> str:
    return "nnltl's own" if own else "yours"


def resolve_path(path: str) -> Path:
    """A relative path is read from the working directory if it exists there, else from the first folder added
    with `--config-dir` / `hydra.searchpath` that holds it, else from the project root."""
    p = Path(path).expanduser()
    if p.is_absolute() or p.exists():
        return p
    for folder in user_config_dirs():
        if (folder / p).exists():
            return folder / p
    return PROJECT_ROOT / p


def load_controllers(node: DictConfig | dict[str, Any]) -> dict[str, NNController]:
    """`controllers` maps controller names (xiN) to ONNX or torch files, in the order they are tried."""
    mapping = plain_dict(node, "controllers")
    if not mapping:
        raise ConfigError("no controllers configured: set controllers=NAME or controllers.xi1=PATH")
    return {str(name): NNController.load(str(name), resolve_path(str(path))) for name, path in mapping.items()}
