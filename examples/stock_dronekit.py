"""A stock DroneKit script, as found in DroneKit's own examples: no MAVLINK20, no swarmfire import.

    python examples/stock_dronekit.py udpout:127.0.0.1:14580 [ALT_M NORTH_M EAST_M]

Connects to an ArduCopter-flavoured vehicle (``swarmfire sim --autopilot ardupilot``), switches
to GUIDED, arms, takes off to ALT_M, flies NORTH_M / EAST_M from the take-off point, then RTL
and waits until it is back over home.  It starts in MAVLink 1, as every script without
MAVLINK20=1 does; pymavlink switches it to MAVLink 2 on the vehicle's first MAVLink 2 frame
(ArduPilot sends MAVLink 2 from the start).  Prints one line per phase and, last, a JSON line
with what DroneKit saw; exits non-zero, naming the phase, when a phase takes over WAIT_S.
"""
import json
import math
import sys
import time

import dronekit

WAIT_S = 30.0
EARTH_RADIUS_M = 6378137.0          # the flat-earth step of DroneKit's examples (get_location_metres)


def wait(what, cond):
    deadline = time.monotonic() + WAIT_S
    while not cond():
        if time.monotonic() > deadline:
            sys.exit(f"timed out: {what}")
        time.sleep(0.05)
    print(what, flush=True)


def offset(loc, north_m, east_m, alt_m):
    lat = loc.lat + math.degrees(north_m / EARTH_RADIUS_M)
    lon = loc.lon + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(loc.lat))))
    return dronekit.LocationGlobalRelative(lat, lon, alt_m)


def distance_m(a, b):
    dn = math.radians(b.lat - a.lat) * EARTH_RADIUS_M
    de = math.radians(b.lon - a.lon) * EARTH_RADIUS_M * math.cos(math.radians(a.lat))
    return math.hypot(dn, de)


def main(url, alt_m=20.0, north_m=80.0, east_m=60.0):
    vehicle = dronekit.connect(url, wait_ready=True, heartbeat_timeout=15, timeout=30)
    print("connected", flush=True)
    try:
        home = vehicle.location.global_relative_frame
        vehicle.mode = dronekit.VehicleMode("GUIDED")
        wait("guided", lambda: vehicle.mode.name == "GUIDED")
        vehicle.armed = True
        wait("armed", lambda: vehicle.armed)
        vehicle.simple_takeoff(alt_m)
        wait("took off", lambda: vehicle.location.global_relative_frame.alt >= 0.95 * alt_m)
        target = offset(home, north_m, east_m, alt_m)
        vehicle.simple_goto(target)
        wait("at target", lambda: distance_m(vehicle.location.global_relative_frame, target) < 2.0)
        vehicle.mode = dronekit.VehicleMode("RTL")
        wait("returned", lambda: distance_m(vehicle.location.global_relative_frame, home) < 2.0)
        print(json.dumps({"mode": vehicle.mode.name, "armed": bool(vehicle.armed),
                          "wire": vehicle._master.WIRE_PROTOCOL_VERSION}), flush=True)
    finally:
        vehicle.close()


if __name__ == "__main__":
    main(sys.argv[1], *(float(a) for a in sys.argv[2:5]))
