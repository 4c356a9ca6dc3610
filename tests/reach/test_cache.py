"""The reach-result cache: hits equal recomputation, disk entries survive runs, corruption is detected."""

import multiprocessing as mp
import os
import pickle
import threading

import numpy as np
import pytest

from nnltl.reach.cache import CachedReach
from nnltl.sets import Box
from nnltl_plugins.reach.interval import IntervalReach
from tests.helpers import random_controller, random_system


def take(iterator, n):
    out = [next(iterator) for _ in range(n)]
    iterator.close()
    return out


def problem(seed=0):
    rng = np.random.default_rng(seed)
    return random_system(rng, 3, 2), random_controller(rng, 3, 2), Box([0, 0, 0], [0.3, 0.2, 0.1])


def same(a, b):
    return len(a) == len(b) and all(x.to_dict() == y.to_dict() for x, y in zip(a, b, strict=True))


def test_hits_return_the_sets_of_a_recomputation():
    system, ctrl, x0 = problem()
    cache = CachedReach(IntervalReach())
    first = take(cache.reach(system, ctrl, x0), 4)
    again = take(cache.reach(system, ctrl, x0), 6)  # 4 from the cache, 2 computed
    fresh = take(IntervalReach().reach(system, ctrl, x0), 6)
    assert same(again, fresh) and same(first, fresh[:4])
    assert cache.stats["hits"] == 1 and cache.stats["misses"] == 1


def test_a_long_computation_caches_only_its_first_max_sets_steps():
    system, ctrl, x0 = problem()
    cache = CachedReach(IntervalReach(), max_sets=3)
    first = take(cache.reach(system, ctrl, x0), 8)
    (stored,) = cache.memory.values()
    again = take(cache.reach(system, ctrl, x0), 8)  # 3 from the cache, 5 recomputed
    assert len(stored) == 3 and same(again, first) and same(first, take(IntervalReach().reach(system, ctrl, x0), 8))


def test_key_separates_settings_controllers_and_sets():
    system, ctrl, x0 = problem()
    other_ctrl = problem(1)[1]
    a, b = CachedReach(IntervalReach()), CachedReach(IntervalReach(round_off_abs=1e-6))
    keys = {
        a.key(system, ctrl, x0, 0),
        b.key(system, ctrl, x0, 0),
        a.key(system, other_ctrl, x0, 0),
        a.key(system, ctrl, Box([0, 0, 0], [0.3, 0.2, 0.2]), 0),
    }
    assert len(keys) == 4


def test_disk_entries_are_shared_across_instances(tmp_path):
    system, ctrl, x0 = problem()
    take(CachedReach(IntervalReach(), tmp_path).reach(system, ctrl, x0), 5)
    reader = CachedReach(IntervalReach(), tmp_path)
    got = take(reader.reach(system, ctrl, x0), 5)
    assert reader.stats["disk_hits"] == 1 and same(got, take(IntervalReach().reach(system, ctrl, x0), 5))


def test_a_corrupt_entry_is_detected_and_recomputed(tmp_path):
    system, ctrl, x0 = problem()
    writer = CachedReach(IntervalReach(), tmp_path)
    take(writer.reach(system, ctrl, x0), 3)
    (path,) = list(tmp_path.rglob("*.pkl"))
    entry = pickle.loads(path.read_bytes())
    tampered = pickle.dumps([Box([0, 0, 0], [1e-3, 1e-3, 1e-3])] * 3)  # wrong sets, stale digest
    path.write_bytes(pickle.dumps({**entry, "sets": tampered}))
    reader = CachedReach(IntervalReach(), tmp_path)
    got = take(reader.reach(system, ctrl, x0), 3)
    assert reader.stats["corrupt"] == 1 and same(got, take(IntervalReach().reach(system, ctrl, x0), 3))
    path.write_bytes(b"garbage")
    assert same(take(CachedReach(IntervalReach(), tmp_path).reach(system, ctrl, x0), 3), got)


def _worker(directory, steps):
    system, ctrl, x0 = problem()
    take(CachedReach(IntervalReach(), directory).reach(system, ctrl, x0), steps)


