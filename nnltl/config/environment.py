"""The process environment: environment variables and BLAS thread counts set for the duration of a block and put
back after it, and the installed versions of distributions."""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from functools import cache
from importlib import metadata
from typing import Any

from nnltl.errors import ConfigError


@contextmanager
def scoped_environment(values: Mapping[str, str], restore: Iterable[str] = ()) -> Iterator[None]:
    """os.environ with `values` set while the block runs; after it, those variables and the ones named in
    `restore` (which the block may set, e.g. a library's import) have their earlier values, or are unset."""
    names = [*values, *restore]
    saved = {name: os.environ.get(name) for name in names}
    os.environ.update(values)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


@contextmanager
def blas_threads(threads: Any) -> Iterator[None]:
    """At most `threads` BLAS threads while a run (python -m nnltl) or a bench (python -m nnltl.reach.bench) runs (their
    blas_threads setting; None: the library's default): threadpoolctl for the libraries loaded so far (numpy's
    OpenBLAS), the environment for those loaded later (scipy's own); the limits and the environment are put back
    after (a BLAS loaded during the block keeps its count)."""
    if threads is None:
        yield
        return
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ConfigError(f"blas_threads must be an integer >= 1 or null, got {threads!r}")
    # the environment for a BLAS loaded later (scipy's own OpenBLAS); threadpoolctl's import sets KMP_DUPLICATE_LIB_OK
    with scoped_environment(
        {"OPENBLAS_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}, restore=("KMP_DUPLICATE_LIB_OK",)
    ):
        from threadpoolctl import threadpool_limits

        with threadpool_limits(threads, user_api="blas"):  # the libraries loaded so far (numpy's OpenBLAS)
            yield


@cache
def distribution_version(name: str) -> str:
    """The installed version of a distribution (a pip package name), or "not installed"."""
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"
