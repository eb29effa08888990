"""A small ground-station script of the kind people write with pymavlink, to be tested against
simulated vehicles (docs/testing.md).  It knows nothing of swarmfire: it takes a connection string,
flies an ArduCopter through GUIDED (arm, take off, go to a point) and watches its link.

Every wait is in wall time, as in a script flying a real vehicle.
"""
from __future__ import annotations

import math
import time

from pymavlink import mavutil

GUIDED, RTL = 4, 6                      # ArduCopter custom modes


class LinkLost(RuntimeError):
    pass


class Mission:
    def __init__(self, url: str, timeout_s: float = 20.0):
        self.m = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        self.timeout_s = timeout_s
        self._beat = 0.0

    def close(self) -> None:
        self.m.close()

    def _heartbeat(self) -> None:
        """A GCS sends its HEARTBEAT once a second (ArduCopter's GCS failsafe watches it)."""
        if time.monotonic() - self._beat >= 1.0:
            self.m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                      mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self._beat = time.monotonic()

    def _wait(self, kind: str, ok, timeout_s: float | None = None):
        end = time.monotonic() + (timeout_s or self.timeout_s)
        while time.monotonic() < end:
            self._heartbeat()
            msg = self.m.recv_match(type=kind, blocking=True, timeout=0.05)
            if msg is not None and ok(msg):
                return msg
        raise LinkLost(f"no {kind} as expected within {timeout_s or self.timeout_s:g} s")

    def connect(self):
        self._heartbeat()
        hb = self._wait("HEARTBEAT", lambda m: m.get_srcSystem() != 255)
        self.m.target_system, self.m.target_component = hb.get_srcSystem(), 1
        # ArduCopter streams nothing to a new link until asked (MAVProxy asks so too)
        self.m.mav.request_data_stream_send(self.m.target_system, 1,
                                            mavutil.mavlink.MAV_DATA_STREAM_ALL, 4, 1)
        return hb

    def command(self, cmd: int, *params) -> int:
        p = list(params) + [0.0] * (7 - len(params))
        self.m.mav.command_long_send(self.m.target_system, 1, cmd, 0, *p)
        return self._wait("COMMAND_ACK", lambda a: a.command == cmd).result

    def set_param(self, name: str, value: float) -> float:
        self.m.mav.param_set_send(self.m.target_system, 1, name.encode(), value,
                                  mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
        return self._wait("PARAM_VALUE", lambda p: p.param_id == name).param_value

    def mode(self, custom: int) -> None:
        assert self.command(176, 1, custom) == 0, "mode change refused"
        self._wait("HEARTBEAT", lambda h: h.custom_mode == custom)

    def arm_and_takeoff(self, alt_m: float) -> float:
        self.mode(GUIDED)
        assert self.command(400, 1) == 0, "arming refused"
        assert self.command(22, 0, 0, 0, 0, 0, 0, alt_m) == 0, "takeoff refused"
        return self._wait("GLOBAL_POSITION_INT",
                          lambda g: g.relative_alt / 1000.0 >= alt_m - 1.0).relative_alt / 1000.0

    def goto(self, lat: float, lon: float, alt_m: float, radius_m: float = 3.0) -> float:
        """SET_POSITION_TARGET_GLOBAL_INT (relative altitude), until within ``radius_m``."""
        def dist(g) -> float:
            dn = (g.lat / 1e7 - lat) * 111_320.0
            de = (g.lon / 1e7 - lon) * 111_320.0 * math.cos(math.radians(lat))
            return math.hypot(dn, de)
        self.m.mav.set_position_target_global_int_send(
            0, self.m.target_system, 1, mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            0b110111111000, int(lat * 1e7), int(lon * 1e7), alt_m, 0, 0, 0, 0, 0, 0, 0, 0)
        return dist(self._wait("GLOBAL_POSITION_INT", lambda g: dist(g) <= radius_m))

    def link_alive(self, timeout_s: float = 3.0) -> bool:
        """False when no new HEARTBEAT comes for ``timeout_s``: the script's link-loss check."""
        while self.m.recv_match(blocking=False) is not None:
            pass                        # what arrived before is old news
        try:
            self._wait("HEARTBEAT", lambda h: True, timeout_s)
            return True
        except LinkLost:
            return False
