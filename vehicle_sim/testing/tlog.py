"""Telemetry logs (.tlog) of a test's MAVLink traffic, one file per vehicle.

The format MAVProxy and QGroundControl write and pymavlink's ``mavlogdump.py`` reads: every
MAVLink frame preceded by its receive time, a big-endian unsigned 64-bit count of microseconds
since the Unix epoch (pymavlink ``mavutil.mavlogfile``).  A datagram carrying several frames (the
simulator batches a step's frames into one) is written as one record per frame.
"""
from __future__ import annotations

import struct
import threading
import time
from pathlib import Path

__all__ = ["TlogWriter"]


class TlogWriter:
    """A .tlog file; ``write_frames`` is safe to call from several threads (the simulator's
    thread records what a vehicle receives, the driver's thread what it sends)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "wb")
        self._lock = threading.Lock()

    def write_frames(self, frames, t_unix_s: float | None = None) -> None:
        """``frames``: raw MAVLink frames (bytes of one message each, ``msg.get_msgbuf()``)."""
        stamp = struct.pack(">Q", int((time.time() if t_unix_s is None else t_unix_s) * 1e6))
        with self._lock:
            if not self._f.closed:
                self._f.write(b"".join(stamp + fr for fr in frames))

    def close(self) -> None:
        with self._lock:
            self._f.close()
