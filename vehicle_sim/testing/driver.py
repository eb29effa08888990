"""The harness's own link to a fleet: the lockstep clock, the recorder, and the telemetry truth
of a vehicle in another process.

One UDP socket, bound on 127.0.0.1, is the simulator's ``--gcs-out`` (``Sim(gcs_out=...)``):
every frame every vehicle sends reaches it once, whoever it was for (streams, answers to the
code under test, STATUSTEXTs, the lockstep tick observation).  A thread reads it without pause
and, per vehicle (told apart by source port),

* writes the frames to that vehicle's .tlog (``tlog.TlogWriter``) when recording;
* keeps the last message of each type and every STATUSTEXT (``last``, ``texts``): the state of
  a vehicle run as a separate process, where the simulator's objects cannot be read;
* notes the tick of each LOCKSTEP_READY, which ``step`` waits for.

``step`` sends LOCKSTEP_TICK from the same socket, so the vehicles answer the clock where they
stream anyway (a peer that is also ``--gcs-out`` gets every frame once, ``Vehicle.destinations``).
The harness never sends a HEARTBEAT: it is no ground station, and the GCS failsafe of the code
under test is not kept away by it (system id ``HARNESS_SYSID``, not ArduPilot's SYSID_MYGCS 255).
"""
from __future__ import annotations

import selectors
import socket
import threading
import time

from vehicle_sim.protocol import MSG_LOCKSTEP_READY, sysid_of

__all__ = ["Driver", "HARNESS_SYSID", "ClockError"]

# What the driver decodes (the rest is only split into frames for the .tlog): the clock and what
# a subprocess fleet's ``state`` reads.  Decoding every frame in Python tripled a test's time.
DECODED = frozenset((0, 30, 32, 33, 147, 253, MSG_LOCKSTEP_READY))   # HEARTBEAT, ATTITUDE,
#  LOCAL_POSITION_NED, GLOBAL_POSITION_INT, BATTERY_STATUS, STATUSTEXT, LOCKSTEP_READY
MAVLINK2_STX, MAVLINK2_HEADER, SIGNATURE_LEN = 0xFD, 10, 13

HARNESS_SYSID = 253          # clear of the vehicles (1..250), the mission layer (251), a GCS (255)
HARNESS_COMPONENT = 240      # MAV_COMP_ID_UDP_BRIDGE: a link, not a ground station


class ClockError(RuntimeError):
    """A lockstep tick was not answered by every live vehicle within its wall bound."""


