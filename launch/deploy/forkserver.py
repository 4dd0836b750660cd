"""The fork server: import the heavy modules once, then fork one child per request.

Its protocol with the supervisor (length-prefixed pickle frames over a private socket pair:
``spawn``, ``signal``, ``signal_all``, ``share``, ``exit``; ``ready`` and ``exit`` events), its
life and death rules and the exit codes of a child are in docs/runtime.md, "Fork server".
``share`` stores a value in :mod:`netguide.runtime.shared`, which every child forked afterwards
inherits; a child runs ``target(cfg)`` with ``target`` a ``"module:function"`` name.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import errno
import gc
import importlib
import logging
import os
import pickle
import selectors
import signal
import socket
import struct
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

from netguide.runtime.shared import share

log = logging.getLogger(__name__)

#: thread-count variables of the BLAS/OpenMP libraries numpy may load
BLAS_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "BLIS_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
}
#: imported once in the server, before any fork
DEFAULT_PRELOAD = (
    "msgpack",
    "pydantic",
    "numpy",
    "networkx",
    "zenoh",
    "netguide.runtime.wire.messages",
    "netguide.runtime.transport",
    "netguide.runtime.zenoh_transport",
    "netguide.runtime.deadlines",
)
PR_SET_PDEATHSIG = 1
_HEADER = struct.Struct("!I")
MAX_FRAME = 64 * 1024 * 1024


# -- framing (shared with the supervisor) ----------------------------------------------------


def send_frame(sock: socket.socket, obj: Any) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    sock.sendall(_HEADER.pack(len(data)) + data)


def _recv_exact(sock: socket.socket, n: int) -> bytes | None:
    buf = bytearray()
    while len(buf) < n:
        try:
            part = sock.recv(n - len(buf))
        except InterruptedError:
            continue
        except ConnectionResetError:
            return None
        if not part:
            return None
        buf += part
    return bytes(buf)


def recv_frame(sock: socket.socket) -> Any | None:
    """One frame, or ``None`` at end of stream."""
    head = _recv_exact(sock, _HEADER.size)
    if head is None:
        return None
    (n,) = _HEADER.unpack(head)
    if n > MAX_FRAME:
        raise ValueError(f"fork server frame of {n} bytes")
    body = _recv_exact(sock, n)
    if body is None:
        return None
    return pickle.loads(body)


# -- process plumbing ------------------------------------------------------------------------


def set_parent_death_signal(sig: int = signal.SIGKILL) -> None:
    """Ask the kernel to send ``sig`` to this process when its parent thread exits (Linux)."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"prctl(PR_SET_PDEATHSIG): {os.strerror(err)}")


def die_with_parent(parent_pid: int) -> bool:
    """Have this process SIGKILLed when its parent exits; False if the parent ``parent_pid``
    is gone already (it died before the request took effect)."""
    set_parent_death_signal(signal.SIGKILL)
    return os.getppid() == parent_pid


def resolve_target(name: str) -> Callable[[Any], Any]:
    """``"pkg.mod:func"`` -> the function (imported here, so forks share it)."""
    module, sep, attr = name.partition(":")
    if not sep or not module or not attr or "<" in attr:
        raise ValueError(f"child target {name!r} is not 'module:function'")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"child target {name!r} is not callable")
    return obj


def _sigterm_exit(signum: int, frame: object) -> None:
    raise SystemExit(143)


def _child_main(
    server_pid: int,
    closing: Sequence[int],
    target: Callable[[Any], Any],
    cfg: Any,
    *,
    log_path: str | None,
    env: dict[str, str] | None,
) -> None:
    """Runs in the forked child; never returns."""
    code = 1
    try:
        signal.set_wakeup_fd(-1)
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, _sigterm_exit)
        if not die_with_parent(server_pid):
            os._exit(1)
        for fd in closing:
            with contextlib.suppress(OSError):
                os.close(fd)
        devnull = os.open(os.devnull, os.O_RDONLY)
        os.dup2(devnull, 0)
        os.close(devnull)
        if log_path is not None:
            out = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
            os.dup2(out, 1)
            os.dup2(out, 2)
            os.close(out)
        if env:
            os.environ.update(env)
        import random

        random.seed()
        code = 0
        target(cfg)
    except SystemExit as err:
        code = err.code if isinstance(err.code, int) else (0 if err.code is None else 1)
    except KeyboardInterrupt:
        code = 130
    except BaseException:
        traceback.print_exc()
        code = 1
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)


