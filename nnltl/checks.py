"""Checks of single config values, shared by every entry point: each returns the value in its Python type
or raises a one-line ConfigError that names the key, what it must be and what it got."""

from __future__ import annotations

import math
import os
import resource
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from nnltl.errors import ConfigError

CGROUP_MEMORY = Path("/sys/fs/cgroup/memory.max")  # cgroup v2: the container's memory limit ("max": none)


def _bounds(least: float | None, most: float | None) -> str:
    return (f" >= {least:g}" if least is not None else "") + (f" and <= {most:g}" if most is not None else "")


def _shown(value: Any) -> str:
    return repr(list(value)) if isinstance(value, Sequence) and not isinstance(value, str) else repr(value)


def flag(key: str, value: Any) -> bool:
    """A boolean (YAML true/false); 'maybe', 1 or 'yes' are not."""
    if not isinstance(value, bool):
        raise ConfigError(f"{key} must be true or false, got {value!r}")
    return value


def _integer(value: Any) -> int | None:
    """value as an int when it is a whole number (1e3 is 1000), else None (bools, 0.5, 'x', nan, inf)."""
    if isinstance(value, bool):
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(number) or number != int(number):
        return None
    return int(number) if not isinstance(value, int) else value


def integer(key: str, value: Any, least: int | None = 0, most: int | None = None) -> int:
    """A whole number in [least, most] (by default a non-negative one)."""
    number = _integer(value)
    if number is None or (least is not None and number < least) or (most is not None and number > most):
        raise ConfigError(f"{key} must be an integer{_bounds(least, most)}, got {value!r}")
    return number


def number(
    key: str, value: Any, least: float | None = None, most: float | None = None, positive: bool = False
) -> float:
    """A finite number in [least, most] (> 0 when positive); nan and inf are not numbers here."""
    try:
        out = float(value) if not isinstance(value, bool) else math.nan
    except (TypeError, ValueError):
        out = math.nan
    ok = (
        math.isfinite(out)
        and (least is None or out >= least)
        and (most is None or out <= most)
        and (not positive or out > 0)
    )
    if not ok:
        raise ConfigError(
            f"{key} must be a finite number{' > 0' if positive else ''}{_bounds(least, most)}, got {value!r}"
        )
    return out


def integers(key: str, value: Any, what: str = "integers") -> list[int]:
    """A list of whole numbers ([0.5, 1] and [x, y] are not one)."""
    items = list(value) if isinstance(value, Sequence) and not isinstance(value, str) else None
    out = [] if items is None else [n for n in map(_integer, items) if n is not None]
    if items is None or len(out) != len(items):
        raise ConfigError(f"{key} must be a list of {what}, got {_shown(value)}")
    return out


def numbers(key: str, value: Any) -> list[float]:
    """A list of finite numbers."""
    items = list(value) if isinstance(value, Sequence) and not isinstance(value, str) else None
    try:
        out = None if items is None else [float(v) for v in items if not isinstance(v, bool)]
    except (TypeError, ValueError):
        out = None
    if items is None or out is None or len(out) != len(items) or not all(math.isfinite(v) for v in out):
        raise ConfigError(f"{key} must be a list of finite numbers, got {_shown(value)}")
    return out


def memory_bytes() -> int:
    """The memory this process can have: the machine's physical memory, or less where an address-space limit
    (ulimit -v) or the container's cgroup says so."""
    limits = [os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")]
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    if soft != resource.RLIM_INFINITY:
        limits.append(soft)
    try:
        text = CGROUP_MEMORY.read_text().strip()
    except OSError:
        text = "max"
    if text.isdigit():
        limits.append(int(text))
    return min(limits)


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.4g} {unit}"
        n /= 1024
    raise AssertionError("unreachable")


def fits_in_memory(key: str, count: int, bytes_each: int, each: str) -> None:
    """A ConfigError when `count` items of `bytes_each` bytes (what each needs, estimated) exceed memory_bytes()."""
    limit = memory_bytes()
    if count * bytes_each > limit:
        raise ConfigError(
            f"{key}={count} needs about {_size(count * bytes_each)} of memory ({bytes_each} bytes per {each}), "
            f"more than the {_size(limit)} this machine allows: at most {limit // bytes_each}"
        )
