"""A tracking service: one background process that serves the tracked runs of many single runs in turn,
so that the tracker's import and store (mlflow: about 5 s of CPU) are paid once, not by every run; it draws
their figures too (a figure session, nnltl.figures.worker), with matplotlib imported once.

A run connects over a Unix socket in a private folder (`tracking.service_dir`, mode 0700), sends its
tracker (pickled, not started) and then makes its calls as it would on the forked tracker of
nnltl.track.worker, over the same connection and with the same endings: `finish` waits for the
tracker's warnings; after an interrupt the run leaves at once; a run that vanishes is closed KILLED.

A session whose first message is not a tracker is a job that serves itself (`job.serve(conn, lock)`, under a
lock that lets one such job run at a time): a run's figures (nnltl.figures.worker.FigureRequest: its outcome
comes next, the paths of the figures go back), drawn with matplotlib imported once for all runs.

One service per *key*: the Python interpreter, its sys.path, the working directory, the tracker's
class, the source of nnltl and its plugins (and of the tracker's module), the installed versions of what the tracker requires and
the environment variables it reads (`service_env` prefixes, e.g. MLFLOW_). A run whose key differs
(other code, another folder, another token) starts its own. The first run of a key starts the service
(`python -m nnltl.track.service serve`, a new session, its output in <service_dir>/tracker-KEY.log) and
waits only until it listens; the service ends after `tracking.service_idle_s` seconds with no run.
Sessions are served in threads, their calls one at a time. A store the service keeps open (an SQLite
file: `Tracker.store_identity`) must still be the one it opened: if the file was deleted or replaced,
the service refuses the run and retires (it removes its socket and ends once its runs are done), so
that the next run starts a service that opens the file now there. Anything that keeps a run from the
service makes the run fall back to a tracker process of its own (nnltl.track.worker), and so does a run
whose service ends before the run does (killed, stopped): it finishes its tracked run in a process of its own.

Every service registers in <default_dir>/services/PID.json and holds a lock on that file while it lives, so
that `python -m nnltl.track.service status` lists this user's services (a dead one's entry is removed) and
`stop` ends this checkout's, or one named by key or PID; a service says in its log when and why it stops.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import functools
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
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from nnltl.track.calls import collect_tracker_warnings, serve_calls
from nnltl.track.tracker import Tracker

log = logging.getLogger("nnltl.track.tracker")
PACKAGES = ("nnltl", "nnltl_plugins")  # the source of every module of these is in the key: the service runs their code
POLL_S = 0.5  # how often an idle service looks at the clock
REPLY_S = 10.0  # longest wait for a service to take a run (it answers in milliseconds)
STOP_S = 60.0  # longest wait of the stop command for a service to end (it ends in well under a second)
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
    prefixes = tuple(tracker.service_env)
    from nnltl.config.environment import distribution_version

    versions = {name: distribution_version(name) for name in tracker.requires}
    digest = hashlib.sha256(
        json.dumps(
            {
                "python": sys.executable,
                "path": sys.path,
                "cwd": os.getcwd(),
                "class": f"{cls.__module__}.{cls.__qualname__}",
                "versions": versions,
                "env": sorted((k, v) for k, v in os.environ.items() if k.startswith(prefixes)),
            }
        ).encode()
    )
    digest.update(_source_digest())
    digest.update(Path(inspect.getfile(sys.modules[cls.__module__])).read_bytes())
    return digest.hexdigest()[:20]


@functools.cache
def _source_digest() -> bytes:
    """The SHA-256 of the source of every module of PACKAGES (about a hundred files: milliseconds)."""
    digest = hashlib.sha256()
    for name in PACKAGES:
        package = sys.modules.get(name) or __import__(name)
        assert package.__file__ is not None  # a regular package, imported from its source files
        for source in sorted(Path(package.__file__).parent.rglob("*.py")):
            digest.update(os.fsencode(source.name) + source.read_bytes())
    return digest.digest()


def figure_service(tracker: Tracker) -> Callable[[Any], Connection] | None:
    """Opens figure sessions with the running service of the tracker's key (what FigureWorker.prepare takes),
    never starting one (ConnectionError: none listens); None unless the tracker tracks through a service
    (`service_idle_s` > 0). A service still starting imports the tracker's library: a run that finds none draws
    its figures in a child of its own, beside that import, and the next run finds the service up."""
    idle_s = float(getattr(tracker, "service_idle_s", 0.0))
    if idle_s <= 0:
        return None
    folder = getattr(tracker, "service_dir", None)
    return functools.partial(
        connect, tracker, Path(str(folder)).expanduser().absolute() if folder else default_dir(), idle_s, start=False
    )


def connect(tracker: Tracker, folder: Path, idle_s: float, job: Any = None, start: bool = True) -> Connection:
    """A session with the service of the tracker's key in `folder` (started first if none listens and `start`),
    the tracker (or a `job` that serves itself, see the module docstring) already sent. OSError (or pickle's
    errors) when there can be none."""
    folder = private_dir(folder)
    key = service_key(tracker)
    address = folder / f"tracker-{key}.sock"
    if len(os.fsencode(address)) > SOCKET_PATH_MAX:
        raise OSError(
            f"the socket path {address} is longer than a Unix socket allows ({SOCKET_PATH_MAX} bytes): "
            "choose a shorter tracking.service_dir"
        )
    payload = pickle.dumps(tracker if job is None else job)
    with open(folder / f"tracker-{key}.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # one starter at a time; a service closing takes it too
        conn = _dial(address)
        if conn is None and not start:
            raise ConnectionError(f"no tracking service listens at {address}")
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
        raise ConnectionError(
            f"the tracking service at {address} has another store file open at this path "
            "(deleted or replaced since); a new service starts with the next run"
        )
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
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "nnltl.track.service",
                "serve",
                str(address),
                "--idle-s",
                repr(float(idle_s)),
                "--ready-fd",
                str(ready_w),
                "--sys-path",
                json.dumps(sys.path),
            ],
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
            pass_fds=(ready_w,),
            start_new_session=True,
            close_fds=True,
        )
    os.close(ready_w)
    with os.fdopen(ready_r, "rb") as ready:
        if ready.read(1) != b"1":
            raise ConnectionError(f"the tracking service did not start (see {log_file})")


class _Stop(Exception):
    """Ends the service's main loop; its message is the reason, for the log."""


