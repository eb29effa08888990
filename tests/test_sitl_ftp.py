"""MAVFTP (issue 19): ArduCopter's @PARAM/param.pck, every other request answered at once, and
MAVProxy loading the parameters through it right after connect (no 'FTP: request timed out').

param.pck is checked against MAVProxy's own decoder (MAVProxy.modules.lib.param_ftp), the code
a user's ground station runs; the protocol over real UDP with the raw ground-station helper.
"""
from __future__ import annotations

import struct

from hypothesis import given, settings, strategies as st
from MAVProxy.modules.lib import param_ftp

from mission.bench import clients
from sitl_helpers import Gcs, small_scenario, start_sim
from vehicle_sim.sitl.ftp import DATA_LEN, Err, Op, pack_payload, param_pck, unpack_payload

_VALUES = {}


def _params(autopilot="ardupilot"):
    key = autopilot
    if key not in _VALUES:
        sim = start_sim(small_scenario(), 1, autopilot=autopilot)
        _VALUES[key] = sim.vehicles[0].params
        sim.close()
    return _VALUES[key]


def _as_wire_type(params, name, value):
    """A parameter value as param.pck carries it (the AP type's precision)."""
    ptype = params.table[name][1]
    return struct.unpack("<f", struct.pack("<f", value))[0] if ptype == 9 else int(value)


@settings(max_examples=60, deadline=None)
@given(read_size=st.integers(8, DATA_LEN), defaults=st.booleans(),
       changed=st.lists(st.sampled_from(["RTL_ALT", "FENCE_ENABLE", "WPNAV_SPEED_UP",
                                         "FS_GCS_TIMEOUT"]), unique=True))
def test_param_pck_decodes_in_mavproxy_and_no_value_crosses_a_block(read_size, defaults, changed):
    prm = _params()
    saved = {n: prm.table[n][0] for n in changed}
    try:
        for n in changed:               # values that differ from their defaults
            prm.table[n][0] = prm.table[n][0] + (3 if isinstance(prm.table[n][0], int) else 1.5)
        data = param_pck(prm, read_size, with_defaults=defaults)
        decoded = param_ftp.ftp_param_decode(data)
        assert decoded is not None
        names = [n.decode() for n, _, _ in decoded.params]
        assert names == prm.names
        for (n, value, _), name in zip(decoded.params, prm.names):
            assert value == _as_wire_type(prm, name, prm.table[name][0]), name
        if defaults:
            dflt = {n.decode(): val for n, val, _ in decoded.defaults}
            for name in prm.names:
                assert dflt[name] == _as_wire_type(prm, name, prm.defaults[name]), name
        # the pad rule: no 2- or 4-byte value straddles a read_size boundary of the file
        ofs = 6
        while ofs < len(data):
            if data[ofs] == 0:
                ofs += 1
                continue
            ptype, plen = data[ofs], data[ofs + 1]
            tlen = {1: 1, 2: 2, 3: 4, 4: 4}[ptype & 0x0F]
            nlen = (plen >> 4) + 1
            vstart = ofs + 2 + nlen
            if tlen > 1:
                assert vstart // read_size == (vstart + tlen - 1) // read_size
            ofs = vstart + tlen * (2 if (ptype >> 4) & 1 else 1)
    finally:
        for n, val in saved.items():
            prm.table[n][0] = val


def test_param_pck_slice_and_header():
    prm = _params()
    data = param_pck(prm, DATA_LEN, with_defaults=False, start=3, count=5)
    magic, num, total = struct.unpack("<HHH", data[:6])
    assert (magic, num, total) == (0x671B, 5, len(prm.names))


def _ftp(gcs, seq, opcode, *, size=0, offset=0, data=b"", session=0):
    payload = pack_payload(seq, session, opcode, 0, offset, data)
    payload[4] = size if size else len(data)
    gcs.mav.file_transfer_protocol_send(0, gcs.target, 1, payload)


def _reply(gcs, seq, **kw):
    m = gcs.wait("FILE_TRANSFER_PROTOCOL", lambda m: unpack_payload(m.payload).seq == seq,
                 what=f"FTP reply {seq}", **({"wall_s": 5.0} | kw))
    assert (m.target_system, m.target_component) == (255, 190)
    return unpack_payload(m.payload)


