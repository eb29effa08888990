"""Link fault injector: a UDP proxy that loses, delays, jitters, duplicates and reorders datagrams,
per vehicle, seeded (docs/reliability.md, "Link faults").

It sits on the two links of a SITL stack (``swarmfire sitl --link-loss ...`` wires it in)::

    mission layer --udp--> [front_base + i]  FaultProxy  --> vehicle i (vehicle_base + i)
    mission layer <------- (same socket)      <-- replies --  vehicle i
    vehicle i --gcs-out--> [gcs_listen]      FaultProxy  --> GCS (one source socket per vehicle,
                                                             so the GCS still tells them apart)

Every datagram is, independently, with its vehicle's ``FaultSpec``: dropped with probability
``loss``; else delivered after ``delay_ms + U(0, jitter_ms)``, held back ``reorder_ms`` more
with probability ``reorder``, sent twice (the copy with its own delay) with probability
``duplicate``.  Times are **sim** milliseconds (the wall delay is divided by ``time_scale``, the
speed-up).  ``SeedSequence(seed)`` spawns one Generator per vehicle and direction, so one
stream's faults do not depend on the others' traffic.  Imports only the standard library and
numpy (``vehicle_sim`` must not import ``mission``).
"""
from __future__ import annotations

import heapq
import itertools
import math
import selectors
import socket
import threading
import time
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from vehicle_sim.protocol.loop import LoopThread, close_registered, datagrams, udp_socket

__all__ = ["FaultSpec", "FaultProxy", "LinkStats"]

UP_MISSION, DOWN_MISSION, UP_GCS, DOWN_GCS = 0, 1, 2, 3
DIRECTIONS = ("mission->vehicle", "vehicle->mission", "vehicle->gcs", "gcs->vehicle")
MAX_DATAGRAMS_PER_WAKE = 512


@dataclass(frozen=True)
class FaultSpec:
    loss: float = 0.0           # probability a datagram is dropped
    delay_ms: float = 0.0       # fixed one-way delay, sim ms
    jitter_ms: float = 0.0      # extra delay, uniform in [0, jitter_ms], sim ms
    duplicate: float = 0.0      # probability a datagram is delivered twice
    reorder: float = 0.0        # probability a datagram is held back reorder_ms more
    reorder_ms: float = 100.0

    def __post_init__(self):
        for name in ("loss", "duplicate", "reorder"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"link fault {name} must be a probability in [0, 1], got {p}")
        for name in ("delay_ms", "jitter_ms", "reorder_ms"):
            t = getattr(self, name)
            if not (math.isfinite(t) and t >= 0.0):
                raise ValueError(f"link fault {name} must be >= 0 ms, got {t}")

    @property
    def clean(self) -> bool:
        return not (self.loss or self.delay_ms or self.jitter_ms or self.duplicate or self.reorder)

    @property
    def max_delay_ms(self) -> float:
        return self.delay_ms + self.jitter_ms + (self.reorder_ms if self.reorder > 0 else 0.0)


@dataclass
class LinkStats:
    received: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    delivered: int = 0
    send_errors: int = 0


@dataclass(eq=False)
class _Vehicle:
    instance: int
    spec: FaultSpec
    rngs: list
    front: socket.socket | None = None          # mission side, bound front_base + i
    back: socket.socket | None = None           # towards the vehicle for the mission link
    gcs_src: socket.socket | None = None        # towards the GCS, this vehicle's own source
    client: tuple | None = None                 # the mission layer's address (last sender)
    vehicle_gcs_addr: tuple | None = None       # the vehicle's address on the GCS link
    stats: list = field(default_factory=lambda: [LinkStats() for _ in DIRECTIONS])
    by_direction: tuple | None = None           # set_fault: one spec per direction (or None)


