"""MAVLink 1 and 2 per peer, as the autopilots do it (issue 19, item 1), and STATUSTEXT chunks.

PX4 (MAV_PROTO_VER 0) answers a MAVLink 1 peer in MAVLink 1 until the peer sends MAVLink 2;
ArduPilot (SERIALn_PROTOCOL 2) answers in MAVLink 2 and accepts MAVLink 1; a signed link refuses
MAVLink 1 (it cannot be signed).  Frames are packed by pymavlink: its MAVLink 1 build of
common.xml for the v1 side, the swarmfire dialect for v2.
"""
from __future__ import annotations

import socket
import time

from hypothesis import given, settings, strategies as st
from pymavlink.dialects.v10 import common as v1dialect

from sitl_helpers import small_scenario, start_sim
from vehicle_sim.protocol import load_dialect
from vehicle_sim.sitl.vehicle import mavlink1_copy, statustext_chunks

KEY = bytes(range(32))


class Peer:
    """A raw UDP ground station speaking MAVLink 1 (``v1``) or 2."""

    def __init__(self, sim, v1: bool):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.dest = ("127.0.0.1", sim.base_port)
        self.mav1 = v1dialect.MAVLink(self, 255, 190)
        self.mav2 = load_dialect().MAVLink(self, 255, 190)
        self.mav = self.mav1 if v1 else self.mav2
        self.parser = load_dialect().MAVLink(None)
        self.parser.robust_parsing = True

    def write(self, buf):
        self.sock.sendto(buf, self.dest)

    def datagrams(self, wall_s: float, until=None):
        """(magic bytes of the frames, messages) of each datagram for ``wall_s``, or until
        ``until(msgs)`` holds; a GCS heartbeat every 0.3 s keeps the vehicle streaming."""
        out, t_end, beat = [], time.monotonic() + wall_s, 0.0
        while time.monotonic() < t_end:
            if time.monotonic() >= beat:
                self.mav.heartbeat_send(6, 8, 0, 0, 4)
                beat = time.monotonic() + 0.3
            try:
                data, _ = self.sock.recvfrom(65536)
            except socket.timeout:
                continue
            msgs = [m for m in self.parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]
            out.append(({m.get_msgbuf()[0] for m in msgs}, msgs))
            if until is not None and until(msgs):
                break
        return out

    def close(self):
        self.sock.close()


def test_px4_answers_mavlink1_until_the_peer_speaks_mavlink2():
    sim = start_sim(small_scenario(), 1)
    p = Peer(sim, v1=True)
    try:
        p.mav.command_long_send(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)    # REQUEST_MESSAGE
        got = p.datagrams(3.0, until=lambda ms: any(m.get_type() == "AUTOPILOT_VERSION" for m in ms))
        got += p.datagrams(1.2)                                  # and a heartbeat or two
        msgs = [m for _, ms in got for m in ms]
        assert {"HEARTBEAT", "COMMAND_ACK", "AUTOPILOT_VERSION"} <= {m.get_type() for m in msgs}
        assert all(magics == {0xFE} for magics, _ in got)       # every frame MAVLink 1
        assert all(m.get_msgId() < 256 for m in msgs)           # our dialect's ids never in v1
        assert sim.vehicles[0].rx_mavlink1 >= 2
        p.mav = p.mav2                                           # the peer switches to 2 ...
        p.mav.heartbeat_send(6, 8, 0, 0, 4)
        later = p.datagrams(2.0, until=lambda ms: any(m.get_msgbuf()[0] == 0xFD for m in ms))
        assert later and 0xFD in later[-1][0]
        after = p.datagrams(1.0)                                 # ... and so does the vehicle
        assert after and all(magics == {0xFD} for magics, _ in after)
    finally:
        p.close()
        sim.close()


def test_ardupilot_answers_mavlink1_in_mavlink2():
    sim = start_sim(small_scenario(), 1, autopilot="ardupilot")
    p = Peer(sim, v1=True)
    try:
        p.mav.command_long_send(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
        got = p.datagrams(3.0, until=lambda ms: any(m.get_type() == "COMMAND_ACK" for m in ms))
        assert any(m.get_type() == "COMMAND_ACK" for _, ms in got for m in ms)
        assert all(magics == {0xFD} for magics, _ in got)
        assert sim.vehicles[0].rx_mavlink1 >= 1
    finally:
        p.close()
        sim.close()


def test_signed_vehicle_refuses_mavlink1():
    sim = start_sim(small_scenario(), 1, signing_key=KEY)
    p = Peer(sim, v1=True)
    try:
        p.datagrams(1.0)
        v = sim.vehicles[0]
        assert v.intake.counts["mavlink1"] >= 1 and not v.peers and v.rx_mavlink1 == 0
    finally:
        p.close()
        sim.close()


def test_each_peer_gets_its_own_version_and_long_texts_in_chunks():
    """A long STATUSTEXT said in answer to each peer (from the simulator's own thread: a
    handler of this Sim's table says it, as a refusal would be said)."""
    sim = start_sim(small_scenario(), 1)
    text = "init failed (no mission uploaded yet): " + "x" * 70       # 109 characters
    sim.handlers["px4"]["PARAM_REQUEST_READ"] = lambda s, v, m: v.statustext(4, text)
    p1, p2 = Peer(sim, v1=True), Peer(sim, v1=False)
    try:
        def texts(ms):
            return [m for m in ms if m.get_type() == "STATUSTEXT"]

        def said(p, last):
            p.mav.param_request_read_send(1, 1, b"RTL_ALT", -1)
            return p.datagrams(3.0, until=lambda ms: any(last(m) for m in texts(ms)))
        g2 = said(p2, lambda m: m.chunk_seq == 2)
        g1 = said(p1, lambda m: True)
        assert all(magics == {0xFD} for magics, _ in g2) and all(magics == {0xFE} for magics, _ in g1)
        chunks = [m for _, ms in g2 for m in texts(ms)]
        assert [c.chunk_seq for c in chunks] == [0, 1, 2] and len({c.id for c in chunks}) == 1
        assert chunks[0].id != 0 and "".join(c.text for c in chunks) == text
        assert [m.text for _, ms in g1 for m in texts(ms)] == [text[:50]]   # v1: cut, not chunked
    finally:
        p1.close()
        p2.close()
        sim.close()


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=400).map(lambda b: bytes(c % 95 + 32 for c in b)))
def test_statustext_chunks_rebuild_the_text(raw):
    chunks = statustext_chunks(raw)
    assert b"".join(chunks) == raw
    assert all(len(c) <= 50 for c in chunks)
    if len(raw) > 50:                   # the last chunk carries the NUL that ends the text
        assert len(chunks[-1]) < 50 and all(len(c) == 50 for c in chunks[:-1])
    else:
        assert chunks == [raw]


def test_mavlink1_copy_keeps_the_base_fields_only():
    d = load_dialect()
    ack = d.MAVLink_command_ack_message(400, 0, 7, 9, 255, 190)
    c = mavlink1_copy(ack)
    assert type(c).__module__ == v1dialect.__name__
    assert (c.command, c.result) == (400, 0) and not hasattr(c, "target_system")
    assert mavlink1_copy(d.MAVLink_lockstep_ready_message(1, 2)) is None
    t = mavlink1_copy(d.MAVLink_statustext_message(4, b"hi", 7, 1))   # a field named id
    assert (t.severity, t.text) == (4, "hi")
    pv = mavlink1_copy(d.MAVLink_param_value_message(b"RTL_ALT", 1500.0, 6, 30, 8))
    assert (pv.param_id, pv.param_value, pv.param_index) == ("RTL_ALT", 1500.0, 8)
