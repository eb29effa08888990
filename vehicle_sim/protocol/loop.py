"""What every UDP endpoint's loop shares (the simulator, the companion, the fault proxy, the
test driver, the ground station's and mission layer's links): the loop in a background thread,
opening a UDP socket, reading what is queued on it, and closing a socket a selector watches."""
from __future__ import annotations

import contextlib
import socket
import threading

__all__ = ["LoopThread", "close_registered", "datagrams", "udp_socket"]


def udp_socket(address: tuple[str, int] | None = None, rcvbuf: int = 1 << 20) -> socket.socket:
    """A non-blocking UDP socket with a ``rcvbuf``-byte receive buffer (room for a burst of
    telemetry; a hint the kernel caps at net.core.rmem_max, and skipped where it is refused),
    bound to ``address`` when given; closed again if the bind fails."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.setblocking(False)
        with contextlib.suppress(OSError):
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        if address is not None:
            s.bind(address)
    except OSError:
        s.close()
        raise
    return s


def datagrams(sock, limit: int, skip_errors: bool = False):
    """(data, sender) of each datagram queued on the non-blocking UDP ``sock``, at most ``limit``
    of them: until none is left or the first error (an ICMP port unreachable that Linux surfaces
    on the next read), which ``skip_errors`` passes over instead."""
    for _ in range(limit):
        try:
            got = sock.recvfrom(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            if skip_errors and sock.fileno() != -1:     # (a closed socket has nothing queued)
                continue
            return
        yield got


def close_registered(sel, sock) -> None:
    """Unregister ``sock`` from the selector ``sel`` (if it is registered) and close it."""
    with contextlib.suppress(KeyError, ValueError):
        sel.unregister(sock)
    sock.close()


class LoopThread:
    """``start()`` runs ``self.run()`` in a daemon thread until ``stop()`` (tests, embedding);
    ``with obj:`` starts it and closes it.  A subclass calls ``super().__init__()`` in its
    constructor and defines ``run`` and ``close``."""

    THREAD_NAME = "swarmfire-loop"

    def __init__(self) -> None:
        self._stop = threading.Event()          # set: the loop ends (stop(), a signal handler)
        self._thread: threading.Thread | None = None

    def start(self):
        self._stop.clear()
        self._thread = threading.Thread(target=self.run, name=self.THREAD_NAME, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._thread = None

    def serve(self, duration_wall_s: float | None = None) -> str:
        """``run`` in this thread until ``duration_wall_s``, the stop event (a signal handler
        sets it) or Ctrl-C; why it ended, in words (``swarmfire sim`` and ``sense`` print it)."""
        try:
            self.run(duration_wall_s=duration_wall_s)
        except KeyboardInterrupt:
            return "interrupted"
        return "signal" if self._stop.is_set() else "duration reached"

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()
