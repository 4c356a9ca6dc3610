"""User-facing errors: each is reported as one clear line and a non-zero exit."""

from __future__ import annotations

import re
import shlex
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

GRAMMAR = "https://hydra.cc/docs/advanced/override_grammar/basic/"


class NNLTLError(Exception):
    """Base class of every error that is the user's to fix (bad input, missing tool)."""


class ConfigError(NNLTLError):
    """A configuration value is missing, malformed or inconsistent."""


class SpecError(NNLTLError):
    """The task specification (formula, regions, initial set) is invalid."""


class ToolMissingError(NNLTLError):
    """An external program the chosen stage needs is not installed."""


TORCH_INSTALL = (
    "pip install 'nnltl[torch]' (for the CPU build, first: "
    "pip install torch --index-url https://download.pytorch.org/whl/cpu)"
)


def import_torch(purpose: str) -> ModuleType:
    """The torch module, or a ToolMissingError saying how to install it: only torch controllers and training need it."""
    try:
        import torch
    except ModuleNotFoundError:
        raise ToolMissingError(f"{purpose} needs PyTorch, which is not installed: {TORCH_INSTALL}") from None
    return torch


def unwritable(directory: Path) -> str | None:
    """Why no file can be created in directory (made first if missing); None when one can."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            return None
    except OSError as exc:
        return exc.strerror or str(exc)


def config_error_line(exc: Exception) -> str:
    """One line for a Hydra or OmegaConf error from composing or reading a config, saying what to type instead."""
    from hydra.errors import MissingConfigException, OverrideParseException
    from omegaconf.errors import OmegaConfBaseException, ValidationError

    text = str(exc)
    if isinstance(exc, MissingConfigException) and exc.options and exc.missing_cfg_file:
        group, _, name = exc.missing_cfg_file.rpartition("/")
        return f"no {group} named {name!r}; choose one of: {', '.join(exc.options)}"
    if isinstance(exc, OverrideParseException):
        return _override_parse_line(exc.override, text)
    add = re.search(r"^To append to your (default list|config) use \+(.+)$", text, re.M)
    key = re.match(r"Could not override '([^']+)'", text)
    cause = exc.__cause__
    if add and key and add.group(1) == "default list":
        return (
            f"{key.group(1)} is not in the defaults list: choose it with a +, as in {shlex.quote('+' + add.group(2))}"
        )
    if add and key and isinstance(cause, OmegaConfBaseException):
        return _unknown_key_line(key.group(1), add.group(2), cause)
    merging = re.match(r"Error merging override (.+)$", text.splitlines()[0] if text else "")
    if merging and isinstance(cause, ValidationError):  # a value of the wrong type for a stage's settings schema
        return f"cannot apply the override {merging.group(1)!r}: {str(cause).splitlines()[0]}"
    if isinstance(exc, OmegaConfBaseException):
        full_key = getattr(exc, "full_key", None)
        return text.splitlines()[0] + (f" (at {full_key})" if full_key else "")
    lines = []
    for line in text.splitlines():
        if line.startswith(("Config search path:", "See https://")):
            break
        lines.append(line.strip())
    return " ".join(line for line in lines if line)


def _override_parse_line(override: str, text: str) -> str:
    """An override Hydra's grammar rejects: where, and how to quote a value."""
    lines = [*text.splitlines(), ""]
    lexer = "LexerNoViableAltException: "  # Hydra's message: this prefix, the override, a caret under the bad character
    at = lines[1].find("^") - len(lexer)
    if lines[0].startswith(lexer) and 0 <= at < len(override):
        reason = f"{override[at]!r} is not allowed unquoted"
    elif lines[0].startswith("Error parsing override") and lines[1]:
        reason = lines[1]
    else:
        reason = lines[0]
    line = f"cannot parse the override {override!r} ({reason})"
    key, eq, value = override.partition("=")
    if not eq:
        return f"{line}: an override is key=value (+key=value adds a key, ~key deletes one)"
    if value.strip().startswith(("[", "{")) or "'" in value or '"' in value:
        return f"{line}: brackets and quotes must be balanced, see {GRAMMAR}"
    quoted = shlex.quote(f'{key}="{value}"')
    return f"{line}: quote a value with spaces or symbols, as in {quoted}"


