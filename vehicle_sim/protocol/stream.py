"""MAVLink over a byte stream (TCP): cutting it into whole frames.

UDP carries whole frames per datagram; a TCP stream does not, so its bytes are cut at frame
boundaries read from the headers (MAVLink 2: 0xFD, payload length, incompat flags (signed: 13
more bytes); MAVLink 1: 0xFE, payload length) before they go to a parser or a UDP socket.
Only the length fields are read: frames are passed on, never decoded or re-packed here.
"""
from __future__ import annotations

from vehicle_sim.protocol import add_to_batch

__all__ = ["split_frames", "chunks"]

_V1, _V2 = 0xFE, 0xFD


def split_frames(buf: bytearray) -> list[bytes]:
    """Cut the whole frames off the front of ``buf`` (which keeps the incomplete rest).  Bytes
    before a frame start are dropped."""
    out = []
    while buf:
        start = next((k for k, b in enumerate(buf) if b in (_V1, _V2)), None)
        if start is None:
            buf.clear()
            break
        if start:
            del buf[:start]
        if len(buf) < 3:
            break
        if buf[0] == _V2:
            size = 12 + buf[1] + (13 if buf[2] & 0x01 else 0)
        else:
            size = 8 + buf[1]
        if len(buf) < size:
            break
        out.append(bytes(buf[:size]))
        del buf[:size]
    return out


def chunks(frames: list[bytes], max_bytes: int) -> list[bytes]:
    """Whole frames joined into pieces of at most ``max_bytes`` (a frame is never split)."""
    out, cur = [], bytearray()
    for f in frames:
        add_to_batch(cur, f, out.append, max_bytes)
    if cur:
        out.append(bytes(cur))
    return out
