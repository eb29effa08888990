"""What every UDP endpoint's loop shares (the simulator, the companion, the fault proxy, the
test driver, the ground station's and mission layer's links): the loop in a background thread,
reading what is queued on a socket, and closing a socket a selector watches."""
from __future__ import annotations

import threading

__all__ = ["LoopThread", "close_registered", "datagrams"]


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
            if skip_errors:
                continue
            return
        yield got


def close_registered(sel, sock) -> None:
    """Unregister ``sock`` from the selector ``sel`` (if it is registered) and close it."""
    try:
        sel.unregister(sock)
    except (KeyError, ValueError):
        pass
    sock.close()


class LoopThread:
    """``start()`` runs ``self.run()`` in a daemon thread until ``stop()`` (tests, embedding);
    ``with obj:`` starts it and closes it.  The class sets ``self._stop`` (a threading.Event)
    and ``self._thread = None`` in its constructor and defines ``run`` and ``close``."""

    THREAD_NAME = "swarmfire-loop"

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

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()
