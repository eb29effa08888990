"""The wire contract of the swarmfire SITL: dialect, ids, units, port scheme, NED conversion.

This is the one module of ``vehicle_sim`` that ``mission`` and ``gcs`` may import (DESIGN.md).
Everything a client needs to talk to a simulated vehicle is here; docs/sitl.md explains it
(sections "Port scheme and ids", "Frames and home", "Dialect").  Vehicle instance ``i`` is
system ``i + 1``, component 1, on UDP ``base_port + i``.  Scenario frame: metres, x east, y north,
origin at the home position; every vehicle's local NED frame has that same origin.
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import importlib.util
import math
import os
import shutil
import struct
import tempfile
import threading
from pathlib import Path
from types import ModuleType

# pymavlink reloads its process-global dialect on the first MAVLink 2 frame unless this is set
# before it is imported (MAVLINK-NOTES.md).  setdefault: never override a caller's choice.
os.environ.setdefault("MAVLINK20", "1")

__all__ = [
    "DIALECT_XML", "load_dialect", "robust_parser",
    "MSG_THERMAL_READING", "MSG_FIRE_REPORT", "MSG_LOCKSTEP_TICK", "MSG_LOCKSTEP_READY", "MSG_FIRE_OUT",
    "DEFAULT_BASE_PORT", "MAX_VEHICLES", "GCS_SYSID", "MISSION_SYSID", "BATCH_BYTES",
    "add_to_batch", "batched", "sent_together",
    "sysid_of", "port_of", "pymavlink_url", "mavsdk_url",
    "Px4Mode", "px4_custom_mode", "px4_mode_name",
    "AUTOPILOTS", "MAV_AUTOPILOT_PX4", "MAV_AUTOPILOT_ARDUPILOTMEGA", "CopterMode", "copter_mode_name",
    "autopilot_of_heartbeat", "ardupilotmega_message",
    "FIRE_FLAG_DETECTED", "SPRAY_ACTUATOR_INDEX", "SPRAY_SERVO_CHANNEL", "SPRAY_SERVO_PWM_ON",
    "scenario_to_ned", "ned_to_scenario", "ned_to_geodetic", "geodetic_to_ned",
    "param_float_to_int", "param_int_to_float",
]

DIALECT_XML = Path(__file__).with_name("swarmfire.xml")

MSG_THERMAL_READING = 53100
MSG_FIRE_REPORT = 53101
MSG_LOCKSTEP_TICK = 53102
MSG_LOCKSTEP_READY = 53103
MSG_FIRE_OUT = 53104

FIRE_FLAG_DETECTED = 1          # FIRE_REPORT.flags bit 0: probability > gamma, profile valid
SPRAY_ACTUATOR_INDEX = 1        # MAV_CMD_DO_SET_ACTUATOR param1 (actuator 1 of set 0) = sprayer
# ArduCopter flavour: MAV_CMD_DO_SET_SERVO on this output (SERVO9, AUX1 of a Pixhawk) is the
# sprayer's pump: a PWM of at least SPRAY_SERVO_PWM_ON us turns it on, less turns it off
SPRAY_SERVO_CHANNEL = 9
SPRAY_SERVO_PWM_ON = 1500

DEFAULT_BASE_PORT = 14580
MAX_VEHICLES = 250
GCS_SYSID = 255
# The network's system ids: vehicles 1..MAX_VEHICLES, the mission layer 251 (clear of every
# vehicle: a vehicle ignores frames from its own sysid, so 250 would silence vehicle 250), GCS 255.
MISSION_SYSID = 251
# A batch of frames goes out as one datagram of at most this many bytes (an Ethernet MTU less
# the IP and UDP headers), as PX4's mavlink module fills one UDP packet with several messages.
BATCH_BYTES = 1400


def add_to_batch(batch: bytearray, frame: bytes, send, max_bytes: int = BATCH_BYTES) -> None:
    """Append a whole frame to a datagram being filled; ``send`` the batch first if the frame
    would push it past ``max_bytes`` (frames are never split across datagrams)."""
    if batch and len(batch) + len(frame) > max_bytes:
        send(bytes(batch))
        batch.clear()
    batch += frame


@contextlib.contextmanager
def batched(link, nested: bool):
    """Inside the block, the frames ``link`` sends go out packed in as few datagrams as fit
    (whole frames, up to BATCH_BYTES each, in order), as PX4 packs its UDP packets; ``nested``
    (a batch of the link's already open): the outer one sends them.  ``link`` has
    ``start_batch``, ``flush`` and ``end_batch``."""
    if nested:
        yield
        return
    link.start_batch()
    try:
        yield
    finally:
        try:
            link.flush()
        finally:
            link.end_batch()


@contextlib.contextmanager
def sent_together(links):
    """Hold every datagram the ``links`` send inside the block, then send them back to back in
    order.  A link sends through ``link.held`` when it is a list, appending ``(send, args)``.
    Lockstep: a tick's whole burst reaches the peer together, so it wakes once per tick rather
    than once per vehicle (each wake-up a context switch, and a costly one in a VM)."""
    held: list = []
    for link in links:
        link.held = held
    try:
        yield
    finally:
        for link in links:
            link.held = None
        for send, args in held:
            send(*args)


# -- ids and ports -----------------------------------------------------------------------------
def sysid_of(instance: int) -> int:
    return int(instance) + 1


def port_of(instance: int, base_port: int = DEFAULT_BASE_PORT) -> int:
    if not 0 <= instance < MAX_VEHICLES:
        raise ValueError(f"vehicle instance must be in 0..{MAX_VEHICLES - 1}, got {instance}")
    return int(base_port) + int(instance)


def pymavlink_url(instance: int, base_port: int = DEFAULT_BASE_PORT, host: str = "127.0.0.1") -> str:
    """``mavutil.mavlink_connection`` string: the client sends first, the vehicle answers it."""
    return f"udpout:{host}:{port_of(instance, base_port)}"


def mavsdk_url(instance: int, base_port: int = DEFAULT_BASE_PORT, host: str = "127.0.0.1") -> str:
    return f"udpout://{host}:{port_of(instance, base_port)}"


# -- PX4 modes ---------------------------------------------------------------------------------
class Px4Mode:
    """PX4 custom_mode values: (main << 16) | (sub << 24)."""
    MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_ACRO, MAIN_OFFBOARD, MAIN_STABILIZED = (
        1, 2, 3, 4, 5, 6, 7)
    SUB_READY, SUB_TAKEOFF, SUB_LOITER, SUB_MISSION, SUB_RTL, SUB_LAND = 1, 2, 3, 4, 5, 6


def px4_custom_mode(main: int, sub: int = 0) -> int:
    return (int(main) << 16) | (int(sub) << 24)


_MAIN_NAMES = {v: k[5:] for k, v in vars(Px4Mode).items() if k.startswith("MAIN_")}
_SUB_NAMES = {v: k[4:] for k, v in vars(Px4Mode).items() if k.startswith("SUB_")}


def px4_mode_name(custom_mode: int) -> str:
    main = (int(custom_mode) >> 16) & 0xFF
    sub = (int(custom_mode) >> 24) & 0xFF
    name = _MAIN_NAMES.get(main, f"MAIN{main}")
    if main == Px4Mode.MAIN_AUTO:
        name += "." + _SUB_NAMES.get(sub, f"SUB{sub}")
    return name


# -- autopilot flavours ------------------------------------------------------------------------
# A simulated vehicle imitates one of these (``Sim(autopilot=...)``, ``swarmfire sim
# --autopilot``); a client tells them apart by HEARTBEAT.autopilot, as it would real ones.
AUTOPILOTS = ("px4", "ardupilot")
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12


def autopilot_of_heartbeat(autopilot_field: int) -> str | None:
    """'px4' / 'ardupilot' from HEARTBEAT.autopilot (None for anything else)."""
    return {MAV_AUTOPILOT_PX4: "px4", MAV_AUTOPILOT_ARDUPILOTMEGA: "ardupilot"}.get(int(autopilot_field))


def ardupilotmega_message(name: str, *fields):
    """A message of pymavlink's ardupilotmega dialect (e.g. EKF_STATUS_REPORT, which ArduPilot
    clients such as DroneKit wait for), for an encoder of the swarmfire dialect to send:
    ``mav.send(msg)`` packs it with the message's own CRC_EXTRA."""
    from pymavlink.dialects.v20 import ardupilotmega
    return getattr(ardupilotmega, f"MAVLink_{name.lower()}_message")(*fields)


