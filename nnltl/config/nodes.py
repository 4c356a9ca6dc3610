"""Config nodes as plain Python values, for the code that reads them."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from omegaconf import DictConfig, OmegaConf

from nnltl.errors import ConfigError, NNLTLError


def plain_dict(node: Any, what: str, error: type[NNLTLError] = ConfigError) -> dict[str, Any]:
    """A config node (a DictConfig, resolved, or a mapping) as a plain dict; `error` naming `what` if it is none."""
    value = OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node
    if not isinstance(value, Mapping):
        raise error(f"{what} must be a mapping, not {type(value).__name__}")
    return {str(k): v for k, v in value.items()}
