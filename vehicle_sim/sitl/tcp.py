"""ArduPilot SITL's TCP convention: a vehicle that also listens on TCP (``--tcp-base-port``).

``sim_vehicle.py`` instance i serves its MAVLink master (SERIAL0) on TCP 5760 + 10 i
(MAVLINK-NOTES, "Ports in the reference SITLs"); pymavlink's ``tcp:HOST:PORT``, MAVProxy's
``--master=tcp:...`` and DroneKit connect there.  An ArduCopter-flavoured vehicle given
``tcp_base_port`` listens on ``tcp_base_port + 10 i`` beside its UDP port; each accepted
connection is one more peer of the vehicle (``Vehicle.peers``, keyed ``("tcp", n)``): it gets the
streams at once, as ArduPilot streams to a connected TCP client without waiting for it to talk,
and the answers to what it sends.  The stream is cut into whole frames
(``protocol.stream.split_frames``) and handled as the UDP datagrams are.  A connection stays a
peer while it is open (its key is refreshed every wall second); a write that would block for
``SEND_TIMEOUT_S`` closes it (a half-written frame would corrupt the stream).
"""
from __future__ import annotations

import itertools
import socket
import time

from vehicle_sim.protocol.intake import MAX_DATAGRAM_BYTES
from vehicle_sim.protocol.stream import chunks, split_frames

__all__ = ["TcpListener", "TcpPeer", "TCP_STRIDE"]

TCP_STRIDE = 10                # ArduPilot SITL: every port of instance i is + 10 i
SEND_TIMEOUT_S = 0.05
_ids = itertools.count()


class TcpPeer:
    """One accepted connection: its socket, its key among the vehicle's peers, its read buffer."""

    def __init__(self, conn: socket.socket, vehicle):
        self.conn = conn
        self.v = vehicle
        self.key = ("tcp", next(_ids))
        self.buf = bytearray()

    def send(self, data: bytes) -> bool:
        try:
            self.conn.sendall(data)
            return True
        except OSError:
            return False

    def on_readable(self, sim) -> None:
        try:
            data = self.conn.recv(65536)
        except (BlockingIOError, InterruptedError, socket.timeout):
            return
        except OSError:
            data = b""
        if not data:
            sim.tcp_closed(self)
            return
        self.buf += data
        for piece in chunks(split_frames(self.buf), MAX_DATAGRAM_BYTES):
            sim._datagram(self.v, piece, self.key)


class TcpListener:
    def __init__(self, vehicle, bind: str, port: int):
        self.v = vehicle
        self.port = port
        self.sock = socket.create_server((bind, port), backlog=8)   # (SO_REUSEADDR on POSIX)
        self.sock.setblocking(False)

    def on_readable(self, sim) -> None:
        try:
            conn, _ = self.sock.accept()
        except (BlockingIOError, InterruptedError, OSError):
            return
        conn.settimeout(SEND_TIMEOUT_S)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sim.tcp_opened(TcpPeer(conn, self.v), time.monotonic())
