"""The harness's own link to a fleet: the lockstep clock, the recorder, and the telemetry truth
of a vehicle in another process.

One UDP socket on 127.0.0.1 is the simulator's ``--gcs-out`` and sends LOCKSTEP_TICK (see
"How the clock works" in docs/testing.md): every frame every vehicle sends reaches it once.  Per
vehicle (told apart by source port) it writes the frames to the .tlog, keeps the last message of
each type (``last``: the state of a vehicle in another process) and notes each LOCKSTEP_READY.

In real time a thread reads it without pause (the vehicles stream on their own clock).  In
lockstep the caller's thread reads it when it needs to: between two ticks the vehicles send only
answers and a once-a-wall-second repeat, which the 4 MB buffer holds, and a tick then costs one
thread hand-over less, which on a loaded machine is most of a tick's wall time.
"""
from __future__ import annotations

import contextlib
import selectors
import threading
import time

from vehicle_sim.protocol import MSG_LOCKSTEP_READY, robust_parser, sysid_of
from vehicle_sim.protocol.loop import close_registered, datagrams, udp_socket

__all__ = ["Driver", "HARNESS_SYSID", "ClockError", "split_frames", "robust_parser"]

# What the driver decodes (the rest is only split into frames for the .tlog): the clock and what
# a subprocess fleet's ``state`` reads.  Decoding every frame in Python tripled a test's time.
DECODED = frozenset((0, 30, 32, 33, 147, MSG_LOCKSTEP_READY))   # HEARTBEAT, ATTITUDE,
#  LOCAL_POSITION_NED, GLOBAL_POSITION_INT, BATTERY_STATUS, LOCKSTEP_READY
# In process the state is read from the simulator's objects: the clock suffices.
DECODED_INPROCESS = frozenset((MSG_LOCKSTEP_READY,))
MAVLINK2_STX, MAVLINK2_HEADER, SIGNATURE_LEN = 0xFD, 10, 13
HOST = "127.0.0.1"
HARNESS_SYSID = 253          # clear of the vehicles (1..250), the mission layer (251), a GCS (255)
HARNESS_COMPONENT = 240      # MAV_COMP_ID_UDP_BRIDGE: a link, not a ground station


def split_frames(data: bytes, parser, decoded=frozenset()) -> tuple[list, list]:
    """A datagram's whole frames (MAVLink 2, as every vehicle sends), and the decoded ones of
    the ids in ``decoded``; anything else (MAVLink 1, not a frame boundary) goes through
    pymavlink's ``parser``, whose messages are all decoded."""
    frames, msgs, k, n = [], [], 0, len(data)
    while k < n:
        if data[k] != MAVLINK2_STX or k + MAVLINK2_HEADER > n:
            rest = [m for m in (parser.parse_buffer(data[k:]) or []) if m.get_type() != "BAD_DATA"]
            return frames + [m.get_msgbuf() for m in rest], msgs + rest
        size = MAVLINK2_HEADER + data[k + 1] + 2 + (SIGNATURE_LEN if data[k + 2] & 1 else 0)
        frame = data[k:k + size]
        frames.append(frame)
        if data[k + 7] | data[k + 8] << 8 | data[k + 9] << 16 in decoded:
            with contextlib.suppress(Exception):    # a bad CRC or length: not a frame after all
                msgs.append(parser.decode(bytearray(frame)))
        k += size
    return frames, msgs


class ClockError(RuntimeError):
    """A lockstep tick was not answered by every live vehicle within its wall bound."""


