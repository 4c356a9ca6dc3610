"""User-facing errors: each is reported as one clear line and a non-zero exit."""

from __future__ import annotations

from collections.abc import Callable


class NNLTLError(Exception):
    """Base class of every error that is the user's to fix (bad input, missing tool)."""


class ConfigError(NNLTLError):
    """A configuration value is missing, malformed or inconsistent."""


class SpecError(NNLTLError):
    """The task specification (formula, regions, initial set) is invalid."""


class ToolMissingError(NNLTLError):
    """An external program the chosen stage needs is not installed."""


def run_command(main: Callable[[], None]) -> None:
    """Run a script's main. Bad input (an NNLTLError, or a Hydra or OmegaConf config error from
    composing configs) is printed as one line on stderr, and the exit status is 2."""
    import sys

    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        main()
    except (NNLTLError, HydraException, OmegaConfBaseException) as exc:
        print(f"error: {str(exc).splitlines()[0]}", file=sys.stderr)
        sys.exit(2)