class CopterMode:
    """ArduCopter custom_mode numbers (ArduCopter/mode.h, ``enum class Mode::Number``)."""
    STABILIZE, ACRO, ALT_HOLD, AUTO, GUIDED, LOITER, RTL, CIRCLE = 0, 1, 2, 3, 4, 5, 6, 7
    LAND, DRIFT, SPORT, FLIP, AUTOTUNE, POSHOLD, BRAKE, THROW = 9, 11, 13, 14, 15, 16, 17, 18
    AVOID_ADSB, GUIDED_NOGPS, SMART_RTL, FLOWHOLD, FOLLOW, ZIGZAG = 19, 20, 21, 22, 23, 24
    SYSTEMID, AUTOROTATE, AUTO_RTL, TURTLE = 25, 26, 27, 28


_COPTER_NAMES = {v: k for k, v in vars(CopterMode).items() if k.isupper()}


def copter_mode_name(custom_mode: int) -> str:
    """ArduCopter's name for a mode number (as ``Mode::name()`` and pymavlink's mode_mapping_acm)."""
    return _COPTER_NAMES.get(int(custom_mode), f"Mode({int(custom_mode)})")


# -- frames ------------------------------------------------------------------------------------
def scenario_to_ned(x_east_m: float, y_north_m: float, altitude_m: float = 0.0):
    """Scenario (x east, y north, altitude up) -> local NED (north, east, down)."""
    return y_north_m, x_east_m, -altitude_m