class Driver:
    def __init__(self, vehicle_ports: list[int], dialect, tlogs=None, reader_thread: bool = True,
                 decoded=DECODED):
        self.n = len(vehicle_ports)
        self.addrs = [(HOST, p) for p in vehicle_ports]
        self._by_port = {p: i for i, p in enumerate(vehicle_ports)}
        self.sock = udp_socket((HOST, 0), rcvbuf=1 << 22)
        self.port = self.sock.getsockname()[1]
        self.mav = dialect.MAVLink(None, srcSystem=HARNESS_SYSID, srcComponent=HARNESS_COMPONENT)
        self.parsers = [robust_parser(dialect) for _ in range(self.n)]
        self.decoded = decoded
        self.tlogs = tlogs or [None] * self.n
        self.last: list[dict] = [{} for _ in range(self.n)]
        self.batteries: list[dict] = [{} for _ in range(self.n)]   # BATTERY_STATUS by id
        self.time_boot_ms = [0] * self.n
        self.ready_tick = [-1] * self.n
        self.observed_tick = [-1] * self.n  # the last tick whose READY came with an observation
        self.frames = [0] * self.n
        self.cond = threading.Condition()
        self._io = threading.Lock()         # one reader at a time (a test may read from threads)
        self._stop = threading.Event()
        self._sel = selectors.DefaultSelector()
        self._sel.register(self.sock, selectors.EVENT_READ)
        self._thread: threading.Thread | None = None
        if reader_thread:
            self._thread = threading.Thread(target=self._run, name="swarmfire-testing-driver",
                                            daemon=True)
            self._thread.start()

    # -- the reader ------------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            if self._sel.select(0.05) and not self.pump():
                return

    def pump(self, wait_s: float = 0.0) -> bool:
        """Read every datagram waiting (after up to ``wait_s`` for the first); False once the
        socket is closed."""
        if wait_s > 0 and not self._sel.select(wait_s):
            return True
        with self._io:
            for data, addr in datagrams(self.sock, 4096, skip_errors=True):
                i = self._by_port.get(addr[1])
                if i is not None:
                    self._datagram(i, data)
        return self.sock.fileno() != -1

    def _wait(self, left_s: float) -> None:
        """Until something new was read (or ``left_s``): the reader thread's notification, or
        this thread's own read."""
        if self._thread is not None:
            self.cond.wait(left_s)
        else:
            self.cond.release()
            try:
                self.pump(left_s)
            finally:
                self.cond.acquire()

    def _datagram(self, i: int, data: bytes) -> None:
        frames, msgs = split_frames(data, self.parsers[i], self.decoded)
        if not frames:
            return
        if self.tlogs[i] is not None:
            self.tlogs[i].write_frames(frames)
        ready = None
        for m in msgs:
            name = m.get_type()
            self.last[i][name] = m
            self.time_boot_ms[i] = max(self.time_boot_ms[i], getattr(m, "time_boot_ms", 0))
            if name == "LOCKSTEP_READY":
                ready = m.tick
            elif name == "BATTERY_STATUS":
                self.batteries[i][m.id] = m
        with self.cond:
            self.frames[i] += len(frames)
            if ready is not None and ready > self.ready_tick[i]:
                self.ready_tick[i] = ready
                if len(frames) > 1:         # not a rebooting vehicle's bare READY
                    self.observed_tick[i] = ready
            self.cond.notify_all()

    # -- the clock -------------------------------------------------------------------------
    def wait_heard(self, instances, wall_s: float, gone=None) -> None:
        """Every vehicle in ``instances`` has sent at least one frame (it is up); ``gone()``
        true (their process exited) ends the wait early."""
        deadline = time.monotonic() + wall_s
        with self.cond:
            while not all(self.frames[i] for i in instances):
                left = deadline - time.monotonic()
                quiet = [i for i in instances if not self.frames[i]]
                if gone is not None and gone():
                    raise ClockError(f"the vehicles' process exited before vehicles {quiet} "
                                     "sent anything")
                if left <= 0:
                    raise ClockError(f"vehicles {quiet} sent nothing within {wall_s:g} s wall "
                                     "of the start")
                self._wait(min(left, 0.25))

    def tick(self, tick: int, instances, wall_s: float = 60.0) -> None:
        """LOCKSTEP_TICK ``tick`` to each vehicle of ``instances``; wait until each has said
        LOCKSTEP_READY ``tick + 1`` (it flew the period and sent its observation).  A tick is
        resent once a wall second to a vehicle still late (a lost datagram: a fault, or a full
        buffer)."""
        deadline = time.monotonic() + wall_s
        late, resend = list(instances), 0.0
        with self.cond:
            while late:
                now = time.monotonic()
                if now > deadline:
                    raise ClockError(f"lockstep tick {tick}: no LOCKSTEP_READY {tick + 1} from "
                                     f"vehicles {late} within {wall_s:g} s wall")
                if now >= resend:
                    resend = now + 1.0
                    for i in late:
                        msg = self.mav.lockstep_tick_encode(sysid_of(i), 1, tick)
                        self.sock.sendto(msg.pack(self.mav), self.addrs[i])
                self._wait(min(0.2, deadline - now))
                late = [i for i in late if self.ready_tick[i] < tick + 1]

    def wake(self, addr) -> None:
        """A datagram to ``addr`` (a loop waiting in ``select`` returns at once): a frame
        addressed to the harness itself, which a vehicle ignores (``rx_ignored``)."""
        msg = self.mav.lockstep_tick_encode(HARNESS_SYSID, HARNESS_COMPONENT, 0)
        with contextlib.suppress(OSError):
            self.sock.sendto(msg.pack(self.mav), addr)

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self.wake((HOST, self.port))        # our own reader: it stops without its timeout
            self._thread.join(5.0)
        else:
            self.pump()                         # the last frames, into the .tlog
        close_registered(self._sel, self.sock)
        self._sel.close()
