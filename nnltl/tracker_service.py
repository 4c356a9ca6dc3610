"""A tracking service: one background process that serves the tracked runs of many single runs in turn,
so that the tracker's import and store (mlflow: about 5 s of CPU) are paid once, not by every run.

A run connects over a Unix socket in a private folder (`tracking.service_dir`, mode 0700), sends its
tracker (pickled, not started) and then makes its calls as it would on the forked tracker of
nnltl.tracker_worker, over the same connection and with the same endings: `finish` waits for the
tracker's warnings; after an interrupt the run leaves at once; a run that vanishes is closed KILLED.

One service per *key*: the Python interpreter, its sys.path, the working directory, the tracker's
class, the source of the modules involved, the installed versions of what the tracker requires and
the environment variables it reads (`service_env` prefixes, e.g. MLFLOW_). A run whose key differs
(other code, another folder, another token) starts its own. The first run of a key starts the service
(`python -m nnltl.tracker_service`, a new session, its output in <service_dir>/tracker-KEY.log) and
waits only until it listens; the service ends after `tracking.service_idle_s` seconds with no run.
Sessions are served in threads, their calls one at a time. A store the service keeps open (an SQLite
file: `Tracker.store_identity`) must still be the one it opened: if the file was deleted or replaced,
the service refuses the run and retires (it removes its socket and ends once its runs are done), so
that the next run starts a service that opens the file now there. Anything that keeps a run from the
service makes the run fall back to a tracker process of its own (nnltl.tracker_worker).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import inspect
import json
import logging
import os
import pickle
import select
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import threading
import time
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from nnltl.tracking import Tracker

log = logging.getLogger("nnltl.tracking")
MODULES = ("nnltl.tracking", "nnltl.tracker_worker", "nnltl.tracker_service")  # their source is in the key
POLL_S = 0.5  # how often an idle service looks at the clock
REPLY_S = 10.0  # longest wait for a service to take a run (it answers in milliseconds)
SOCKET_PATH_MAX = 107  # bytes of a Unix socket's path (Linux: 108 with the final NUL)


def default_dir() -> Path:
    """$XDG_RUNTIME_DIR/nnltl, else <tmp>/nnltl-<uid>."""
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    return Path(runtime) / "nnltl" if runtime else Path(tempfile.gettempdir()) / f"nnltl-{os.getuid()}"


def private_dir(folder: Path) -> Path:
    """`folder`, created with mode 0700; OSError unless it is this user's and closed to others (a socket
    that takes pickles must not be reachable by anyone else)."""
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    info = folder.stat()
    if info.st_uid != os.getuid() or info.st_mode & 0o077:
        raise PermissionError(f"{folder} must belong to this user with mode 0700 (it is {stat.filemode(info.st_mode)})")
    return folder


def service_key(tracker: Tracker) -> str:
    """The hex digest of what a service must share with a run to serve it (see the module docstring)."""
    cls = type(tracker)
    sources = [inspect.getfile(sys.modules[name]) for name in (*MODULES, cls.__module__) if name in sys.modules]
    prefixes = tuple(tracker.service_env)
    from nnltl.results import distribution_version  # a run has it imported; the service itself never needs it

    versions = {name: distribution_version(name) for name in tracker.requires}
    digest = hashlib.sha256(json.dumps({
        "python": sys.executable, "path": sys.path, "cwd": os.getcwd(), "class": f"{cls.__module__}.{cls.__qualname__}",
        "versions": versions, "env": sorted((k, v) for k, v in os.environ.items() if k.startswith(prefixes)),
    }).encode())
    for source in sorted(set(sources)):
        digest.update(Path(source).read_bytes())
    return digest.hexdigest()[:20]


def connect(tracker: Tracker, folder: Path, idle_s: float) -> Connection:
    """A session with the service of the tracker's key in `folder` (started first if none listens), the
    tracker already sent. OSError (or pickle's errors) when there can be none."""
    folder = private_dir(folder)
    key = service_key(tracker)
    address = folder / f"tracker-{key}.sock"
    if len(os.fsencode(address)) > SOCKET_PATH_MAX:
        raise OSError(f"the socket path {address} is longer than a Unix socket allows ({SOCKET_PATH_MAX} bytes): "
                      "choose a shorter tracking.service_dir")
    payload = pickle.dumps(tracker)
    with open(folder / f"tracker-{key}.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one starter at a time; a service closing takes it too
        conn = _dial(address)
        if conn is None:
            address.unlink(missing_ok=True)  # a service that died without removing its socket
            _start(address, folder / f"tracker-{key}.log", idle_s)
            conn = _dial(address)
            if conn is None:
                raise ConnectionError(f"the tracking service at {address} does not answer")
    conn.send_bytes(payload)  # the lock is free: a service refusing this run takes it to remove its socket
    if not conn.poll(REPLY_S):
        conn.close()
        raise ConnectionError(f"the tracking service at {address} did not answer within {REPLY_S:g} s")
    if conn.recv() != "ok":  # the store's file changed under the service: it retires, this run tracks alone
        conn.close()
        raise ConnectionError(f"the tracking service at {address} has another store file open at this path "
                              "(deleted or replaced since); a new service starts with the next run")
    return conn


def _dial(address: Path) -> Connection | None:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.connect(str(address))
    except (FileNotFoundError, ConnectionRefusedError):
        sock.close()
        return None
    return Connection(sock.detach())


def _start(address: Path, log_file: Path, idle_s: float) -> None:
    """Start a service (a fresh interpreter in its own session, so that Ctrl-C and a terminal's hangup
    do not reach it) and return once it listens."""
    ready_r, ready_w = os.pipe()
    with open(log_file, "ab") as out:
        subprocess.Popen([sys.executable, "-m", "nnltl.tracker_service", str(address), repr(float(idle_s)), str(ready_w),
                          json.dumps(sys.path)], stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                         pass_fds=(ready_w,), start_new_session=True, close_fds=True)
    os.close(ready_w)
    with os.fdopen(ready_r, "rb") as ready:
        if ready.read(1) != b"1":
            raise ConnectionError(f"the tracking service did not start (see {log_file})")


class _Service:
    """The service's state: its open sessions and when the last one ended."""

    def __init__(self, address: Path, idle_s: float) -> None:
        self.address, self.idle_s = address, idle_s
        self.calls = threading.Lock()  # a tracker call at a time: trackers need not be thread-safe
        self.sessions: dict[int, tuple[Tracker | None, bool]] = {}  # thread id -> (its tracker, finished)
        self.guard = threading.Lock()
        self.last_end = time.monotonic()
        self.stores: dict[str, Any] = {}  # store name -> the identity of the content this process opened
        self.retired = False  # a store's file changed: serve no new run, end when the open ones are done
        self.own: int | None = None  # the inode of the socket file this service bound

    def session(self, conn: Connection) -> None:
        from nnltl.tracker_worker import serve_calls

        ident = threading.get_ident()
        try:
            tracker = pickle.loads(conn.recv_bytes())
            if not self._admit(tracker):
                conn.send("stale")
                return
            conn.send("ok")
            with self.guard:
                self.sessions[ident] = (tracker, False)
            serve_calls(tracker, conn, self.calls, lambda: self._finished(ident))
        except Exception as exc:  # noqa: BLE001 - one broken session must not end the others
            log.warning("tracking service: a session failed: %s: %s", type(exc).__name__, exc)
        finally:
            conn.close()
            with self.guard:
                self.sessions.pop(ident, None)
                self.last_end = time.monotonic()

    def _admit(self, tracker: Tracker) -> bool:
        """True unless the tracker's store is one this process opened and its identity has changed since (then
        the service retires: it stops taking runs, so the next one starts a service that opens the store anew)."""
        store = tracker.store_identity()
        with self.guard:
            if self.retired:
                return False
            stale = store is not None and store[0] in self.stores and self.stores[store[0]] != store[1]
            self.retired = stale
        if stale:  # at once, so that the very next run starts a new service
            _remove_socket(self)
        return not stale

    def _finished(self, ident: int) -> None:
        with self.guard:
            tracker, _ = self.sessions.get(ident, (None, False))
            self.sessions[ident] = (tracker, True)
        store = tracker.store_identity() if tracker is not None else None
        if store is not None:  # after the run: the store exists now (its first run created it)
            with self.guard:
                self.stores.setdefault(store[0], store[1])

    def idle(self) -> bool:
        with self.guard:
            return not self.sessions and (self.retired or time.monotonic() - self.last_end >= self.idle_s)

    def close_open_runs(self) -> None:
        """The runs still open when the service is stopped: closed KILLED."""
        with self.guard:
            open_runs = [tracker for tracker, finished in self.sessions.values() if tracker is not None and not finished]
        for tracker in open_runs:
            with self.calls:
                tracker.finish("KILLED")


def serve(address: Path, idle_s: float, ready_fd: int) -> None:
    """The service's main loop: listen, say so on ready_fd, serve sessions until idle_s without one."""
    from nnltl.tracker_worker import collect_tracker_warnings

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(0))
    collect_tracker_warnings()
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(str(address))
    listener.listen(16)
    service = _Service(address, idle_s)
    service.own = os.stat(address).st_ino
    os.write(ready_fd, b"1")
    os.close(ready_fd)
    print(f"{time.strftime('%Y-%m-%d %H:%M:%S')} tracking service {os.getpid()} listening at {address} "
          f"(it ends after {idle_s:g} idle seconds)", flush=True)
    try:
        while True:
            if select.select([listener], [], [], POLL_S)[0]:
                _accept(listener, service)
            elif service.idle() and _close_if_idle(listener, service):
                return
    finally:  # idle, or SIGTERM
        service.close_open_runs()
        _remove_socket(service)
        listener.close()


def _accept(listener: socket.socket, service: _Service) -> None:
    sock, _ = listener.accept()
    threading.Thread(target=service.session, args=(Connection(sock.detach()),), daemon=True).start()


def _close_if_idle(listener: socket.socket, service: _Service) -> bool:
    """Stop listening, under the starters' lock so that no run connects meanwhile; False if one just did."""
    if not service.address.parent.is_dir():  # its folder was removed: no run can reach it any more
        listener.close()
        return True
    with open(service.address.with_suffix(".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        listener.setblocking(False)
        try:
            _accept(listener, service)  # a run that connected before the lock was taken
            listener.setblocking(True)
            return False
        except BlockingIOError:
            pass
        _remove_socket(service, locked=True)
        listener.close()
    return True


def _remove_socket(service: _Service, locked: bool = False) -> None:
    """Remove the socket file if it is still this service's (a new service may have bound the path since),
    under the starters' lock unless the caller holds it."""
    if not service.address.parent.is_dir():
        return
    with contextlib.nullcontext() if locked else open(service.address.with_suffix(".lock"), "a") as lock:
        if lock is not None:
            fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if os.stat(service.address).st_ino == service.own:
                service.address.unlink()
        except FileNotFoundError:
            pass


if __name__ == "__main__":
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(message)s")
    sys.path[:] = json.loads(sys.argv[4])  # the starting run's: its trackers unpickle here
    serve(Path(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]))
