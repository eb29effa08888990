"""What the ground station decodes: every message of the dialects it can meet.

A swarmfire fleet speaks common.xml and our dialect (``vehicle_sim/protocol/swarmfire.xml``:
THERMAL_READING, FIRE_REPORT, LOCKSTEP_*, FIRE_OUT); an ArduPilot vehicle (ours in its flavour, a
SITL, a real one) also sends ardupilotmega.xml's (EKF_STATUS_REPORT 193, which DroneKit waits
for, AHRS, POWER_STATUS, MEMINFO...).  The vehicles' and the mission layer's parsers know only the
first two (what they need); a station that dropped the third counted every EKF_STATUS_REPORT as a
bad frame ("unknown_id") and, since the dropped frames still took sequence numbers, as
sequence-gap loss: ``bad=4670``, ``lost 1557``, loss_ratio 0.07 and every ArduPilot row "lossy" on
a clean loopback link (issue 19).

``gcs_dialect(base)`` is the station's own copy of the swarmfire dialect module (the generated
file loaded again under another name, so nobody else's parser changes) whose message map also
holds every ardupilotmega message it lacks (pymavlink's generated ardupilotmega, with its own
CRC_EXTRA: a frame is decoded and CRC-checked as its dialect defines it).  What is still unknown
(a message id of none of them) is not corrupt, only undecodable: the parser returns it as an
``UNDECODED`` message carrying its header (system, component, sequence), so the fleet table counts
its sequence number (no false loss) and the station counts it apart from bad frames
(``gcs.undecoded``, by id).  Its CRC cannot be checked (no CRC_EXTRA), which is why with MAVLink 2
signing on such a frame stays a bad ``unknown_id`` one: its signature would be unchecked too.
"""
from __future__ import annotations

import importlib.util
import struct
import threading

__all__ = ["gcs_dialect", "UNDECODED"]

UNDECODED = "UNDECODED"
_V1 = 0xFE
_lock = threading.Lock()
_cache: dict[str, object] = {}


def _extend(mod) -> None:
    from pymavlink.dialects.v20 import ardupilotmega
    for msgid, cls in ardupilotmega.mavlink_map.items():
        mod.mavlink_map.setdefault(msgid, cls)

    class Undecoded(mod.MAVLink_message):
        """A frame of a message id no dialect here defines: header only, payload kept raw."""

        def __init__(self, msgid: int, msgbuf):
            super().__init__(msgid, UNDECODED)
            self.msgid = int(msgid)
            self._msgbuf = bytearray(msgbuf)
            self._fieldnames = []
            self._instance_field = None

    class GcsMAVLink(mod.MAVLink):
        def decode(self, msgbuf):
            m = super().decode(msgbuf)
            if isinstance(m, mod.MAVLink_unknown) and self.signing.secret_key is None:
                return _with_header(mod, Undecoded(_msgid_of(msgbuf), msgbuf), msgbuf)
            return m

    mod.MAVLink = GcsMAVLink
    mod.GCS_EXTENDED = True


def _msgid_of(msgbuf) -> int:
    if msgbuf[0] == _V1:
        return msgbuf[5]
    return msgbuf[7] | (msgbuf[8] << 8) | (msgbuf[9] << 16)


def _with_header(mod, m, msgbuf):
    """The header fields of a frame (read, not packed): MAVLink 2 ``<BBBBBBBHB``, 1 ``<BBBBBB``."""
    if msgbuf[0] == _V1:
        _, mlen, seq, sysid, compid, msgid = struct.unpack("<BBBBBB", bytes(msgbuf[:6]))
        inc = comp = 0
    else:
        _, mlen, inc, comp, seq, sysid, compid = struct.unpack("<BBBBBBB", bytes(msgbuf[:7]))
        msgid = _msgid_of(msgbuf)
    m._header = mod.MAVLink_header(msgid, inc, comp, mlen, seq, sysid, compid)
    return m


def gcs_dialect(base=None):
    """The station's dialect: ``base`` (default the swarmfire dialect) + ardupilotmega, as a
    module of its own; ``base`` itself is left as it is.  Idempotent."""
    if base is None:
        from vehicle_sim.protocol import load_dialect
        base = load_dialect()
    if getattr(base, "GCS_EXTENDED", False):
        return base
    with _lock:
        mod = _cache.get(base.__file__)
        if mod is None:
            spec = importlib.util.spec_from_file_location(base.__name__ + "_gcs", base.__file__)
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            _extend(mod)
            _cache[base.__file__] = mod
        return mod