class _Service:
    """The service's state: its open sessions and when the last one ended."""

    def __init__(self, address: Path, idle_s: float) -> None:
        self.address, self.idle_s = address, idle_s
        self.calls = threading.Lock()  # a tracker call at a time: trackers need not be thread-safe
        self.jobs = threading.Lock()  # one job (a run's figures) at a time: matplotlib is not thread-safe
        self.sessions: dict[int, tuple[Tracker | None, bool]] = {}  # thread id -> (its tracker, finished)
        self.guard = threading.Lock()
        self.last_end = time.monotonic()
        self.stores: dict[str, Any] = {}  # store name -> the identity of the content this process opened
        self.retired = False  # a store's file changed: serve no new run, end when the open ones are done
        self.own: int | None = None  # the inode of the socket file this service bound
        self.stop_reason: str | None = None  # set by the stop command; the main loop ends on it

    def session(self, conn: Connection) -> None:
        ident = threading.get_ident()
        served = False
        try:
            payload = conn.recv_bytes()
            if payload in (STATUS, STOP):  # a command of `python -m nnltl.track.service`, not a run
                conn.send(self.status())
                if payload == STOP:
                    self.stop_reason = "the stop command"
                return
            job = pickle.loads(payload)
            tracker = job if isinstance(job, Tracker) else None
            if not self._admit(tracker):
                conn.send("stale")
                return
            conn.send("ok")
            served = True
            with self.guard:
                self.sessions[ident] = (tracker, False)
            if tracker is None:
                job.serve(conn, self.jobs)
            else:
                serve_calls(tracker, conn, self.calls, lambda: self._finished(ident))
        except Exception as exc:  # noqa: BLE001 - one broken session must not end the others
            log.warning("tracking service: a session failed: %s: %s", type(exc).__name__, exc)
        finally:
            conn.close()
            if served:
                with self.guard:
                    self.sessions.pop(ident, None)
                    self.last_end = time.monotonic()

    def status(self) -> dict[str, Any]:
        """What `status` shows of this service: its open runs and how long it has been idle."""
        with self.guard:
            runs = len(self.sessions)
            idle_for = None if runs else time.monotonic() - self.last_end
        return {"pid": os.getpid(), "runs": runs, "idle_for": idle_for, "idle_s": self.idle_s, "retired": self.retired}

    def _admit(self, tracker: Tracker | None) -> bool:
        """True unless the service retires or the tracker's store is one this process opened and its identity has
        changed since (then the service retires: it stops taking runs, so the next one starts a service that opens
        the store anew). A job (no tracker) is taken unless the service retires."""
        store = tracker.store_identity() if tracker is not None else None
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

    def close_open_runs(self) -> int:
        """The runs still open when the service is stopped: closed KILLED (a run that goes on finishes its tracked
        run itself, nnltl.track.worker); how many."""
        with self.guard:
            open_runs = [
                tracker for tracker, finished in self.sessions.values() if tracker is not None and not finished
            ]
        for tracker in open_runs:
            with self.calls:
                tracker.finish("KILLED")
        return len(open_runs)


