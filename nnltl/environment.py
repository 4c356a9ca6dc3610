"""Environment variables set for the duration of a block and put back after it."""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager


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
