"""Free UDP ports on the loopback interface, for the SITL stack, its benchmarks and its tests.

A probe finds a block free *now*; the process that will use it (often a child that imports for
seconds first) binds it later.  Between the two, another job of the same user (a pytest-xdist
worker, a second ``swarmfire sitl``) could probe and be handed an overlapping block.  So every
block handed out is leased for ``LEASE_S`` in a per-user table under ``flock``
(``$TMPDIR/swarmfire-port-leases-UID``), and no draw overlaps an unexpired lease; by the time a
lease ends its ports are bound (a probe fails) or unused (free again).  Where the table cannot be
opened or locked (no ``fcntl``, a read-only temp dir) draws go on unleased, as before.
"""
from __future__ import annotations

import contextlib
import os
import random
import socket
import tempfile
import time
from pathlib import Path
from typing import Callable, TypeVar

__all__ = ["ephemeral_range", "free_udp_block", "on_free_block"]

LEASE_S = 60.0          # far longer than a child takes to bind; short enough not to run dry
T = TypeVar("T")


def lease_table() -> Path:
    uid = os.getuid() if hasattr(os, "getuid") else 0
    return Path(tempfile.gettempdir()) / f"swarmfire-port-leases-{uid}"


@contextlib.contextmanager
def _leases():
    """The unexpired leases as a list of [base, n, until] the caller may extend, the table locked
    against other processes until the block ends (an empty unlocked list where it cannot be)."""
    try:
        import fcntl
        f = open(lease_table(), "a+", encoding="ascii")
    except (ImportError, OSError):
        yield []
        return
    with f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX)
        except OSError:
            yield []
            return
        f.seek(0)
        now, rows = time.time(), []
        for line in f.read().splitlines():
            with contextlib.suppress(ValueError):
                base, n, until = line.split()
                if float(until) > now:
                    rows.append([int(base), int(n), float(until)])
        yield rows
        f.seek(0)
        f.truncate()
        f.write("".join(f"{b} {n} {u:.3f}\n" for b, n, u in rows))


def ephemeral_range() -> tuple[int, int]:
    """The kernel's range for ports bound to 0 (Linux: /proc/sys/net/ipv4/ip_local_port_range;
    32768-60999 where it cannot be read)."""
    try:
        with open("/proc/sys/net/ipv4/ip_local_port_range", encoding="ascii") as f:
            a, b = (int(x) for x in f.read().split())
        return a, b
    except (OSError, ValueError):
        return 32768, 60999


def free_udp_block(n: int, tries: int = 100, lo: int = 20000, hi: int = 60000) -> int:
    """A base port whose ``n`` consecutive UDP ports on 127.0.0.1 are free now (bind-probe).

    The block is drawn outside the kernel's ephemeral range where [lo, hi) leaves room: a port
    found free there can be handed to any socket bound to port 0 (every pymavlink udpout, the
    mission layer's links) between this probe and the child process's own bind, which once made
    a ground station fail to start in CI.  The block is leased (see the module's docstring), so
    no other draw of this user's overlaps it for ``LEASE_S``."""
    e_lo, e_hi = ephemeral_range()
    spans = [(a, b) for a, b in ((lo, min(hi, e_lo)), (max(lo, e_hi + 1), hi)) if b - a > n]
    spans = spans or [(lo, hi)]
    with _leases() as leases:
        for k in range(tries):
            a, b = random.choices(spans, [b - a - n for a, b in spans])[0]
            base = random.randrange(a, b - n)
            # the second half of the tries ignores the leases: a range leased out by a burst of
            # large blocks still yields a block (the old race) rather than no block
            if k < tries // 2 and any(base < b0 + n0 and b0 < base + n for b0, n0, _ in leases):
                continue
            with contextlib.ExitStack() as socks:
                try:
                    for i in range(n):
                        s = socks.enter_context(socket.socket(socket.AF_INET, socket.SOCK_DGRAM))
                        s.bind(("127.0.0.1", base + i))
                except OSError:
                    continue
            leases.append([base, n, time.time() + LEASE_S])
            return base
    raise RuntimeError(f"no free block of {n} UDP ports")


def on_free_block(n: int, open_at: Callable[[int], T], tries: int = 20) -> T:
    """``open_at(base)`` for a free block's base port; a new block, at most ``tries`` times, while
    it raises OSError (a port of the block bound by another process since the probe)."""
    for attempt in range(tries):
        try:
            return open_at(free_udp_block(n))
        except OSError:
            if attempt == tries - 1:
                raise
    raise AssertionError("unreachable")
