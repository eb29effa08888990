"""`swarmfire sim` prints, per vehicle, its sysid, pymavlink string and MAVSDK URL."""
from __future__ import annotations

from mission.cli import main
from mission.link.ports import free_udp_block


def test_sim_subcommand_prints_endpoints(capsys):
    base = free_udp_block(3)
    assert main(["sim", "--vehicles", "3", "--duration", "0.3", "--base-port", str(base)]) == 0
    out = capsys.readouterr().out
    for i in range(3):
        assert f"sysid   {i + 1}" in out
        assert f"pymavlink udpout:127.0.0.1:{base + i}" in out
        assert f"mavsdk udpout://127.0.0.1:{base + i}" in out


def test_sim_subcommand_rejects_bad_fleet_sizes(capsys):
    assert main(["sim", "--vehicles", "251", "--duration", "0.1"]) == 2


def test_sim_autopilot_option_and_per_vehicle_field(capsys, tmp_path):
    base = free_udp_block(3)
    sp = tmp_path / "p.json"
    sp.write_text('[[0, 0], {"x_east_m": 5, "y_north_m": 0, "autopilot": "px4"}, [10, 0]]')
    assert main(["sim", "--vehicles", "3", "--duration", "0.3", "--base-port", str(base),
                 "--autopilot", "ardupilot", "--start-positions", str(sp)]) == 0
    out = capsys.readouterr().out
    assert "ArduCopter and PX4 flavour" in out
    rows = [line for line in out.splitlines() if line.strip().startswith("vehicle")]
    assert ["ardupilot" in rows[0], "px4" in rows[1], "ardupilot" in rows[2]] == [True] * 3


def test_sim_autopilot_errors_name_the_option(capsys, tmp_path):
    assert main(["sim", "--vehicles", "2", "--autopilot", "inav", "--duration", "0.1"]) == 2
    assert "--autopilot must be one of px4, ardupilot, got 'inav'" in capsys.readouterr().err
    assert main(["sim", "--vehicles", "3", "--autopilot", "px4,ardupilot", "--duration", "0.1"]) == 2
    assert "--autopilot: 2 names for 3 vehicles" in capsys.readouterr().err
    sp = tmp_path / "p.json"
    for text, why in (('[[0, 0], {"x_east_m": 1}]', "entry 1: expected x_east_m"),
                      ('[[0, 0], [1, "a"]]', "entry 1: coordinates must be numbers"),
                      ('[[0, 0]]', "1 entries for 2 vehicles"),
                      ('{"x": 1}', "expected a JSON list"),
                      ('[[0, 0], {"x_east_m": 1, "y_north_m": 0, "autopilot": "apm"}]',
                       "got 'apm'"),
                      ('[[0, 0', "cannot read")):
        sp.write_text(text)
        assert main(["sim", "--vehicles", "2", "--start-positions", str(sp), "--duration", "0.1"]) == 2
        assert why in capsys.readouterr().err, text


def test_free_udp_block_stays_out_of_the_ephemeral_range():
    # a block inside the kernel's range for port-0 binds can be taken by any client socket
    # between the probe and the child's own bind (a ground station once failed to start so in CI)
    from mission.link.ports import ephemeral_range, free_udp_block
    e_lo, e_hi = ephemeral_range()
    for _ in range(50):
        base = free_udp_block(15)
        assert base + 15 <= e_lo or base > e_hi, (base, e_lo, e_hi)


def test_blocks_drawn_back_to_back_are_leased_and_never_overlap(tmp_path, monkeypatch):
    """A block handed out is leased until its user binds it: the next draw (another worker's,
    before that bind) never overlaps it; expired and unreadable rows of the table are dropped."""
    import itertools
    import time
    from vehicle_sim.testing import ports
    table = tmp_path / "leases"
    monkeypatch.setattr(ports, "lease_table", lambda: table)
    table.write_text(f"20000 40000 {time.time() - 1:.3f}\nnot a row\n")   # expired: the whole range
    bases = [ports.free_udp_block(50) for _ in range(40)]   # none bound: each only leased
    assert not any(a < b + 50 and b < a + 50 for a, b in itertools.combinations(bases, 2))
    rows = [line.split() for line in table.read_text().splitlines()]
    assert [int(b) for b, _, _ in rows] == bases and {n for _, n, _ in rows} == {"50"}
    now = time.time()                                       # (the table keeps ms: 1 ms of slack)
    assert all(now < float(u) <= now + ports.LEASE_S + 1e-3 for _, _, u in rows)


def test_on_free_block_draws_again_while_a_port_is_taken():
    import socket
    from vehicle_sim.testing.ports import on_free_block
    seen = []

    def open_at(base):
        seen.append(base)
        if len(seen) < 3:
            raise OSError(98, "Address already in use")
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", base))
        return s
    with on_free_block(1, open_at) as s:
        assert s.getsockname()[1] == seen[-1] and len(seen) == 3
