"""A stock pymavlink script for PX4: no MAVLINK20, no swarmfire import, commands only.

    python examples/stock_pymavlink_px4.py udpout:127.0.0.1:14580 [ALT_M NORTH_M EAST_M]

Heartbeats until the vehicle answers, arms, MAV_CMD_NAV_TAKEOFF to ALT_M above home (param7 is
AMSL, as PX4 reads it), MAV_CMD_DO_REPOSITION to NORTH_M / EAST_M from home, then
MAV_CMD_NAV_RETURN_TO_LAUNCH and waits until it is back over home.  Without MAVLINK20=1
pymavlink speaks MAVLink 1; PX4 (MAV_PROTO_VER 0) answers in MAVLink 1 until the peer sends
MAVLink 2, so this script flies MAVLink 1 from end to end.  Prints one line per phase and, last,
a JSON line; exits non-zero, naming the phase, when a phase takes over WAIT_S.
"""
import json
import math
import sys
import time

from pymavlink import mavutil

WAIT_S = 30.0
EARTH_RADIUS_M = 6378137.0
M = mavutil.mavlink


class Script:
    def __init__(self, url):
        self.link = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        self.pos = None                  # the last GLOBAL_POSITION_INT
        self.acks = {}                   # command -> last COMMAND_ACK result
        self.next_beat = 0.0

    def pump(self):
        """Read what arrived; a GCS heartbeat once a second (the vehicle knows where we are)."""
        if time.monotonic() >= self.next_beat:
            self.link.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self.next_beat = time.monotonic() + 1.0
        m = self.link.recv_match(blocking=True, timeout=0.05)
        if m is None:
            return
        if m.get_type() == "GLOBAL_POSITION_INT":
            self.pos = m
        elif m.get_type() == "COMMAND_ACK":
            self.acks[m.command] = m.result

    def wait(self, what, cond):
        deadline = time.monotonic() + WAIT_S
        while not cond():
            if time.monotonic() > deadline:
                sys.exit(f"timed out: {what}")
            self.pump()
        print(what, flush=True)

    def command(self, what, cmd, *params):
        """COMMAND_LONG, repeated until its COMMAND_ACK is ACCEPTED."""
        self.acks.pop(cmd, None)
        p = list(params) + [0.0] * (7 - len(params))
        t = self.link.target_system

        def accepted():
            if self.acks.get(cmd) is None and time.monotonic() >= self.resend:
                self.link.mav.command_long_send(t, 1, cmd, 0, *p)
                self.resend = time.monotonic() + 1.0
            return self.acks.get(cmd) == M.MAV_RESULT_ACCEPTED
        self.resend = 0.0
        self.wait(what, accepted)

    def distance_m(self, lat, lon):
        dn = math.radians(self.pos.lat / 1e7 - lat) * EARTH_RADIUS_M
        de = math.radians(self.pos.lon / 1e7 - lon) * EARTH_RADIUS_M * math.cos(math.radians(lat))
        return math.hypot(dn, de)


def main(url, alt_m=20.0, north_m=80.0, east_m=60.0):
    s = Script(url)
    s.wait("connected", lambda: s.link.target_system != 0 and s.pos is not None)
    home_lat, home_lon = s.pos.lat / 1e7, s.pos.lon / 1e7
    home_amsl = (s.pos.alt - s.pos.relative_alt) / 1000.0
    s.command("armed", M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    s.command("takeoff accepted", M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan,
              home_amsl + alt_m)
    s.wait("took off", lambda: s.pos.relative_alt / 1000.0 >= 0.95 * alt_m)
    lat = home_lat + math.degrees(north_m / EARTH_RADIUS_M)
    lon = home_lon + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(home_lat))))
    s.command("reposition accepted", M.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, lat, lon,
              home_amsl + alt_m)
    s.wait("at target", lambda: s.distance_m(lat, lon) < 2.0)
    s.command("rtl accepted", M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    s.wait("returned", lambda: s.distance_m(home_lat, home_lon) < 2.0)
    print(json.dumps({"wire": s.link.WIRE_PROTOCOL_VERSION}), flush=True)
    s.link.close()


if __name__ == "__main__":
    main(sys.argv[1], *(float(a) for a in sys.argv[2:5]))
