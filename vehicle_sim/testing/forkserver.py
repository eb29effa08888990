"""A warm parent for subprocess fleets: vehicles in a child process in tens of milliseconds.

A cold ``python -m vehicle_sim.cli.sim`` spends seconds before its first HEARTBEAT (the
interpreter, numpy, numba, the world's kernels from numba's cache).  The fork server, ``python -m
vehicle_sim.testing.forkserver``, started on a test process's first subprocess fleet, pays that
once: it flies one throwaway tick of the default world, says ``ready``, then per request on its
stdin (one JSON line: the ``swarmfire sim`` arguments and a log file) forks a child that runs
``vehicle_sim.cli.sim.standalone(argv)`` with its output to the log, and answers its pid.  It has
no thread (fork-safe) and reaps its children; when its stdin closes it stops every child still
running and exits.  ``SWARMFIRE_TESTING_FORKSERVER=0`` turns it off (a fresh interpreter each).
"""
from __future__ import annotations

import atexit
import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time

__all__ = ["ForkServer", "Child", "enabled", "server", "shutdown"]

_lock = threading.Lock()
_server: "ForkServer | None" = None


def enabled() -> bool:
    return hasattr(os, "fork") and os.environ.get("SWARMFIRE_TESTING_FORKSERVER", "1") != "0"


def server() -> "ForkServer":
    """The test process's fork server, started on first use."""
    global _server
    with _lock:
        if _server is None or _server.proc.poll() is not None:
            _server = ForkServer()
            atexit.register(_server.close)
        return _server


def shutdown() -> None:
    """Stop the fork server (and any child it still has), if one was started."""
    global _server
    with _lock:
        if _server is not None:
            _server.close()
            _server = None


class Child:
    """A vehicle process forked by the server: the part of ``subprocess.Popen`` a fleet uses."""

    def __init__(self, pid: int, srv: "ForkServer"):
        self.pid = pid
        self._srv = srv
        self.returncode = None

    def poll(self):
        if self.returncode is None and self._srv.exited(self.pid):
            self.returncode = 0
        return self.returncode

    def send_signal(self, sig) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, sig)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def wait(self, timeout: float | None = None):
        end = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if end is not None and time.monotonic() > end:
                raise subprocess.TimeoutExpired(f"pid {self.pid}", timeout)
            time.sleep(0.01)
        return self.returncode


class ForkServer:
    def __init__(self):
        t0 = time.monotonic()
        self.proc = subprocess.Popen([sys.executable, "-m", "vehicle_sim.testing.forkserver"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     bufsize=1)
        self._io = threading.Lock()
        line = self.proc.stdout.readline()
        if line.strip() != "ready":
            self.close()
            raise RuntimeError(f"the testing fork server did not start (said {line!r})")
        self.start_wall_s = time.monotonic() - t0     # its warm-up (swarmfire bench harness)

    def _ask(self, request: dict) -> dict:
        with self._io:
            self.proc.stdin.write(json.dumps(request) + "\n")
            self.proc.stdin.flush()
            return json.loads(self.proc.stdout.readline())

    def spawn(self, argv: list[str], log_path: str) -> Child:
        reply = self._ask({"argv": list(argv), "log": str(log_path)})
        return Child(int(reply["pid"]), self)

    def exited(self, pid: int) -> bool:
        if self.proc.poll() is not None:    # the server stops (and reaps) its children first
            return True
        return bool(self._ask({"exited": int(pid)})["exited"])

    def close(self) -> None:
        if self.proc.poll() is None:
            with contextlib.suppress(OSError):
                self.proc.stdin.close()
            try:
                self.proc.wait(15.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5.0)
        for f in (self.proc.stdin, self.proc.stdout):
            with contextlib.suppress(OSError):
                f.close()


# -- the server process ----------------------------------------------------------------------
def _warm() -> None:
    """Load everything a vehicle process loads, and one tick's kernels, then let it go."""
    import vehicle_sim.cli.sim  # noqa: F401
    from vehicle_sim.scenario import load_scenario
    from vehicle_sim.sitl import Sim
    from vehicle_sim.testing.common import DEFAULT_WORLD
    from vehicle_sim.testing.ports import free_udp_block
    sim = Sim(load_scenario(DEFAULT_WORLD), 2, lockstep=True, base_port=free_udp_block(2),
              autopilot="px4,ardupilot")
    try:
        sim._lockstep_tick()
    finally:
        sim.close()                     # its sockets and its selector


def _child(argv: list[str], log: str) -> None:
    """In the forked child: the vehicles, as ``python -m vehicle_sim.cli.sim ARGV``."""
    code = 1
    try:
        fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)                # the server's pipes (0, 1) give way to /dev/null, the log
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.close(fd)
        os.close(null)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        from vehicle_sim.cli.sim import standalone
        code = standalone(argv)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:
        import traceback
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code or 0)


def _reap(children: set[int]) -> None:
    for pid in list(children):
        try:
            done, _ = os.waitpid(pid, os.WNOHANG)
        except ChildProcessError:
            done = pid
        if done:
            children.discard(pid)


def serve() -> None:
    _warm()
    children: set[int] = set()
    print("ready", flush=True)
    for line in sys.stdin:
        _reap(children)
        req = json.loads(line)
        if "exited" in req:
            print(json.dumps({"exited": int(req["exited"]) not in children}), flush=True)
            continue
        pid = os.fork()
        if pid == 0:
            _child(req["argv"], req["log"])
        children.add(pid)
        print(json.dumps({"pid": pid}), flush=True)
    for pid in children:                # stdin closed: the test process is done
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGTERM)
    end = time.monotonic() + 10.0
    while children and time.monotonic() < end:
        _reap(children)
        time.sleep(0.02)
    for pid in children:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)


if __name__ == "__main__":
    serve()