def ned_to_scenario(north_m: float, east_m: float, down_m: float = 0.0):
    """Local NED -> scenario (x east, y north, altitude up)."""
    return east_m, north_m, -down_m


def _wgs84_radii(lat_deg: float) -> tuple[float, float]:
    """Meridian (M) and prime-vertical (N) radii of curvature of WGS-84 at a latitude."""
    a, f = 6378137.0, 1.0 / 298.257223563
    e2 = f * (2.0 - f)
    s2 = math.sin(math.radians(lat_deg)) ** 2
    w = math.sqrt(1.0 - e2 * s2)
    return a * (1.0 - e2) / w ** 3, a / w


def ned_to_geodetic(north_m: float, east_m: float, down_m: float,
                    home_lat_deg: float, home_lon_deg: float, home_alt_m: float):
    """Local NED (origin at home) -> (lat_deg, lon_deg, alt_amsl_m).

    Local tangent plane on the WGS-84 ellipsoid: north and east scaled by the meridian and
    prime-vertical radii of curvature at home: ranges from home within 1 m over the paper's
    10 km area (tests/test_export.py compares with pyproj's geodesics)."""
    M, N = _wgs84_radii(home_lat_deg)
    lat = home_lat_deg + math.degrees(north_m / M)
    lon = home_lon_deg + math.degrees(east_m / (N * math.cos(math.radians(home_lat_deg))))
    return lat, lon, home_alt_m - down_m


def geodetic_to_ned(lat_deg: float, lon_deg: float, alt_m: float,
                    home_lat_deg: float, home_lon_deg: float, home_alt_m: float):
    """Inverse of ``ned_to_geodetic``."""
    M, N = _wgs84_radii(home_lat_deg)
    north = math.radians(lat_deg - home_lat_deg) * M
    east = math.radians(lon_deg - home_lon_deg) * N * math.cos(math.radians(home_lat_deg))
    return north, east, home_alt_m - alt_m