def serve(address: Path, idle_s: float, ready_fd: int) -> None:
    """The service's main loop: listen, say so on ready_fd, serve sessions until idle_s without one (or a stop
    command, or SIGTERM); the log says when and why it stopped."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop_on_signal)
    collect_tracker_warnings()
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(str(address))
    listener.listen(16)
    service = _Service(address, idle_s)
    service.own = os.stat(address).st_ino
    entry = _register(address, idle_s)
    os.write(ready_fd, b"1")
    os.close(ready_fd)
    _say(f"listening at {address} (it ends after {idle_s:g} idle seconds)")
    reason, code = "", 0
    try:
        while not reason:
            if select.select([listener], [], [], POLL_S)[0]:
                _accept(listener, service)
            elif service.stop_reason:
                reason = service.stop_reason
            elif service.idle():
                reason = _close_if_idle(listener, service) or ""
    except _Stop as stop:
        reason = str(stop)
    except Exception as exc:  # said in the log, which is all a user of a background process sees
        reason, code = f"error: {type(exc).__name__}: {exc}", 1
        log.exception("tracking service failed")
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second signal must not cut the closing short
        closed = service.close_open_runs()
        _remove_socket(service)
        listener.close()
        _say(f"stopped: {reason or 'interrupted'}" + (f" ({closed} open run(s) closed KILLED)" if closed else ""))
        if entry is not None:
            entry.unlink(missing_ok=True)  # its lock, held until the process has ended, tells `stop` it has
    sys.exit(code)


def _stop_on_signal(signum: int, frame: Any) -> None:
    raise _Stop(f"signal {signal.Signals(signum).name}")


def _say(line: str) -> None:
    """One line of the service's log (its standard output), stamped with the time and its PID."""
    print(f"{time.strftime('%Y-%m-%d %H:%M:%S')} tracking service {os.getpid()} {line}", flush=True)


def _accept(listener: socket.socket, service: _Service) -> None:
    sock, _ = listener.accept()
    threading.Thread(target=service.session, args=(Connection(sock.detach()),), daemon=True).start()