class _Server:
    def __init__(self, sock: socket.socket, parent_pid: int) -> None:
        self.sock = sock
        self.parent_pid = parent_pid
        self.children: dict[int, str] = {}
        self.targets: dict[str, Callable[[Any], Any]] = {}
        self.wake_r, self.wake_w = os.pipe()
        os.set_blocking(self.wake_r, False)
        os.set_blocking(self.wake_w, False)
        self.stop = False
        self.sel_fd = -1

    def reap(self) -> None:
        while self.children:
            try:
                pid, status = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                return
            if pid == 0:
                return
            name = self.children.pop(pid, "?")
            code = os.waitstatus_to_exitcode(status)
            self.emit({"event": "exit", "pid": pid, "name": name, "returncode": code})

    def emit(self, obj: dict[str, Any]) -> None:
        try:
            send_frame(self.sock, obj)
        except OSError:
            self.stop = True

    def spawn(self, req: dict[str, Any]) -> dict[str, Any]:
        target_name = str(req["target"])
        target = self.targets.get(target_name)
        if target is None:
            target = resolve_target(target_name)
            self.targets[target_name] = target
        sys.stdout.flush()
        sys.stderr.flush()
        me = os.getpid()
        # move everything imported so far out of the collector's reach, so a child's garbage
        # collections do not touch (and copy) the pages it shares with this process
        gc.freeze()
        pid = os.fork()
        if pid == 0:
            _child_main(
                me,
                (self.sock.fileno(), self.wake_r, self.wake_w, self.sel_fd),
                target,
                req.get("cfg"),
                log_path=req.get("log"),
                env=req.get("env"),
            )
        self.children[pid] = str(req.get("name", pid))
        return {"ok": True, "pid": pid}

    def signal_pid(self, pid: int, sig: int) -> dict[str, Any]:
        if pid not in self.children:
            return {"ok": False, "error": f"pid {pid} is not a live child"}
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            return {"ok": False, "error": f"pid {pid} is gone"}
        return {"ok": True}

    def signal_all(self, sig: int) -> dict[str, Any]:
        n = 0
        for pid in list(self.children):
            try:
                os.kill(pid, sig)
                n += 1
            except ProcessLookupError:
                pass
        return {"ok": True, "count": n}

    def handle(self, req: Any) -> None:
        if not isinstance(req, dict):
            return
        op = req.get("op")
        if op == "exit":
            self.stop = True
            return
        try:
            if op == "spawn":
                reply = self.spawn(req)
            elif op == "signal":
                reply = self.signal_pid(int(req["pid"]), int(req["sig"]))
            elif op == "signal_all":
                reply = self.signal_all(int(req["sig"]))
            elif op == "share":
                # this file runs as __main__; children import it under its package name
                share(str(req["key"]), req.get("value"))
                reply = {"ok": True}
            else:
                reply = {"ok": False, "error": f"unknown op {op!r}"}
        except Exception as err:  # report a bad request back instead of dying
            reply = {"ok": False, "error": f"{type(err).__name__}: {err}"}
        reply["id"] = req.get("id")
        self.emit(reply)

    def kill_all(self) -> None:
        self.signal_all(signal.SIGKILL)
        while self.children:
            try:
                pid, _ = os.waitpid(-1, 0)
            except ChildProcessError:
                break
            self.children.pop(pid, None)

    def run(self) -> int:
        signal.signal(signal.SIGCHLD, lambda s, f: None)
        signal.signal(signal.SIGTERM, self._on_term)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.set_wakeup_fd(self.wake_w, warn_on_full_buffer=False)
        sel = selectors.DefaultSelector()
        self.sel_fd = sel.fileno() if hasattr(sel, "fileno") else -1
        sel.register(self.sock, selectors.EVENT_READ, "sock")
        sel.register(self.wake_r, selectors.EVENT_READ, "wake")
        try:
            while not self.stop:
                for key, _ in sel.select():
                    if key.data == "wake":
                        try:
                            while os.read(self.wake_r, 512):
                                pass
                        except BlockingIOError:
                            pass
                        self.reap()
                    else:
                        req = recv_frame(self.sock)
                        if req is None:
                            self.stop = True
                            break
                        self.handle(req)
                self.reap()
        finally:
            self.kill_all()
            sel.close()
        return 0

    def _on_term(self, signum: int, frame: object) -> None:
        self.stop = True


def serve(fd: int, parent_pid: int, preload: Sequence[str], sys_path: Sequence[str]) -> int:
    """The fork server's main loop on the socket ``fd``."""
    if not die_with_parent(parent_pid):
        return 1
    for p in reversed(sys_path):
        sys.path.insert(0, p)
    for k, v in BLAS_ENV.items():
        os.environ.setdefault(k, v)
    t0 = time.perf_counter()
    for name in preload:
        importlib.import_module(name)
    sock = socket.socket(fileno=fd)
    server = _Server(sock, parent_pid)
    server.emit({"event": "ready", "pid": os.getpid(), "preload_s": time.perf_counter() - t0})
    return server.run()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m netguide.launch.deploy.forkserver")
    parser.add_argument("--fd", type=int, required=True)
    parser.add_argument("--parent", type=int, required=True)
    parser.add_argument("--preload", action="append", default=[])
    parser.add_argument("--sys-path", action="append", default=[])
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="forkserver %(levelname)s %(message)s")
    try:
        return serve(args.fd, args.parent, list(DEFAULT_PRELOAD) + args.preload, args.sys_path)
    except OSError as err:
        if err.errno == errno.EPIPE:
            return 0
        raise


if __name__ == "__main__":
    sys.exit(main())