# -- PX4 parameter encoding (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE) ---------------------
def param_int_to_float(value: int) -> float:
    """An INT32 parameter as PX4 sends it: the int's four bytes reinterpreted as a float."""
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


def param_float_to_int(value: float) -> int:
    return struct.unpack("<i", struct.pack("<f", float(value)))[0]


# -- dialect generation ------------------------------------------------------------------------
_lock = threading.Lock()
_cache: dict[str, ModuleType] = {}


def _cache_dirs() -> list[Path]:
    env = os.environ.get("SWARMFIRE_DIALECT_CACHE")
    user = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "swarmfire"
    return ([Path(env)] if env else []) + [Path(__file__).with_name("_generated"), user]


def _generate(target: Path, xml_text: bytes) -> None:
    from pymavlink.generator import mavgen, mavparse
    import pymavlink
    src_dir = Path(pymavlink.__file__).parent / "dialects" / "v20"
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        t = Path(tmp)
        for name in ("common.xml", "standard.xml", "minimal.xml"):
            shutil.copy(src_dir / name, t / name)
        (t / "swarmfire.xml").write_bytes(xml_text)
        out = t / "swarmfire"
        opts = mavgen.Opts(str(out), wire_protocol=mavparse.PROTOCOL_2_0, language="Python3",
                           validate=True)
        log = io.StringIO()
        with contextlib.redirect_stdout(log):    # mavgen prints its progress
            ok = mavgen.mavgen(opts, [str(t / "swarmfire.xml")])
        if not ok:
            raise RuntimeError("mavgen failed to generate the swarmfire dialect:\n" + log.getvalue())
        # (mavgen_python writes OUT.py) atomic: parallel processes never see a half-written module
        os.replace(out.with_suffix(".py"), target)


def _compile_once(target: Path) -> None:
    """The generated module's bytecode beside it, written once whatever
    ``PYTHONDONTWRITEBYTECODE`` says: 1.8 MB of Python, about a second to compile in every process
    that loads it (docs/performance.md).  ``exec_module`` reads it (recompiling a newer source)."""
    import py_compile
    cfile = importlib.util.cache_from_source(str(target))
    if not os.path.exists(cfile):
        with contextlib.suppress(OSError):      # a read-only cache: compiled on every load
            py_compile.compile(str(target), cfile=cfile, doraise=True)   # (written atomically)


def load_dialect() -> ModuleType:
    """The generated swarmfire dialect module (common.xml + our messages), generated on first use.

    The returned module is private to the caller's process and registered nowhere; create encoders
    with ``mod.MAVLink(file, srcSystem, srcComponent)``.
    """
    import pymavlink
    xml_text = DIALECT_XML.read_bytes()
    generator = Path(pymavlink.__file__).parent / "generator" / "mavgen_python.py"
    key = hashlib.sha256(xml_text + generator.read_bytes()).hexdigest()[:16]
    with _lock:
        if key in _cache:
            return _cache[key]
        last_err: Exception | None = None
        for d in _cache_dirs():
            target = d / f"swarmfire_{key}.py"
            try:
                if not target.exists():
                    _generate(target, xml_text)
                _compile_once(target)
                spec = importlib.util.spec_from_file_location(f"swarmfire_dialect_{key}", target)
                mod = importlib.util.module_from_spec(spec)
                spec.loader.exec_module(mod)
                _cache[key] = mod
                return mod
            except OSError as exc:   # read-only install location: try the next cache dir
                last_err = exc
        raise RuntimeError(f"cannot generate the swarmfire dialect: {last_err}")


def robust_parser(dialect, **ids):
    """A pymavlink parser of ``dialect`` that skips bad bytes instead of raising (``ids``:
    srcSystem, srcComponent, for a parser that also signs or packs)."""
    parser = dialect.MAVLink(None, **ids)
    parser.robust_parsing = True
    return parser
