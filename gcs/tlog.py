"""The telemetry log (``.tlog``), the format QGroundControl, MAVProxy and pymavlink share.

Each record is an 8-byte big-endian unsigned integer, the GCS's UNIX time of reception in
microseconds, followed by the raw bytes of one MAVLink frame exactly as received (header,
payload, CRC, signature if any).  No file header, no index.  ``mavlogdump.py FILE`` lists it;
``mavutil.mavlink_connection(FILE)`` replays it.  Only frames that parsed (CRC good) are logged,
one record per frame, so a reader never has to resynchronise on garbage.

Writes go through a buffered file flushed every ``flush_every_s`` wall seconds and on close;
a crash loses at most that much.
"""
from __future__ import annotations

import struct
import time
from pathlib import Path

__all__ = ["TlogWriter", "read_tlog"]

_STAMP = struct.Struct(">Q")


class TlogWriter:
    def __init__(self, path: str | Path, flush_every_s: float = 1.0):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "wb", buffering=1 << 16)
        self.flush_every_s = float(flush_every_s)
        self._last_flush = time.monotonic()
        self.records = 0
        self.bytes = 0

    @property
    def closed(self) -> bool:
        return self._f.closed

    def write(self, frame: bytes, t_unix_s: float | None = None) -> None:
        """One record: ``frame`` stamped with ``t_unix_s`` (default: now)."""
        if self._f.closed:
            return
        t = time.time() if t_unix_s is None else t_unix_s
        self._f.write(_STAMP.pack(int(t * 1e6)))
        self._f.write(frame)
        self.records += 1
        self.bytes += 8 + len(frame)
        now = time.monotonic()
        if now - self._last_flush >= self.flush_every_s:
            self._f.flush()
            self._last_flush = now

    def flush(self) -> None:
        if not self._f.closed:
            self._f.flush()

    def close(self) -> None:
        if not self._f.closed:
            self._f.flush()
            self._f.close()

    def __enter__(self) -> "TlogWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_tlog(path: str | Path, dialect) -> list[tuple[float, object]]:
    """(UNIX time s, decoded message) for every record of a tlog written by ``TlogWriter``.

    Test and tooling helper: frames are decoded with ``dialect`` one record at a time.
    """
    data = Path(path).read_bytes()
    out = []
    from vehicle_sim.protocol import robust_parser
    parser = robust_parser(dialect)
    i = 0
    while i + 8 < len(data):
        (us,) = _STAMP.unpack_from(data, i)
        i += 8
        # the frame length comes from the header: v2 = 12 + len (+13 signed), v1 = 8 + len
        magic, plen = data[i], data[i + 1]
        if magic == 0xFD:
            n = 12 + plen + (13 if data[i + 2] & 1 else 0)
        else:
            n = 8 + plen
        msgs = parser.parse_buffer(data[i:i + n]) or []
        for m in msgs:
            if m.get_type() != "BAD_DATA":
                out.append((us / 1e6, m))
        i += n
    return out