@pytest.mark.slow  # > 10 s: the full suite (make test) runs it
def test_parallel_writers_leave_a_valid_entry(tmp_path):
    procs = [mp.get_context("spawn").Process(target=_worker, args=(str(tmp_path), 3 + k)) for k in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    assert all(p.exitcode == 0 for p in procs)
    system, ctrl, x0 = problem()
    reader = CachedReach(IntervalReach(), tmp_path)
    got = take(reader.reach(system, ctrl, x0), 3)
    assert reader.stats["disk_hits"] == 1 and reader.stats["corrupt"] == 0
    assert not list(tmp_path.rglob(".tmp-*"))
    assert same(got, take(IntervalReach().reach(system, ctrl, x0), 3))


def warnings_of(caplog):
    return [r.getMessage() for r in caplog.records if r.name == "nnltl.reach.cache" and r.levelname == "WARNING"]


def test_an_entry_replaced_by_a_directory_is_recomputed_with_one_warning(tmp_path, caplog):
    system, ctrl, x0 = problem()
    take(CachedReach(IntervalReach(), tmp_path).reach(system, ctrl, x0), 3)
    (path,) = list(tmp_path.rglob("*.pkl"))
    path.unlink()
    (path / "inside").mkdir(parents=True)
    reader = CachedReach(IntervalReach(), tmp_path)
    got = take(reader.reach(system, ctrl, x0), 4)
    assert same(got, take(IntervalReach().reach(system, ctrl, x0), 4))
    assert reader.stats["corrupt"] == 1 and path.is_dir()
    (message,) = warnings_of(caplog)
    assert "is corrupt" in message and "recomputing" in message and "\n" not in message


def test_a_cache_dir_under_a_file_warns_once_and_caches_in_memory(tmp_path, caplog):
    system, ctrl, x0 = problem()
    (tmp_path / "a_file").write_text("")
    cache = CachedReach(IntervalReach(), tmp_path / "a_file" / "cache")
    first = take(cache.reach(system, ctrl, x0), 3)  # closing the generator stores: no exception may escape it
    again = take(cache.reach(system, ctrl, x0), 3)
    assert same(first, again) and cache.stats["hits"] == 1 and cache.directory is None
    (message,) = warnings_of(caplog)
    assert message.startswith("cache.dir ") and "cached in memory only" in message and "\n" not in message


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="named pipes are POSIX")
def test_an_entry_replaced_by_a_named_pipe_is_a_miss_with_one_warning_not_a_hang(tmp_path, caplog):
    system, ctrl, x0 = problem()
    take(CachedReach(IntervalReach(), tmp_path).reach(system, ctrl, x0), 3)
    (path,) = list(tmp_path.rglob("*.pkl"))
    path.unlink()
    os.mkfifo(path)
    reader = CachedReach(IntervalReach(), tmp_path)
    got: list = []
    thread = threading.Thread(target=lambda: got.extend(take(reader.reach(system, ctrl, x0), 4)), daemon=True)
    thread.start()
    thread.join(60)
    if thread.is_alive():  # blocked opening the pipe: a writer lets it go before the test fails
        os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
    assert not thread.is_alive() and same(got, take(IntervalReach().reach(system, ctrl, x0), 4))
    assert reader.stats["corrupt"] == 1
    (message,) = warnings_of(caplog)
    assert "not a regular file" in message and "recomputing" in message


def test_code_fingerprint_covers_the_core_modules_that_compute_sets(monkeypatch):
    from nnltl.reach import cache

    full = cache.code_fingerprint.__wrapped__("nnltl_plugins.reach.interval")
    for name in cache._SET_CODE:
        assert (cache.Path(cache.__file__).resolve().parents[1] / name).is_file()
        monkeypatch.setattr(cache, "_SET_CODE", (*tuple(f for f in cache._SET_CODE if f != name), "sets/base.py"))
        assert cache.code_fingerprint.__wrapped__("nnltl_plugins.reach.interval") != full, name
        monkeypatch.undo()
