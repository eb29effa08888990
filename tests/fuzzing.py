"""Hypothesis strategies for fuzzing the three UDP inputs (vehicles, mission layer, GCS).

Valid frames are encoded by the generated dialect's own encoder (never hand-packed) from random
field values (NaN, inf, extreme integers, random text); ``datagrams()`` then mixes them with
mutations of those frames (byte flips, truncation, splices, MAVLink 1 re-encoding, a wrong magic or
message id) and plain random bytes.  ``TRIED`` counts every datagram drawn, for the docs.
"""
from __future__ import annotations

import os

from hypothesis import strategies as st

from vehicle_sim.protocol import load_dialect

TRIED = {"n": 0}
DIALECT = load_dialect()

# Messages an input handles (commands, setpoints, telemetry, our own), plus a few it does not.
NAMES = ["COMMAND_LONG", "COMMAND_INT", "SET_POSITION_TARGET_LOCAL_NED", "SET_MODE", "HEARTBEAT",
         "PARAM_SET", "PARAM_REQUEST_READ", "PARAM_REQUEST_LIST", "MISSION_COUNT",
         "MISSION_REQUEST_LIST", "REQUEST_DATA_STREAM", "TIMESYNC", "LOCKSTEP_TICK",
         "LOCKSTEP_READY", "THERMAL_READING", "FIRE_REPORT", "FIRE_OUT", "STATUSTEXT", "COMMAND_ACK",
         "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "SYS_STATUS", "BATTERY_STATUS",
         "EXTENDED_SYS_STATE", "NAMED_VALUE_INT", "SYSTEM_TIME", "ATTITUDE", "MISSION_CLEAR_ALL"]
CLASSES = [c for c in DIALECT.mavlink_map.values() if c.msgname in NAMES]
_INT = {"uint8_t": (0, 2**8 - 1), "int8_t": (-2**7, 2**7 - 1), "uint16_t": (0, 2**16 - 1),
        "int16_t": (-2**15, 2**15 - 1), "uint32_t": (0, 2**32 - 1), "int32_t": (-2**31, 2**31 - 1),
        "uint64_t": (0, 2**64 - 1), "int64_t": (-2**63, 2**63 - 1)}
COMMANDS = [20, 21, 22, 176, 179, 187, 192, 300, 400, 510, 511, 512, 520, 0, 65535]


class _Buf:
    def __init__(self):
        self.frames = []

    def write(self, b):
        self.frames.append(bytes(b))


def _value(ftype: str, name: str, length: int, target: int):
    if ftype in ("float", "double"):
        one = st.one_of(st.floats(width=32 if ftype == "float" else 64),
                        st.sampled_from([0.0, 1.0, 6.0, 21196.0, -1.0, 1e9]))
    elif ftype == "char":
        return st.binary(max_size=length or 1)
    else:
        lo, hi = _INT[ftype]
        special = [lo, hi, 0, 1]
        if name in ("target_system",):
            special += [target, 0, 255]
        if name == "command":
            special += COMMANDS
        if name in ("coordinate_frame", "frame"):
            special += [1, 7, 8, 9, 0, 21]
        if name == "type_mask":
            special += [0x09F8, 0x0DC0, 0x0DC7, 0x0DF8, 0xFFFF, 0]
        if name in ("target_component",):
            special += [1, 0]
        one = st.one_of(st.integers(lo, hi), st.sampled_from(special))
    return st.lists(one, min_size=length, max_size=length) if length else one


@st.composite
def valid_frame(draw, target: int = 1, src_system=None):
    cls = draw(st.sampled_from(CLASSES))
    values = [draw(_value(t, n, L, target)) for n, t, L in
              zip(cls.fieldnames, [cls.fieldtypes[cls.fieldnames.index(n)] for n in cls.fieldnames],
                  [cls.array_lengths[cls.ordered_fieldnames.index(n)] for n in cls.fieldnames])]
    src = draw(st.sampled_from([255, 250, target, 7]) if src_system is None else st.just(src_system))
    comp = draw(st.sampled_from([1, 190, 191, 0]))
    buf = _Buf()
    mav = DIALECT.MAVLink(buf, srcSystem=src, srcComponent=comp)
    v1 = cls.id < 256 and draw(st.integers(0, 9)) == 0
    try:
        mav.send(cls(*values), force_mavlink1=v1)
    except Exception:                    # a value the encoder itself refuses: send a heartbeat
        buf.frames = []
        mav.heartbeat_send(6, 8, 0, 0, 4)
    return buf.frames[-1]


@st.composite
def mutated(draw, frame: bytes):
    b = bytearray(frame)
    op = draw(st.integers(0, 7))
    if op == 0 and b:                                    # flip bits of one byte
        i = draw(st.integers(0, len(b) - 1))
        b[i] ^= draw(st.integers(1, 255))
    elif op == 1:                                        # truncate
        b = b[:draw(st.integers(0, max(0, len(b) - 1)))]
    elif op == 2:                                        # trailing garbage / half a frame
        b += draw(st.binary(max_size=40))
    elif op == 3:                                        # garbage before
        b = bytearray(draw(st.binary(max_size=40))) + b
    elif op == 4 and len(b) > 9:                         # an unknown / other message id
        b[7], b[8], b[9] = draw(st.integers(0, 255)), draw(st.integers(0, 255)), draw(st.integers(0, 255))
    elif op == 5 and b:                                  # wrong magic (v1 / garbage)
        b[0] = draw(st.sampled_from([0xFE, 0x00, 0xFD]))
    elif op == 6 and len(b) > 1:                         # wrong length byte
        b[1] = draw(st.integers(0, 255))
    else:                                                # the frame twice (one datagram)
        b = b + b
    return bytes(b)


@st.composite
def datagrams(draw, target: int = 1, src_system=None):
    kind = draw(st.integers(0, 9))
    TRIED["n"] += 1
    if kind <= 3:
        return draw(valid_frame(target, src_system))
    if kind <= 7:
        return draw(mutated(draw(valid_frame(target, src_system))))
    if kind == 8:
        return draw(st.binary(max_size=600))
    return draw(st.sampled_from([b"", b"\xfd", b"\xfe", bytes(70000 // 2), os.urandom(5000)]))


def soak_examples() -> int:
    return int(os.environ.get("SWARMFIRE_SOAK_EXAMPLES", "20000"))
