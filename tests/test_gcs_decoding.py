"""The ground station decodes every message of the dialects it can meet (common, ardupilotmega,
ours): an ArduPilot vehicle's EKF_STATUS_REPORT is a message, not a bad frame, and not sequence
loss; a message id of none of them is counted apart (``undecoded``), never as bad or lost; a
corrupt frame is still bad, and the sequence gap it leaves is real loss (issue 19, gcs/decode.py).

Real UDP on 127.0.0.1; every wait bounded in wall time.
"""
from __future__ import annotations

import os
import socket
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

from gcs.station import GroundStation                                     # noqa: E402
from vehicle_sim.protocol import ardupilotmega_message, load_dialect       # noqa: E402
from vehicle_sim.scenario import load_scenario                            # noqa: E402
from sitl_helpers import start_sim                                        # noqa: E402

ONE_FIRE = Path(__file__).parent / "data" / "one_fire.toml"


class _Frames:
    def __init__(self):
        self.frames: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.frames.append(bytes(buf))


def _poll_until(gs, cond, wall_s=5.0):
    deadline = time.monotonic() + wall_s
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        gs.poll(0.02)


def test_ardupilot_messages_decoded_unknown_ids_apart_corrupt_frames_bad():
    from pymavlink.dialects.v20 import development
    d = load_dialect()
    out = _Frames()
    mav = d.MAVLink(out, srcSystem=3, srcComponent=1)
    mav.heartbeat_send(2, 3, 1, 4, 4)                                   # seq 0: ArduCopter
    for _ in range(20):
        mav.send(ardupilotmega_message("EKF_STATUS_REPORT", 0x1FF, 0.1, 0.1, 0.1, 0.1, 0.1))
        mav.send(development.MAVLink_mission_checksum_message(0, 1234))  # in no dialect of ours
        mav.heartbeat_send(2, 3, 1, 4, 4)
    corrupt = bytearray(out.frames[-1])
    corrupt[-3] ^= 0xFF                                                 # payload byte: bad CRC
    mav.heartbeat_send(2, 3, 1, 4, 4)
    frames = out.frames[:-2] + [bytes(corrupt), out.frames[-1]]
    gs = GroundStation(("127.0.0.1", 0))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for f in frames:
            sock.sendto(f, gs.address)
        _poll_until(gs, lambda: gs.messages >= len(frames) - 1)
        v = gs.fleet.get(3)
        stats = gs.link_stats()
    finally:
        sock.close()
        gs.close()
    assert stats["bad"] == 1 and stats["bad_by_kind"] == {"bad_crc": 1}       # the corrupt one
    assert stats["undecoded"] == 20 and stats["undecoded_by_id"] == {"53": 20}
    assert gs.messages == len(frames) - 1
    assert v.rx_packets == len(frames) - 1
    assert v.lost == 1                      # the corrupt frame's sequence number: real loss


def test_ardupilot_vehicles_on_a_clean_loopback_link_show_no_loss():
    """ArduCopter-flavoured vehicles streaming to the GCS (``sim --gcs-out``), their streams
    asked for (REQUEST_DATA_STREAM, as a mission layer does): EKF_STATUS_REPORT decoded, no bad
    frame, no loss on any row (so no row is "lossy" in the web view: loss_ratio > 0.02)."""
    scn = load_scenario(ONE_FIRE)
    gs = GroundStation(("127.0.0.1", 0), scenario=scn)
    sim = start_sim(scn, n=2, speedup=5.0, airborne=True, autopilot="ardupilot", gcs_out=gs.address)
    d = load_dialect()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    seen: dict[str, int] = {}
    handle = gs.handle

    def count(msg, src=None, **kw):
        seen[msg.get_type()] = seen.get(msg.get_type(), 0) + 1
        handle(msg, src, **kw)
    gs.handle = count
    try:
        for k in range(2):
            class To:
                def write(self, buf, port=sim.base_port + k):
                    sock.sendto(buf, ("127.0.0.1", port))
            mav = d.MAVLink(To(), srcSystem=251, srcComponent=191)
            mav.heartbeat_send(18, 8, 0, 0, 4)
            mav.request_data_stream_send(k + 1, 1, 0, 4, 1)              # every stream, 4 Hz
        _poll_until(gs, lambda: seen.get("EKF_STATUS_REPORT", 0) >= 40, wall_s=15.0)
        rows = gs.fleet_rows()
        stats = gs.link_stats()
    finally:
        sock.close()
        sim.stop()
        gs.close()
    assert stats["bad"] == 0 and stats["undecoded"] == 0, stats
    assert len(rows) == 2 and all(r["lost"] == 0 and r["loss_ratio"] == 0.0 for r in rows), rows
