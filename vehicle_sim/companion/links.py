"""The companion's two sides of one vehicle's MAVLink link: the autopilot and the mission layer
(``MissionPort``, the companion's UDP port where the mission layer connects), between which it
passes every frame unchanged, as a companion computer's MAVLink router does.

``AutopilotLink`` speaks one of three pymavlink-style URLs (MAVLINK-NOTES, "Ports in the
reference SITLs"):

``udpout:HOST:PORT``  we send first, the autopilot answers the sender: PX4 SITL's 14580 + i,
                      our simulator, a MAVProxy ``--out=udpin:HOST:PORT``
``udpin:HOST:PORT``   we listen, the autopilot (or a router) sends to us: a MAVProxy
                      ``--out=udp:HOST:PORT`` or an ArduPilot SITL ``--out``
``tcp:HOST:PORT``     a TCP stream: ArduPilot SITL's MAVLink master on 5760 + 10 i

UDP datagrams are passed on as they came (PX4 packs several frames in one); a TCP stream is cut
into whole frames (``protocol.stream.split_frames``) and each read's frames go on in datagrams
of whole frames.
"""
from __future__ import annotations

import contextlib
import socket
import time

from vehicle_sim.protocol import BATCH_BYTES
from vehicle_sim.protocol.loop import datagrams, udp_socket
from vehicle_sim.protocol.stream import chunks, split_frames
from vehicle_sim.sitl.vehicle import MAX_PEERS, PEER_TIMEOUT_WALL_S     # as the simulator's

__all__ = ["AutopilotLink", "MissionPort", "parse_url", "split_frames", "PEER_TIMEOUT_WALL_S",
           "COMPANION_COMPID"]

COMPANION_COMPID = 191          # MAV_COMP_ID_ONBOARD_COMPUTER: the companion's own frames
TCP_RETRY_WALL_S = 1.0


def parse_url(url: str) -> tuple[str, str, int]:
    """``udpout:HOST:PORT`` | ``udpin:HOST:PORT`` | ``tcp:HOST:PORT`` -> (kind, host, port)."""
    parts = url.split(":")
    if len(parts) != 3 or parts[0] not in ("udpout", "udpin", "tcp"):
        raise ValueError(f"autopilot URL {url!r}: expected udpout:HOST:PORT, udpin:HOST:PORT "
                         "or tcp:HOST:PORT")
    try:
        port = int(parts[2])
    except ValueError:
        raise ValueError(f"autopilot URL {url!r}: port {parts[2]!r} is not a number") from None
    if not 0 < port < 65536:
        raise ValueError(f"autopilot URL {url!r}: port must be in 1..65535")
    return parts[0], parts[1] or "127.0.0.1", port


class AutopilotLink:
    """One autopilot's MAVLink endpoint, non-blocking.  ``recv()`` returns the datagrams (or the
    frames of one TCP read, joined) received since the last call; ``send(data)`` sends one."""

    def __init__(self, url: str):
        self.url = url
        self.kind, self.host, self.port = parse_url(url)
        self.peer: tuple[str, int] | None = None    # where UDP goes (udpin: the last sender)
        self.sock: socket.socket | None = None
        self._stream = bytearray()
        self._next_try = 0.0
        if self.kind == "udpout":
            self.sock = udp_socket(("0.0.0.0" if self.host not in ("127.0.0.1", "localhost") else
                                    "127.0.0.1", 0))
            self.peer = (socket.gethostbyname(self.host), self.port)
        elif self.kind == "udpin":
            self.sock = udp_socket((self.host, self.port))
        else:
            self._connect_tcp()

    def _connect_tcp(self) -> bool:
        """Connected (now or before); a failed try is repeated TCP_RETRY_WALL_S later."""
        now = time.monotonic()
        if self.sock is not None or now < self._next_try:
            return self.sock is not None
        self._next_try = now + TCP_RETRY_WALL_S
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.settimeout(0.2)
        try:
            s.connect((self.host, self.port))
        except OSError:
            s.close()
            return False
        s.setblocking(False)
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock = s
        self._stream.clear()
        return True

    def recv(self) -> list[bytes]:
        if self.kind != "tcp":
            out = []        # udpout: only the autopilot's answers; udpin: the last sender's
            for data, addr in datagrams(self.sock, 512):     # (an error: nobody there yet)
                if self.kind == "udpin":
                    self.peer = addr
                if addr == self.peer:
                    out.append(data)
            return out
        if self.sock is None:
            self._connect_tcp()
            return []
        while True:
            try:
                data = self.sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                data = b""
            if not data:                    # closed (or failed): reconnect later
                self.close()
                break
            self._stream += data
        # whole frames in datagrams of at most BATCH_BYTES (the receivers' intake drops a
        # datagram past MAX_DATAGRAM_BYTES)
        return chunks(split_frames(self._stream), BATCH_BYTES)

    def send(self, data: bytes) -> bool:
        try:
            if self.kind == "tcp":
                if not self._connect_tcp():
                    return False
                self.sock.sendall(data)
            elif self.peer is None:
                return False
            else:
                self.sock.sendto(data, self.peer)
            return True
        except OSError:
            if self.kind == "tcp":
                self.close()
            return False

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None


class MissionPort:
    """The companion's UDP port for one vehicle, where the mission layer (and any other ground
    station) connects as it would to the autopilot: it answers every peer heard from in the
    last ``PEER_TIMEOUT_WALL_S`` (at most ``MAX_PEERS``), as the simulator does."""

    def __init__(self, bind: str, port: int):
        self.sock = udp_socket((bind, port))
        self.port = port
        self.peers: dict[tuple[str, int], float] = {}     # address -> wall time last heard

    def recv(self) -> list[tuple[bytes, tuple[str, int], bool]]:
        """(datagram, sender, sender is new) for every datagram queued."""
        now = time.monotonic()
        return [(data, addr, self._heard(addr, now)) for data, addr in datagrams(self.sock, 512)]

    def _heard(self, addr, now: float) -> bool:
        new = addr not in self.peers
        if new:
            for old in [a for a, t in self.peers.items() if now - t > PEER_TIMEOUT_WALL_S]:
                del self.peers[old]
            while len(self.peers) >= MAX_PEERS:
                del self.peers[min(self.peers, key=self.peers.get)]
        self.peers[addr] = now
        return new

    def send(self, data: bytes) -> None:
        for addr in self.peers:
            self.send_to(data, addr)

    def send_to(self, data: bytes, addr) -> None:
        with contextlib.suppress(OSError):
            self.sock.sendto(data, addr)

    def close(self) -> None:
        self.sock.close()
