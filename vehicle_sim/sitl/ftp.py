"""MAVFTP over FILE_TRANSFER_PROTOCOL (110), as each autopilot answers it.

The MAVLink message is packed by pymavlink; its 251-byte ``payload`` carries the FTP header
(mavlink.io/en/services/ftp.html), built here with ``struct``: seq_number u16, session u8,
opcode u8, size u8, req_opcode u8, burst_complete u8, padding u8, offset u32, then up to 239
bytes of data.  Every request gets its answer at once (a burst: one per block), seq_number + 1
with the request's session and opcode, to the sender.  ArduCopter (GCS_FTP.cpp,
``GCS_FTP::Session::handle_request``) serves ``@PARAM/param.pck`` (AP_Filesystem_Param); PX4
(mavlink_ftp.cpp, ``MavlinkFTP::_process_request``) serves nothing here.  Each one's answers:
docs/sitl.md, "MAVFTP".  One session per vehicle, as ArduPilot keeps one per client and PX4 one.
"""
from __future__ import annotations

import os
import struct
import time
from dataclasses import dataclass

__all__ = ["HANDLERS", "Op", "Err", "HEADER", "DATA_LEN", "PARAM_FILE", "param_pck", "pack_payload",
           "unpack_payload"]

HEADER = struct.Struct("<HBBBBBxI")     # seq, session, opcode, size, req_opcode, burst_complete, offset
DATA_LEN = 251 - HEADER.size           # 239
PARAM_FILE = "@PARAM/param.pck"
PCK_MAGIC, PCK_MAGIC_DEFAULTS = 0x671B, 0x671C
PCK_HEADER = struct.Struct("<HHH")     # magic, num_params, total_params
BURST_MAX_BLOCKS = 2000                # GCS_FTP's transfer_size: a whole parameter file


class Op:
    NONE, TERMINATE, RESET, LIST, OPEN_RO, READ, CREATE, WRITE = 0, 1, 2, 3, 4, 5, 6, 7
    REMOVE_FILE, CREATE_DIR, REMOVE_DIR, OPEN_WO, TRUNCATE, RENAME, CRC32, BURST_READ = (
        8, 9, 10, 11, 12, 13, 14, 15)
    ACK, NAK = 128, 129


class Err:
    NONE, FAIL, FAIL_ERRNO, INVALID_DATA_SIZE, INVALID_SESSION, NO_SESSIONS, EOF = 0, 1, 2, 3, 4, 5, 6
    UNKNOWN_COMMAND, FILE_EXISTS, FILE_PROTECTED, FILE_NOT_FOUND = 7, 8, 9, 10


# opcodes that name a path (answered FileNotFound when nothing is served there)
_PATH_OPS = (Op.LIST, Op.OPEN_RO, Op.CREATE, Op.REMOVE_FILE, Op.CREATE_DIR, Op.REMOVE_DIR,
             Op.OPEN_WO, Op.TRUNCATE, Op.RENAME, Op.CRC32)


@dataclass
class Request:
    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int
    burst_complete: int
    offset: int
    data: bytes

    @property
    def path(self) -> str:
        return self.data[:self.size].split(b"\x00", 1)[0].decode("ascii", "replace")


def unpack_payload(payload) -> Request:
    raw = bytes(payload)
    return Request(*HEADER.unpack_from(raw), raw[HEADER.size:])


def pack_payload(seq: int, session: int, opcode: int, req_opcode: int, offset: int = 0,
                 data: bytes = b"", burst_complete: bool = False) -> list[int]:
    """The 251 payload bytes of a FILE_TRANSFER_PROTOCOL answer (size = len(data))."""
    head = HEADER.pack(seq & 0xFFFF, session, opcode, len(data), req_opcode, int(burst_complete),
                       offset)
    return list(head + data + bytes(DATA_LEN - len(data)))


# -- ArduPilot's param.pck (libraries/AP_Filesystem/AP_Filesystem_Param.cpp) --------------------
_AP_TYPE = {2: (1, "b"), 4: (2, "h"), 6: (3, "i"), 9: (4, "f")}   # MAV_PARAM_TYPE -> AP type, format


def _query(path: str) -> dict:
    pairs = (part.partition("=") for part in path.partition("?")[2].split("&"))
    return {k: int(val) for k, _, val in pairs if k and val.isdigit()}


def param_pck(params, read_size: int, *, with_defaults: bool, start: int = 0, count: int = 0) -> bytes:
    """Every parameter packed as ``AP_Filesystem_Param::pack_param`` packs it: a 6-byte header
    (magic, num_params, total_params), then per parameter a type byte (AP type | flags << 4;
    flag 1: the default follows the value), a byte common_len | (name_len - 1) << 4, the name
    bytes not shared with the previous name, the value (and default) little-endian.  Zero pad
    bytes go before a parameter whose value would cross a ``read_size`` boundary (a block
    re-read after a loss then never splits a value)."""
    names = params.names[start:start + count if count else None]
    out = bytearray(PCK_HEADER.pack(PCK_MAGIC_DEFAULTS if with_defaults else PCK_MAGIC,
                                    len(names), len(params.names)))
    last = b""
    for name in names:
        value, ptype, _ = params.table[name]
        ap_type, fmt = _AP_TYPE[ptype]
        raw = name.encode("ascii")
        if not 0 < len(raw) <= 16:      # AP_MAX_NAME_SIZE: name_len - 1 has 4 bits
            raise ValueError(f"param.pck: parameter name {name!r} is not 1..16 characters")
        common = len(os.path.commonprefix([raw[:15], last[:15]]))     # (15: 4 bits)
        if common == len(raw):          # a name that is a prefix of the last: one byte kept
            common -= 1
        default = params.defaults.get(name, value)
        flags = 1 if with_defaults and default != value else 0
        body = raw[common:]
        tlen = struct.calcsize(fmt)
        entry = bytes([ap_type | flags << 4, common | (len(body) - 1) << 4]) + body
        entry += struct.pack("<" + fmt, value) + (struct.pack("<" + fmt, default) if flags else b"")
        value_end = len(out) + 2 + len(body) + tlen
        mod = value_end % read_size
        if tlen > 1 and 0 < mod < tlen:
            out += bytes(tlen - mod)
        out += entry
        last = raw
    return bytes(out)