def _unknown_key_line(key: str, override: str, cause: Exception) -> str:
    """An override of a key the config does not have, or a dict merged into a node without one of its keys."""
    parent = getattr(cause, "parent_node", None)
    known = [str(k) for k in parent if k != "hydra"] if parent is not None and hasattr(parent, "keys") else []
    missing = getattr(cause, "full_key", None) or key
    if missing.startswith(
        key + "."
    ):  # key={...} is merged into the current key: a whole replacement is delete, then add
        value = override.partition("=")[2]
        return (
            f"{key}={value} merges into the current {key}, which has no key {missing.rpartition('.')[2]!r} "
            f"(it has {', '.join(known)}); replace {key} whole with {shlex.quote('~' + key)} {shlex.quote('+' + key + '=' + value)}"
        )
    where = missing.rpartition(".")[0] or "the config"
    known = [k for k in known if k != "_target_"]
    has = f"; {where} has {', '.join(known)}" if known else ""
    if _is_schema(parent):  # a stage's settings: a new key would not be a setting of the stage
        return f"unknown key {missing}{has}"
    return f"unknown key {missing}{has} (a new key takes a +: {shlex.quote('+' + override)})"


def _is_schema(node: object) -> bool:
    """Whether node is a config typed by a settings dataclass (a stage's schema, nnltl.config.settings)."""
    import dataclasses

    from omegaconf import DictConfig, OmegaConf

    return isinstance(node, DictConfig) and dataclasses.is_dataclass(OmegaConf.get_type(node))


def run_command(main: Callable[[], None]) -> None:
    """Run a script's main. Bad input (an NNLTLError, or a Hydra or OmegaConf config error from
    composing configs) is printed as one line on stderr, and the exit status is 2."""
    import sys

    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        main()
    except NNLTLError as exc:
        print(f"error: {str(exc).splitlines()[0]}", file=sys.stderr)
        sys.exit(2)
    except (HydraException, OmegaConfBaseException) as exc:
        print(f"error: {config_error_line(exc)}", file=sys.stderr)
        sys.exit(2)
    except (ValueError, TypeError, KeyError) as exc:
        line = failed_override(exc)
        if line is None:
            raise
        print(f"error: {line}", file=sys.stderr)
        sys.exit(2)


def hydra_command(main: Callable[[], None]) -> None:
    """Run a @hydra.main entry point through run_command, so that what Hydra rejects (an unknown option or key,
    an override it cannot parse, a config that does not compose) is one line and exit 2 too. For that Hydra must
    raise its errors instead of printing them (HYDRA_FULL_ERROR=1); a user who set HYDRA_FULL_ERROR=1 gets
    Hydra's own report."""
    import os

    if os.environ.get("HYDRA_FULL_ERROR") == "1":
        main()
        return
    os.environ["HYDRA_FULL_ERROR"] = "1"
    run_command(main)


def failed_override(exc: BaseException) -> str | None:
    """The one-line message for an error Hydra raised while applying a command-line override to the
    composed config (OmegaConf lets some through as plain ValueError/TypeError/KeyError), else None."""
    tb = exc.__traceback__
    while tb is not None:
        if tb.tb_frame.f_code.co_name == "_apply_overrides_to_config":
            override = tb.tb_frame.f_locals.get("override")
            text = getattr(override, "input_line", None) or str(override)
            hint = ""
            if "int()" in str(exc):
                key = text.partition("=")[0].lstrip("+~")
                hint = (
                    f" ({key.rpartition('.')[0]} is a list: index it by position, e.g. "
                    f"{key.rpartition('.')[0]}.0=..., or give the whole list)"
                )
            return f"cannot apply the override {text!r}: {str(exc).splitlines()[0]}{hint}"
        tb = tb.tb_next
    return None