def _close_if_idle(listener: socket.socket, service: _Service) -> str | None:
    """Stop listening, under the starters' lock so that no run connects meanwhile, and say why; None if a run
    just connected."""
    if not service.address.parent.is_dir():  # its folder was removed: no run can reach it any more
        listener.close()
        return "its folder was removed"
    with open(service.address.with_suffix(".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        listener.setblocking(False)
        try:
            _accept(listener, service)  # a run that connected before the lock was taken
            listener.setblocking(True)
            return None
        except BlockingIOError:
            pass
        _remove_socket(service, locked=True)
        listener.close()
    if service.retired:
        return "retired (its store file was deleted or replaced) and its last run ended"
    return f"idle timeout ({service.idle_s:g} s without a run)"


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


def registry_dir() -> Path:
    """Where every service of this user registers, whatever its folder: <default_dir>/services."""
    return default_dir() / "services"


def _register(address: Path, idle_s: float) -> Path | None:
    """Write this service's entry (PID.json) and hold a lock on it while the process lives: a reader that can take
    the lock knows the entry's service is dead (the kernel frees the lock with the process, whatever killed it).
    None when the registry cannot be written (the service still serves; `status` does not list it). The file stays
    open (and locked) until the process ends."""
    from nnltl.config.paths import PROJECT_ROOT

    entry = {
        "pid": os.getpid(),
        "key": address.stem.removeprefix("tracker-"),
        "address": str(address),
        "folder": str(address.parent),
        "checkout": str(PROJECT_ROOT),
        "cwd": os.getcwd(),
        "idle_s": idle_s,
        "started": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    try:
        private_dir(default_dir())  # first: made as a parent of the registry, the default service folder would be
        # left open to others (0755), and every later run with it refused by private_dir (a fork of its own instead)
        folder = private_dir(registry_dir())
        path, part = folder / f"{os.getpid()}.json", folder / f"{os.getpid()}.json.part"
        # a bare descriptor, which no Python object closes (freeing the lock) before the process is gone
        fd = os.open(part, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        fcntl.flock(fd, fcntl.LOCK_EX)
        os.write(fd, json.dumps(entry).encode())
        os.replace(part, path)  # the same file, locked: a reader never sees it unlocked or half written
    except OSError as exc:
        _say(f"not registered ({exc}): `status` does not list it")
        return None
    return path


def services() -> list[dict[str, Any]]:
    """The live services of this user, each its registry entry and, when its socket answers, its status
    (`state`: serving, idle or retiring); the entries of dead services are removed."""
    found = []
    folder = registry_dir()
    for path in sorted(folder.glob("*.json")) if folder.is_dir() else ():
        with contextlib.suppress(OSError, ValueError):
            if not _held(path):  # its service died without removing its entry (SIGKILL)
                path.unlink(missing_ok=True)
                continue
            entry = json.loads(path.read_text())
            found.append({**entry, **_ask(Path(entry["address"]), STATUS)})
    for service in found:
        service["state"] = "retiring" if service.get("retired", True) else "serving" if service["runs"] else "idle"
    return found


def _held(entry: Path) -> bool:
    """True while the service of a registry entry lives (it holds the entry's lock)."""
    with open(entry) as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
    return False


def _ask(address: Path, command: bytes) -> dict[str, Any]:
    """The status a service answers to `command` on its socket; {} if its socket is gone (a retiring service)
    or does not answer."""
    conn = _dial(address)
    if conn is None:
        return {}
    with conn:
        conn.send_bytes(command)
        return conn.recv() if conn.poll(REPLY_S) else {}


def stop(service: dict[str, Any]) -> bool:
    """Stop a service listed by services(): the stop command on its socket, else (retiring: no socket) SIGTERM;
    True once its process has ended (its entry's lock is free), within STOP_S."""
    try:
        handle = open(registry_dir() / f"{service['pid']}.json")  # noqa: SIM115 - the `with` below, once it exists
    except FileNotFoundError:  # it ended meanwhile
        return True
    with handle:
        if not _ask(Path(service["address"]), STOP):
            with contextlib.suppress(ProcessLookupError):
                os.kill(service["pid"], signal.SIGTERM)  # its entry is locked: this PID is the service
        deadline = time.monotonic() + STOP_S
        while time.monotonic() < deadline:
            try:
                fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
                return True
            except BlockingIOError:
                time.sleep(0.1)
    return False


STATUS, STOP = b"status", b"stop"  # a command's first message to a service (a run's is its pickled tracker)


class _Parser(argparse.ArgumentParser):
    """Bad usage is one line `error: ...` on stderr and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"error: {message} (see --help)\n")


def main(argv: list[str] | None = None) -> int:
    """`python -m nnltl.track.service status|stop|serve`."""
    from nnltl.config.paths import PROJECT_ROOT

    parser = _Parser(
        prog="python -m nnltl.track.service",
        description=(
            "The tracking service: a background process that the first tracked run starts and later runs of the "
            "same checkout reuse (mlflow imported and its store opened once); it ends after tracking.service_idle_s "
            "seconds without a run. Its log: tracker-KEY.log in its folder (tracking.service_dir)."
        ),
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="{status,stop,serve}")
    commands.add_parser(
        "status",
        help="list this user's tracking services: PID, key, state, idle time, folder, checkout",
        description="List this user's tracking services (of every checkout and folder).",
    )
    stopping = commands.add_parser(
        "stop",
        help="stop this checkout's tracking services, or the one named by key or PID",
        description="Stop tracking services: by default those of this checkout "
        f"({PROJECT_ROOT}). A run a service was serving goes on and finishes "
        "its tracked run itself.",
    )
    which = stopping.add_mutually_exclusive_group()
    which.add_argument(
        "service",
        nargs="?",
        metavar="KEY|PID",
        help="the service's key (or its start) or its PID, as `status` shows them",
    )
    which.add_argument("--all", action="store_true", help="every tracking service of this user")
    serving = commands.add_parser("serve", help="run a service (what a tracked run starts; not for direct use)")
    serving.add_argument("address", type=Path)
    serving.add_argument("--idle-s", type=float, required=True)
    serving.add_argument("--ready-fd", type=int, required=True)
    serving.add_argument("--sys-path", type=json.loads, required=True)
    args = parser.parse_args(argv)
    if args.command == "serve":
        logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(message)s")
        sys.path[:] = args.sys_path  # the starting run's: its trackers unpickle here
        serve(args.address, args.idle_s, args.ready_fd)
    found = services()
    if args.command == "status":
        _print_table(found)
        return 0
    if args.all:
        chosen = found
    elif args.service is None:
        chosen = [s for s in found if s["checkout"] == str(PROJECT_ROOT)]
    else:
        chosen = [s for s in found if str(s["pid"]) == args.service or s["key"].startswith(args.service)]
        if len(chosen) != 1:
            parser.exit(
                2,
                f"error: {'no' if not chosen else 'more than one'} tracking service of this user has the "
                f"{'PID' if args.service.isdigit() else 'key'} {args.service} (`status` lists them)\n",
            )
    if not chosen:
        print(f"no tracking service of this checkout ({PROJECT_ROOT}) is running")
    code = 0
    for service in chosen:
        ended = stop(service)
        code = code or (0 if ended else 1)
        print(
            f"{'stopped' if ended else 'still ending after the stop command:'} tracking service {service['pid']} "
            f"(key {service['key']}, folder {service['folder']})"
        )
    return code


def _print_table(found: list[dict[str, Any]]) -> None:
    if not found:
        print("no tracking service of this user is running")
        return
    rows = [("PID", "KEY", "STATE", "IDLE", "RUNS", "FOLDER", "CHECKOUT")]
    for s in found:
        idle = f"{s['idle_for']:.0f} s of {s['idle_s']:g}" if s.get("idle_for") is not None else "-"
        rows.append((str(s["pid"]), s["key"], s["state"], idle, str(s.get("runs", "?")), s["folder"], s["checkout"]))
    widths = [max(len(row[k]) for row in rows) for k in range(len(rows[0]) - 1)]
    for row in rows:
        print("  ".join(cell.ljust(width) for cell, width in zip(row[:-1], widths, strict=True)) + "  " + row[-1])


if __name__ == "__main__":
    sys.exit(main())
