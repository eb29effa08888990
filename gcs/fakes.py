"""Fake vehicles for tests and the benchmark: pymavlink encoders of the swarmfire dialect that
send one frame per datagram to a ground station, from one UDP socket per vehicle (as the
simulator does), or straight into ``GroundStation.handle`` without sockets (``decoded``).

Nothing here packs bytes by hand: every frame comes from the generated dialect's encoders.
"""
from __future__ import annotations

import math
import socket

from vehicle_sim.protocol import FIRE_FLAG_DETECTED, px4_custom_mode, robust_parser

__all__ = ["FakeVehicle", "Capture", "decoded", "OFFBOARD", "HOLD"]

OFFBOARD = px4_custom_mode(6)
HOLD = px4_custom_mode(4, 3)


class Capture:
    """File-like sink keeping the frames an encoder wrote."""

    def __init__(self):
        self.frames: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.frames.append(bytes(buf))


def decoded(dialect, frames: list[bytes]) -> list:
    """Decode frames (with their headers: seq, sysid, compid) through a fresh parser."""
    p = robust_parser(dialect)
    out = []
    for f in frames:
        out.extend(p.parse_buffer(f) or [])
    return out


class FakeVehicle:
    """A PX4-flavoured telemetry source with system id ``sysid``, component ``compid``.

    ``sock`` None: frames are only captured (``self.out.frames``); otherwise each frame is sent
    to ``dest`` as its own datagram.  ``skip(n)`` makes the next n frames vanish (sequence
    numbers still advance), to emulate loss.
    """

    def __init__(self, dialect, sysid: int, dest: tuple[str, int] | None = None, *,
                 compid: int = 1, sock: socket.socket | None = None, bind: bool = False):
        self.dialect = dialect
        self.sysid = sysid
        self.dest = dest
        self.sock = sock
        if bind and sock is None:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.bind(("127.0.0.1", 0))
        self.out = Capture()
        self._skip = 0
        self.mav = dialect.MAVLink(self, srcSystem=sysid, srcComponent=compid)
        self.sent = 0

    def write(self, buf: bytes) -> None:
        if self._skip > 0:
            self._skip -= 1
            return
        if self.sock is not None and self.dest is not None:
            self.sock.sendto(buf, self.dest)
            self.sent += 1
        else:
            self.out.write(buf)

    def skip(self, n: int) -> None:
        self._skip += int(n)

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()

    # -- messages ----------------------------------------------------------------------------
    def heartbeat(self, custom_mode: int = OFFBOARD, armed: bool = True, autopilot: int = 12):
        bm = 1 | 16 | (8 | 4 if custom_mode >> 16 & 0xFF in (4, 6) else 0) | (128 if armed else 0)
        self.mav.send(self.mav.heartbeat_encode(2, autopilot, bm, custom_mode, 4 if armed else 3))

    def sys_status(self, battery_pct: int = 90):
        self.mav.send(self.mav.sys_status_encode(0, 0, 0, 200, 16000, -1, battery_pct,
                                                 0, 0, 0, 0, 0, 0))

    def local_position(self, t_ms: int, north: float, east: float, down: float = -50.0,
                       vn: float = 0.0, ve: float = 0.0):
        self.mav.send(self.mav.local_position_ned_encode(t_ms, north, east, down, vn, ve, 0.0))

    def global_position(self, t_ms: int, lat: float, lon: float, alt_m: float, rel_m: float):
        self.mav.send(self.mav.global_position_int_encode(
            t_ms, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt_m * 1000)),
            int(round(rel_m * 1000)), 0, 0, 0, 0))

    def battery(self, battery_pct: int, water_pct: int):
        self.mav.send(self.mav.battery_status_encode(0, 1, 3, 32767, [15000] + [65535] * 9,
                                                     -1, -1, -1, battery_pct))
        self.mav.send(self.mav.battery_status_encode(1, 4, 0, 32767, [65535] * 10,
                                                     -1, -1, -1, water_pct))

    def fire_report(self, t_ms: int, fire_id: int, north: float, east: float, a: float, b: float,
                    *, detected: bool = True, probability: float = 0.99, distance: float = 0.0):
        nan = math.nan
        if not detected:
            north = east = a = b = nan
        self.mav.send(self.mav.fire_report_encode(
            t_ms, 0, fire_id, FIRE_FLAG_DETECTED if detected else 0, probability, north, east,
            0, 0, a, b, 0.0, distance))

    def named_int(self, t_ms: int, name: str, value: int):
        self.mav.send(self.mav.named_value_int_encode(t_ms, name.encode(), value))

    def statustext(self, text: str, severity: int = 6):
        self.mav.send(self.mav.statustext_encode(severity, text.encode()[:50]))

    def telemetry(self, t_ms: int, north: float, east: float, home=(12.0, 77.0, 900.0),
                  battery_pct: int = 90, water_pct: int = 100, mode: int = OFFBOARD):
        """One round of the standard streams a swarmfire vehicle sends."""
        from vehicle_sim.protocol import ned_to_geodetic
        lat, lon, alt = ned_to_geodetic(north, east, -50.0, *home)
        self.heartbeat(mode)
        self.sys_status(battery_pct)
        self.local_position(t_ms, north, east)
        self.global_position(t_ms, lat, lon, alt, 50.0)
        self.battery(battery_pct, water_pct)