class FaultProxy(LoopThread):
    """The proxy for vehicles 0..n-1.  ``front_base``: where the mission layer sends (its
    ``--base-port``); ``vehicle_base``: the simulator's ``--base-port``; ``gcs``: optional
    ``(listen_port, (gcs_host, gcs_port))``: the simulator's ``--gcs-out`` points at
    ``listen_port`` and the GCS listens at the second address.  ``specs`` maps an instance to its
    own ``FaultSpec`` (the rest get ``default``)."""

    THREAD_NAME = "swarmfire-faults"

    def __init__(self, n: int, vehicle_base: int, front_base: int | None,
                 gcs: tuple[int, tuple[str, int]] | None = None, *,
                 default: FaultSpec = FaultSpec(), specs: dict[int, FaultSpec] | None = None,
                 seed: int = 0, time_scale: float = 1.0, bind: str = "127.0.0.1",
                 vehicle_host: str = "127.0.0.1"):
        if not (time_scale > 0 and math.isfinite(time_scale)):
            raise ValueError(f"time_scale must be positive, got {time_scale}")
        self.n = int(n)
        self.vehicle_base = int(vehicle_base)
        self.vehicle_host = vehicle_host
        self.time_scale = float(time_scale)
        self.seed = int(seed)
        self.default = default
        specs = dict(specs or {})
        streams = np.random.SeedSequence(self.seed).spawn(self.n)
        self._sel = selectors.DefaultSelector()
        self._heap: list = []
        self._count = itertools.count()
        super().__init__()
        self.vehicles: list[_Vehicle] = []
        self.gcs_in: socket.socket | None = None
        self.gcs_dest = None
        self._by_vehicle_port: dict[int, _Vehicle] = {}
        self._settles: dict[int, threading.Event] = {}   # settle() calls waiting, by token
        self._settle_tokens = itertools.count()
        # settle()'s doorbell: a datagram on it wakes the loop out of its select at once
        self._bell_rx, self._bell_tx = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
        self._bell_rx.setblocking(False)
        self._sel.register(self._bell_rx, selectors.EVENT_READ, ("bell", None))
        try:
            for i in range(self.n):
                rngs = [np.random.default_rng(s) for s in streams[i].spawn(len(DIRECTIONS))]
                v = _Vehicle(i, specs.get(i, default), rngs)
                if front_base is not None:
                    v.front = self._udp(bind, int(front_base) + i, ("front", v))
                    v.back = self._udp(bind, 0, ("back", v))
                self._by_vehicle_port[self.vehicle_base + i] = v
                self.vehicles.append(v)
            if gcs is not None:
                listen_port, self.gcs_dest = gcs
                self.gcs_in = self._udp(bind, int(listen_port), ("gcs_in", None))
                for v in self.vehicles:
                    v.gcs_src = self._udp(bind, 0, ("gcs_src", v))
        except OSError:
            self.close()
            raise
        self.front_base = front_base
        self.gcs_listen = None if self.gcs_in is None else self.gcs_in.getsockname()

    def _udp(self, host: str, port: int, tag) -> socket.socket:
        s = udp_socket((host, port))
        self._sel.register(s, selectors.EVENT_READ, tag)
        return s

    # -- faults ----------------------------------------------------------------------------
    def set_fault(self, instance: int, spec: FaultSpec, directions=None) -> None:
        """Change vehicle ``instance``'s faults while the proxy runs (the testing API), in the
        given direction indices (``DIRECTIONS``; None: all four).  A datagram already delayed
        keeps its delay; the next one meets the new spec."""
        v = self.vehicles[instance]
        dirs = range(len(DIRECTIONS)) if directions is None else [int(d) for d in directions]
        specs = list(v.by_direction or (v.spec,) * len(DIRECTIONS))
        for d in dirs:
            specs[d] = spec
        v.by_direction = tuple(specs)        # one assignment: the proxy thread sees old or new

    def _schedule(self, v: _Vehicle, direction: int, sock, data: bytes, dest, now: float) -> None:
        spec = v.spec if v.by_direction is None else v.by_direction[direction]
        rng, st = v.rngs[direction], v.stats[direction]
        st.received += 1
        if spec.clean:
            self._send(v, direction, sock, data, dest)
            return
        # one fixed set of draws per datagram, whatever the spec, so streams stay comparable
        u_loss, u_jit, u_reo, u_dup, u_jit2 = rng.random(5)
        if u_loss < spec.loss:
            st.dropped += 1
            return
        copies = [u_jit] + ([u_jit2] if u_dup < spec.duplicate else [])
        if len(copies) > 1:
            st.duplicated += 1
        for c, u in enumerate(copies):
            ms = spec.delay_ms + u * spec.jitter_ms
            if c == 0 and u_reo < spec.reorder:
                ms += spec.reorder_ms
                st.reordered += 1
            due = now + ms / 1000.0 / self.time_scale
            heapq.heappush(self._heap, (due, next(self._count), v, direction, sock, data, dest))

    def _send(self, v: _Vehicle, direction: int, sock, data: bytes, dest) -> None:
        try:
            sock.sendto(data, dest)
            v.stats[direction].delivered += 1
        except OSError:
            v.stats[direction].send_errors += 1

    def _release(self, now: float) -> None:
        h = self._heap
        while h and h[0][0] <= now:
            _, _, v, direction, sock, data, dest = heapq.heappop(h)
            self._send(v, direction, sock, data, dest)

    def settle(self, wall_s: float = 5.0) -> bool:
        """Return once the proxy thread has read every datagram that had reached its sockets
        before this call, and sent on those it does not hold back (a clean link's at once; a
        delay fault's when due, in wall time, as ever).  A lockstep driver calls it before each
        tick, so what a client sent before the tick meets the tick in the vehicle, and the
        proxy's thread scheduling (a loaded machine) never decides a lockstep test.  False only
        if the thread did not answer within ``wall_s`` (it is stopped, or the machine stalls)."""
        if self._thread is None:
            return True
        token, done = next(self._settle_tokens), threading.Event()
        self._settles[token] = done
        try:
            self._bell_tx.send(token.to_bytes(8, "little"))
            return done.wait(wall_s)
        except OSError:
            return False
        finally:
            self._settles.pop(token, None)

    def _answer_settles(self) -> None:
        """The bell rang: each token read was sent after its caller's datagrams had reached the
        proxy's sockets, so one more non-blocking read of them all answers those calls (by
        token: a call that rings while this runs is answered by the next ring, never lost)."""
        tokens = []
        for _ in range(MAX_DATAGRAMS_PER_WAKE):
            try:
                tokens.append(int.from_bytes(self._bell_rx.recv(16), "little"))
            except (BlockingIOError, InterruptedError):
                break
        for key, _ in self._sel.select(0):
            if key.data[0] != "bell":
                self._read(key.data, key.fileobj)
        self._release(time.monotonic())
        for token in tokens:
            done = self._settles.get(token)
            if done is not None:
                done.set()

    def _read(self, tag, sock) -> None:
        kind, v = tag
        if kind == "bell":
            self._answer_settles()
            return
        # (an ICMP port unreachable from a peer that went away: passed over)
        for data, addr in datagrams(sock, MAX_DATAGRAMS_PER_WAKE, skip_errors=True):
            # Each datagram's delay counts from its own arrival, not from the wake-up: on a busy
            # machine a batch takes long to read, and a late datagram would be released early.
            now = time.monotonic()
            if kind == "front":          # mission layer -> vehicle
                v.client = addr
                self._schedule(v, UP_MISSION, v.back, data,
                               (self.vehicle_host, self.vehicle_base + v.instance), now)
            elif kind == "back":         # vehicle -> mission layer
                if v.client is not None:
                    self._schedule(v, DOWN_MISSION, v.front, data, v.client, now)
            elif kind == "gcs_in":       # vehicle -> GCS, from the vehicle's own port
                u = self._by_vehicle_port.get(addr[1])
                if u is None:
                    continue             # not one of our vehicles: not forwarded
                u.vehicle_gcs_addr = addr
                self._schedule(u, UP_GCS, u.gcs_src, data, self.gcs_dest, now)
            elif kind == "gcs_src":      # GCS -> vehicle (a GCS answering or knocking)
                if v.vehicle_gcs_addr is not None:
                    self._schedule(v, DOWN_GCS, self.gcs_in, data, v.vehicle_gcs_addr, now)

    # -- loop ------------------------------------------------------------------------------
    def run(self, duration_wall_s: float | None = None) -> None:
        wall0 = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if duration_wall_s is not None and now - wall0 >= duration_wall_s:
                break
            timeout = 0.05 if not self._heap else max(0.0, min(0.05, self._heap[0][0] - now))
            for key, _ in self._sel.select(timeout):
                self._read(key.data, key.fileobj)
            self._release(time.monotonic())

    def close(self) -> None:
        self.stop()
        for key in list(self._sel.get_map().values()):
            close_registered(self._sel, key.fileobj)
        self._sel.close()
        self._bell_tx.close()

    # -- report ----------------------------------------------------------------------------
    def stats(self) -> dict:
        """Totals per direction, plus the specs: what was injected (docs/reliability.md)."""
        out = {}
        for d, name in enumerate(DIRECTIONS):
            tot = {f.name: sum(getattr(v.stats[d], f.name) for v in self.vehicles)
                   for f in fields(LinkStats)}
            if tot["received"]:
                out[name] = tot
        out["seed"] = self.seed
        out["time_scale"] = self.time_scale
        out["default"] = asdict(self.default)
        out["per_vehicle"] = {str(v.instance): asdict(v.spec) for v in self.vehicles
                              if v.spec != self.default}
        return out