class Driver:
    def __init__(self, vehicle_ports: list[int], dialect, tlogs=None, host: str = "127.0.0.1"):
        self.n = len(vehicle_ports)
        self.host = host
        self.addrs = [(host, p) for p in vehicle_ports]
        self._by_port = {p: i for i, p in enumerate(vehicle_ports)}
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind((host, 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.mav = dialect.MAVLink(None, srcSystem=HARNESS_SYSID, srcComponent=HARNESS_COMPONENT)
        self.parsers = []
        for _ in range(self.n):
            p = dialect.MAVLink(None)
            p.robust_parsing = True
            self.parsers.append(p)
        self.tlogs = list(tlogs) if tlogs is not None else [None] * self.n
        self.last: list[dict] = [{} for _ in range(self.n)]
        self.texts: list[list[str]] = [[] for _ in range(self.n)]
        self.batteries: list[dict] = [{} for _ in range(self.n)]   # BATTERY_STATUS by id
        self.time_boot_ms = [0] * self.n
        self.ready_tick = [-1] * self.n
        self.frames = [0] * self.n
        self.cond = threading.Condition()
        self._stop = threading.Event()
        self._sel = selectors.DefaultSelector()
        self._sel.register(self.sock, selectors.EVENT_READ)
        self._thread = threading.Thread(target=self._run, name="swarmfire-testing-driver",
                                        daemon=True)
        self._thread.start()

    # -- the reader ------------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            if not self._sel.select(0.05):
                continue
            for _ in range(4096):
                try:
                    data, addr = self.sock.recvfrom(65536)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    if self._stop.is_set():
                        return
                    continue
                i = self._by_port.get(addr[1])
                if i is not None:
                    self._datagram(i, data)

    def _split(self, i: int, data: bytes) -> tuple[list, list]:
        """A datagram's whole frames (MAVLink 2, as every vehicle sends), and the decoded ones
        of ``DECODED``; anything else (not a frame boundary) goes through pymavlink's parser."""
        frames, msgs, k, n = [], [], 0, len(data)
        while k < n:
            if data[k] != MAVLINK2_STX or k + MAVLINK2_HEADER > n:
                rest = [m for m in (self.parsers[i].parse_buffer(data[k:]) or [])
                        if m.get_type() != "BAD_DATA"]
                return frames + [m.get_msgbuf() for m in rest], msgs + rest
            size = MAVLINK2_HEADER + data[k + 1] + 2 + (SIGNATURE_LEN if data[k + 2] & 1 else 0)
            frame = data[k:k + size]
            frames.append(frame)
            if data[k + 7] | data[k + 8] << 8 | data[k + 9] << 16 in DECODED:
                try:
                    msgs.append(self.parsers[i].decode(bytearray(frame)))
                except Exception:           # a bad CRC or length: not a frame after all
                    pass
            k += size
        return frames, msgs

    def _datagram(self, i: int, data: bytes) -> None:
        frames, msgs = self._split(i, data)
        if not frames:
            return
        if self.tlogs[i] is not None:
            self.tlogs[i].write_frames(frames)
        last, texts = self.last[i], self.texts[i]
        ready = None
        for m in msgs:
            name = m.get_type()
            last[name] = m
            tb = getattr(m, "time_boot_ms", None)
            if tb is not None and tb > self.time_boot_ms[i]:
                self.time_boot_ms[i] = tb
            if name == "STATUSTEXT":
                texts.append(m.text)
            elif name == "LOCKSTEP_READY":
                ready = m.tick
            elif name == "BATTERY_STATUS":
                self.batteries[i][m.id] = m
        with self.cond:
            self.frames[i] += len(frames)
            if ready is not None and ready > self.ready_tick[i]:
                self.ready_tick[i] = ready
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
                self.cond.wait(min(left, 0.25))

    def tick(self, tick: int, instances, wall_s: float = 60.0) -> None:
        """LOCKSTEP_TICK ``tick`` to each vehicle of ``instances``; wait until each has said
        LOCKSTEP_READY ``tick + 1`` (it flew the period and sent its observation)."""
        for i in instances:
            msg = self.mav.lockstep_tick_encode(sysid_of(i), 1, tick)
            self.sock.sendto(msg.pack(self.mav), self.addrs[i])
        deadline = time.monotonic() + wall_s
        resent = time.monotonic() + 1.0
        with self.cond:
            while True:
                late = [i for i in instances if self.ready_tick[i] < tick + 1]
                if not late:
                    return
                now = time.monotonic()
                if now > deadline:
                    raise ClockError(f"lockstep tick {tick}: no LOCKSTEP_READY {tick + 1} from "
                                     f"vehicles {late} within {wall_s:g} s wall")
                if now > resent:                # a lost datagram (a fault, or a full buffer)
                    resent = now + 1.0
                    for i in late:
                        msg = self.mav.lockstep_tick_encode(sysid_of(i), 1, tick)
                        self.sock.sendto(msg.pack(self.mav), self.addrs[i])
                self.cond.wait(min(0.2, deadline - now))

    def wake(self, addr) -> None:
        """A datagram to ``addr`` (a loop waiting in ``select`` returns at once): a frame
        addressed to the harness itself, which a vehicle ignores (``rx_ignored``)."""
        try:
            msg = self.mav.lockstep_tick_encode(HARNESS_SYSID, HARNESS_COMPONENT, 0)
            self.sock.sendto(msg.pack(self.mav), addr)
        except OSError:
            pass

    def close(self) -> None:
        self._stop.set()
        self.wake((self.host, self.port))       # our own reader: it stops without its timeout
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(5.0)
        try:
            self._sel.unregister(self.sock)
        except (KeyError, ValueError):
            pass
        self._sel.close()
        self.sock.close()

    @property
    def alive_threads(self) -> list[threading.Thread]:
        return [self._thread] if self._thread.is_alive() else []