# -- the session -----------------------------------------------------------------------------
SESSION_IDLE_WALL_S = 3.0      # GCS_FTP's FTP_SESSION_TIMEOUT: an idle session gives way to an open


@dataclass
class _Session:
    path: str
    last_wall: float
    file: bytes | None = None       # built at the first read, whose size fixes the padding


def _reply(v, m, req: Request, opcode: int, *, offset: int | None = None, data: bytes = b"",
           burst_complete: bool = False, seq: int | None = None) -> None:
    payload = pack_payload(req.seq + 1 if seq is None else seq, req.session, opcode, req.opcode,
                           req.offset if offset is None else offset, data, burst_complete)
    v.send(v.mav.file_transfer_protocol_encode(0, m.get_srcSystem(), m.get_srcComponent(), payload))


def _nak(v, m, req: Request, err: int) -> None:
    _reply(v, m, req, Op.NAK, data=bytes([err]))


def _serves(v, path: str) -> bool:
    """ArduCopter's @PARAM/param.pck (with or without its ?query); nothing on PX4."""
    return v.autopilot == "ardupilot" and path.split("?", 1)[0] == PARAM_FILE


def _open(v, m, req: Request) -> None:
    path = req.path
    if not _serves(v, path):
        _nak(v, m, req, Err.FILE_NOT_FOUND)
        return
    now = time.monotonic()
    if v.ftp is not None and now - v.ftp.last_wall < SESSION_IDLE_WALL_S:
        _nak(v, m, req, Err.FAIL)       # one file per session (GCS_FTP: Fail)
        return
    v.ftp = _Session(path, now)
    # the size at 239-byte blocks (MAVProxy's and QGroundControl's burst size; ArduPilot
    # reports a fixed 1 MiB and lets EndOfFile end the read: a client reads to EOF either way)
    size = len(param_pck(v.params, DATA_LEN, with_defaults=_query(path).get("withdefaults") == 1))
    _reply(v, m, req, Op.ACK, data=struct.pack("<I", size))


def _read(v, m, req: Request, *, burst: bool) -> None:
    if v.ftp is None:
        _nak(v, m, req, Err.FILE_NOT_FOUND if v.autopilot == "ardupilot" else Err.INVALID_SESSION)
        return
    block = min(req.size or DATA_LEN, DATA_LEN)
    if v.ftp.file is None:
        q = _query(v.ftp.path)
        v.ftp.file = param_pck(v.params, block, with_defaults=q.get("withdefaults") == 1,
                               start=q.get("start", 0), count=q.get("count", 0))
    data = v.ftp.file
    v.ftp.last_wall = time.monotonic()
    seq, offset = req.seq + 1, req.offset
    with v.batch():
        for _ in range(BURST_MAX_BLOCKS if burst else 1):
            chunk = data[offset:offset + block]
            if not chunk:
                _reply(v, m, req, Op.NAK, offset=offset, data=bytes([Err.EOF]), seq=seq)
                return
            _reply(v, m, req, Op.ACK, offset=offset, data=chunk, seq=seq,
                   burst_complete=burst and len(chunk) < block)
            if len(chunk) < block or not burst:
                return
            seq, offset = seq + 1, offset + len(chunk)


def handle_file_transfer_protocol(sim, v, m) -> None:
    if m.target_network != 0:
        return
    req = unpack_payload(m.payload)
    op = req.opcode
    if op in (Op.ACK, Op.NAK):          # answers are not requests: eaten (GCS_FTP)
        return
    if op in (Op.TERMINATE, Op.RESET):
        had = v.ftp is not None
        v.ftp = None
        if had or op == Op.RESET or v.autopilot == "ardupilot":
            _reply(v, m, req, Op.ACK)
        else:
            _nak(v, m, req, Err.INVALID_SESSION)
    elif op == Op.NONE:
        _reply(v, m, req, Op.ACK)
    elif op == Op.OPEN_RO:
        _open(v, m, req)
    elif op in (Op.READ, Op.BURST_READ):
        _read(v, m, req, burst=op == Op.BURST_READ)
    elif op in _PATH_OPS:
        _nak(v, m, req, Err.FILE_NOT_FOUND)
    elif op == Op.WRITE:                # no file is ever open for writing here
        _nak(v, m, req, Err.FILE_NOT_FOUND if v.autopilot == "ardupilot" else Err.INVALID_SESSION)
    else:
        _nak(v, m, req, Err.FAIL if v.autopilot == "ardupilot" else Err.UNKNOWN_COMMAND)


HANDLERS = {"FILE_TRANSFER_PROTOCOL": handle_file_transfer_protocol}
