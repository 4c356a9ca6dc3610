"""A reach-result cache: any backend wrapped so that identical reach computations are done once.

Key: the backend's class and settings, the source of the reachability code, the controller's
weights, the initial set, the system and (for a time-varying system) the start time. Within a run
the sets live in memory; with a directory they are also stored on disk, content-addressed
(<dir>/<key[:2]>/<key>.pkl), written atomically (temporary file + rename, so parallel jobs never
see half a file), and checked on load (key and digest): a corrupt entry, or anything but a regular
file in its place (a named pipe is never read from), is recomputed. A directory
that cannot be written, or an entry that cannot be read or written, costs a one-line warning and a
recomputation, never the run.
The files are pickles: point `cache.dir` only at a directory you trust.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import pickle
import stat
import sys
import tempfile
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from nnltl.errors import unwritable
from nnltl.problem.network import NNController
from nnltl.problem.plant import LinearSystem
from nnltl.reach.backend import ReachBackend
from nnltl.sets import ConvexSet

log = logging.getLogger(__name__)


def set_fingerprint(s: ConvexSet) -> str:
    return hashlib.sha256(json.dumps(s.to_dict(), sort_keys=True).encode()).hexdigest()


def system_fingerprint(system: LinearSystem) -> str:
    h = hashlib.sha256()
    for m in (system.A, system.B, system.c, system.u_lo, system.u_hi):
        h.update(np.ascontiguousarray(m).tobytes())
        h.update(str(m.shape).encode())
    return h.hexdigest()


# The core modules that compute sets for every backend (beside nnltl/sets): the plant, its one-step map, the
# network's typed layers and the activation registry
_SET_CODE = ("problem/plant.py", "problem/layers.py", "problem/activations.py", "reach/plant_step.py")


@cache
def code_fingerprint(module_name: str) -> str:
    """Hash of the backend's package sources, the core set types and the core modules that compute sets
    (_SET_CODE): new code never reads old sets."""
    module = sys.modules[module_name]
    assert module.__file__ is not None  # a backend's module, imported from its source file
    core = Path(__file__).resolve().parents[1]
    folders = {Path(module.__file__).resolve().parent, core / "sets"}
    paths = [path for folder in sorted(folders) for path in sorted(folder.glob("*.py"))] + [core / f for f in _SET_CODE]
    h = hashlib.sha256()
    for path in paths:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _usable_directory(directory: Path) -> Path | None:
    """directory, created if needed, when a file can be written in it; else None (memory only) and a warning."""
    reason = unwritable(directory)
    if reason is not None:
        log.warning("cache.dir %s cannot be used (%s): reach sets are cached in memory only", directory, reason)
        return None
    return directory


class CachedReach(ReachBackend):
    """Wraps a backend; yields cached sets first and computes only the steps not cached yet."""

    def __init__(
        self,
        inner: ReachBackend,
        directory: str | Path | None = None,
        shared: tuple[dict[str, list[ConvexSet]], dict[str, int]] | None = None,
        max_sets: int | None = None,
    ):
        self.inner = inner
        self.max_sets = max_sets  # sets cached per computation (its first steps); None: all
        self.name = inner.name
        self.input_types = inner.input_types
        self.directory = _usable_directory(Path(directory)) if directory else None
        self.memory: dict[str, list[ConvexSet]] = shared[0] if shared else {}
        self.stats = shared[1] if shared else {"hits": 0, "misses": 0, "disk_hits": 0, "corrupt": 0}

    def settings(self) -> dict[str, Any]:
        return self.inner.settings()

    def refined(self) -> CachedReach | None:
        """The inner backend's tighter copy, cached in the same memory, directory and counters."""
        tighter = self.inner.refined()
        return (
            None if tighter is None else CachedReach(tighter, self.directory, (self.memory, self.stats), self.max_sets)
        )

    def check_input(self, initial_set: ConvexSet) -> None:
        self.inner.check_input(initial_set)

    def check_controller(self, controller: NNController) -> None:
        self.inner.check_controller(controller)

    def key(self, system: LinearSystem, controller: NNController, initial_set: ConvexSet, t0: int) -> str:
        cls = type(self.inner)
        parts = {
            "backend": f"{cls.__module__}.{cls.__qualname__}",
            "settings": self.inner.settings(),
            "code": code_fingerprint(cls.__module__),
            "controller": controller.fingerprint(),
            "initial_set": set_fingerprint(initial_set),
            "system": system_fingerprint(system),
            "t0": t0 if system.steps_defined is not None else 0,
        }
        return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()

    def reach(
        self, system: LinearSystem, controller: NNController, initial_set: ConvexSet, t0: int = 0
    ) -> Iterator[ConvexSet]:
        key = self.key(system, controller, initial_set, t0)
        sets = self.memory.get(key)
        if sets is None:
            sets = self._load(key)
            if sets is not None:
                self.stats["disk_hits"] += 1
        self.stats["hits" if sets else "misses"] += 1
        sets = list(sets or [])
        stored = len(sets)
        try:
            yield from list(sets)
            fresh = self.inner.reach(system, controller, initial_set, t0)
            for k, R in enumerate(fresh):
                if k < stored:
                    continue  # recomputing a cached prefix: the backend is lazy, not resumable
                if self.max_sets is None or len(sets) < self.max_sets:
                    sets.append(R)
                    self.memory[key] = sets
                yield R
        finally:
            if len(sets) > stored:
                self.memory[key] = sets
                self._store(key, sets)

    # ---- disk --------------------------------------------------------------------------------
    def _path(self, key: str) -> Path:
        assert self.directory is not None
        return self.directory / key[:2] / f"{key}.pkl"

    def _load(self, key: str) -> list[ConvexSet] | None:
        if self.directory is None:
            return None
        path = self._path(key)
        try:
            entry = pickle.loads(_read_regular(path))
            payload = entry["sets"]
            if entry["key"] != key or hashlib.sha256(payload).hexdigest() != entry["digest"]:
                raise ValueError("key or digest mismatch")
            sets = pickle.loads(payload)
            if not isinstance(sets, list) or not all(isinstance(s, ConvexSet) for s in sets):
                raise ValueError("not a list of sets")
            return sets
        except FileNotFoundError:
            return None
        except Exception as exc:  # noqa: BLE001 - any unreadable entry is recomputed, never trusted
            self.stats["corrupt"] += 1
            log.warning("reach cache entry %s is corrupt (%s): recomputing", path.name, exc)
            with contextlib.suppress(OSError):  # a directory in its place, or a read-only cache: left as it is
                path.unlink(missing_ok=True)
            return None

    def _store(self, key: str, sets: list[ConvexSet]) -> None:
        if self.directory is None:
            return
        path = self._path(key)
        if path.exists() and not path.is_file():
            return  # a directory or a pipe in the entry's place (reported when loading): left alone
        existing = self._load(key)
        if existing is not None and len(existing) >= len(sets):
            return
        payload = pickle.dumps(sets)
        entry = pickle.dumps({"key": key, "digest": hashlib.sha256(payload).hexdigest(), "sets": payload})
        tmp = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".pkl")
            with os.fdopen(fd, "wb") as fh:
                fh.write(entry)
            os.replace(tmp, path)
        except OSError as exc:
            log.warning("could not write reach cache entry %s: %s", path, exc)
            if tmp is not None:
                Path(tmp).unlink(missing_ok=True)


def _read_regular(path: Path) -> bytes:
    """The bytes of the regular file at path; a ValueError for anything else (a named pipe, a device, a
    directory), opened without blocking so that a pipe nobody writes cannot hang the run."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ValueError("not a regular file")
        return fh.read()


def uncached(backend: ReachBackend) -> ReachBackend:
    """The backend behind a cache (for one-off computations not worth caching), else the backend itself."""
    return backend.inner if isinstance(backend, CachedReach) else backend
