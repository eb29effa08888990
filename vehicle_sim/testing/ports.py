"""Free UDP ports on the loopback interface, for the SITL stack, its benchmarks and its tests."""
from __future__ import annotations

import contextlib
import random
import socket

__all__ = ["ephemeral_range", "free_udp_block"]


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
    a ground station fail to start in CI."""
    e_lo, e_hi = ephemeral_range()
    spans = [(a, b) for a, b in ((lo, min(hi, e_lo)), (max(lo, e_hi + 1), hi)) if b - a > n]
    spans = spans or [(lo, hi)]
    for _ in range(tries):
        a, b = random.choices(spans, [b - a - n for a, b in spans])[0]
        base = random.randrange(a, b - n)
        with contextlib.ExitStack() as socks:
            try:
                for i in range(n):
                    s = socks.enter_context(socket.socket(socket.AF_INET, socket.SOCK_DGRAM))
                    s.bind(("127.0.0.1", base + i))
            except OSError:
                continue
            return base
    raise RuntimeError(f"no free block of {n} UDP ports")