def test_ardupilot_serves_param_pck_by_burst_read():
    sim = start_sim(small_scenario(), 1, autopilot="ardupilot")
    gcs = Gcs(sim)
    try:
        gcs.wait_heartbeat()
        path = b"@PARAM/param.pck?withdefaults=1"
        _ftp(gcs, 10, Op.OPEN_RO, data=path)
        r = _reply(gcs, 11)
        assert (r.opcode, r.req_opcode, r.size) == (Op.ACK, Op.OPEN_RO, 4)
        size = struct.unpack("<I", r.data[:4])[0]
        _ftp(gcs, 11, Op.BURST_READ, size=DATA_LEN)
        got, seq = bytearray(), 12
        for _ in range(100):                        # one reply per block, seq counting up
            r = _reply(gcs, seq)
            assert r.req_opcode == Op.BURST_READ
            if r.opcode == Op.NAK:
                assert r.data[0] == Err.EOF
                break
            assert r.opcode == Op.ACK and r.offset == len(got)
            got += r.data[:r.size]
            seq += 1
            if r.burst_complete:
                break
        assert len(got) == size
        assert bytes(got) == param_pck(sim.vehicles[0].params, DATA_LEN, with_defaults=True)
        _ftp(gcs, 40, Op.READ, size=DATA_LEN, offset=size)      # past the end: EOF at once
        r = _reply(gcs, 41)
        assert (r.opcode, r.data[0]) == (Op.NAK, Err.EOF)
        _ftp(gcs, 42, Op.OPEN_RO, data=b"@PARAM/param.pck")     # one file per session
        assert _reply(gcs, 43).data[0] == Err.FAIL
        _ftp(gcs, 44, Op.TERMINATE)
        assert _reply(gcs, 45).opcode == Op.ACK
        _ftp(gcs, 46, Op.OPEN_RO, data=b"/APM/LOGS/00000001.BIN")
        r = _reply(gcs, 47)
        assert (r.opcode, r.data[0]) == (Op.NAK, Err.FILE_NOT_FOUND)
        _ftp(gcs, 48, 99)
        assert _reply(gcs, 49).data[0] == Err.FAIL                 # GCS_FTP's default case
    finally:
        gcs.close()
        sim.close()


def test_px4_naks_every_request_at_once():
    sim = start_sim(small_scenario(), 1)
    gcs = Gcs(sim)
    try:
        gcs.wait_heartbeat()
        for seq, (op, data, err) in enumerate([
                (Op.OPEN_RO, b"@PARAM/param.pck", Err.FILE_NOT_FOUND),
                (Op.LIST, b"/fs/microsd", Err.FILE_NOT_FOUND),
                (Op.OPEN_RO, b"/etc/extras/component_general.json.xz", Err.FILE_NOT_FOUND),
                (Op.BURST_READ, b"", Err.INVALID_SESSION),
                (99, b"", Err.UNKNOWN_COMMAND)]):
            _ftp(gcs, 2 * seq, op, data=data, size=DATA_LEN if op == Op.BURST_READ else 0)
            r = _reply(gcs, 2 * seq + 1)
            assert (r.opcode, r.req_opcode, r.data[0]) == (Op.NAK, op, err)
    finally:
        gcs.close()
        sim.close()


def test_mavproxy_loads_parameters_by_ftp_then_sets_rtl_alt(tmp_path):
    """The issue's symptom: MAVProxy waited ~10 s for 'FTP: request timed out', and `param set
    RTL_ALT 2000` right after connect failed.  Now it loads them through @PARAM/param.pck, sets
    the parameter, and no 'fence breach' is said (SYS_STATUS's geofence bits)."""
    sim = start_sim(small_scenario(), 1, speedup=5.0, autopilot="ardupilot")
    try:
        r = clients.mavproxy_params_flow(sim, str(tmp_path))
        assert sim.vehicles[0].params["RTL_ALT"] == 2000
    finally:
        sim.close()
    out = "\n".join(r["output"])
    assert "parameters (ftp)" in out, out
    assert "timed out" not in out and "Unable to find parameter" not in out, out
    assert "fence breach" not in out, out
    assert r["first_ftp_request"] is not None and r["ftp_transfer"] >= 0.0
