"""GCS benchmark: how fast 250 simulated vehicles connect, and how many messages/s it sustains.

    python -m gcs.bench [--vehicles 250] [--seconds 5] [--rates 10000,20000,40000,0]

1. **connect**: an in-process ``Sim`` of N vehicles streaming to the GCS (``gcs_out``); wall
   time from the simulator's sockets opening until every vehicle's row is complete (HEARTBEAT,
   LOCAL_POSITION_NED, GLOBAL_POSITION_INT, SYS_STATUS/BATTERY_STATUS).
2. **throughput**: a sender *process* (so it does not share the GIL) with N sockets, one per
   sysid, replays pre-encoded frames (HEARTBEAT, LOCAL_POSITION_NED, GLOBAL_POSITION_INT,
   BATTERY_STATUS x2, FIRE_REPORT, one frame per datagram, round-robin over the vehicles) at a
   target rate (0: as fast as it can); the GCS counts what it handled and what the sequence
   numbers say was lost (kernel buffer overflow when the GCS falls behind).
Prints one JSON object.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import socket
import time

os.environ.setdefault("MAVLINK20", "1")

__all__ = ["bench_connect", "bench_throughput", "main"]


def _frames(dialect, sysid: int) -> list[bytes]:
    """256 frames of one vehicle (a whole sequence-number cycle, so replay loops seamlessly)."""
    from gcs.fakes import FakeVehicle
    fv = FakeVehicle(dialect, sysid)
    k = 0
    while len(fv.out.frames) < 256:
        t = k * 100
        fv.heartbeat()
        fv.local_position(t, 10.0 * sysid, 5.0, vn=1.0)
        fv.global_position(t, 12.0, 77.0, 950.0, 50.0)
        fv.battery(90, 100)
        fv.fire_report(t, sysid % 5, 1000.0, 2000.0, 100.0, 80.0)
        k += 1
    return fv.out.frames[:256]


def _sender(dest, n: int, rate: float, seconds: float, ready, go, result) -> None:
    from vehicle_sim.protocol import load_dialect
    d = load_dialect()
    socks, frames = [], []
    for s in range(1, n + 1):
        sk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sk.bind(("127.0.0.1", 0))
        socks.append(sk)
        frames.append(_frames(d, s))
    ready.set()
    go.wait(30)
    sent = 0
    t0 = time.perf_counter()
    i = 0
    batch = 64
    while True:
        now = time.perf_counter()
        el = now - t0
        if el >= seconds:
            break
        if rate > 0 and sent > el * rate:
            time.sleep(min(0.001, sent / rate - el))
            continue
        for _ in range(batch):
            v = i % n
            j = (i // n) % 256
            try:
                socks[v].sendto(frames[v][j], dest)
                sent += 1
            except OSError:
                pass
            i += 1
    result.put({"sent": sent, "seconds": time.perf_counter() - t0})
    for sk in socks:
        sk.close()


def bench_throughput(n: int = 250, rate: float = 0.0, seconds: float = 5.0) -> dict:
    from gcs.station import GroundStation
    gs = GroundStation(("127.0.0.1", 0))
    ctx = mp.get_context("spawn")
    ready, go, result = ctx.Event(), ctx.Event(), ctx.Queue()
    p = ctx.Process(target=_sender, args=(gs.address, n, rate, seconds, ready, go, result))
    p.start()
    try:
        if not ready.wait(60):
            raise RuntimeError("sender did not start")
        go.set()
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds + 0.5:
            gs.poll(0.01)
        el = time.perf_counter() - t0
        res = result.get(timeout=30)
        lost = sum(v.lost for v in gs.fleet)
        return {"vehicles": n, "target_rate": rate, "sent": res["sent"],
                "sent_per_s": round(res["sent"] / res["seconds"]),
                "handled": gs.messages, "handled_per_s": round(gs.messages / min(el, res["seconds"])),
                "lost_by_seq": lost, "loss_pct": round(100.0 * (res["sent"] - gs.messages) / max(1, res["sent"]), 2),
                "fleet": len(gs.fleet)}
    finally:
        p.join(30)
        gs.close()


def bench_connect(n: int = 250, airborne: bool = True) -> dict:
    from gcs.station import GroundStation
    from vehicle_sim.scenario import load_scenario
    from vehicle_sim.sitl import Sim
    from vehicle_sim.testing.ports import on_free_block
    gs = GroundStation(("127.0.0.1", 0))
    scn = load_scenario()
    t0 = time.perf_counter()
    sim = on_free_block(n, lambda base: Sim(scn, n, base_port=base, gcs_out=gs.address,
                                            airborne=airborne))
    t_open = time.perf_counter()
    sim.start()
    first = None
    all_hb = None
    all_shown = None
    try:
        while time.perf_counter() - t_open < 30:
            gs.poll(0.01)
            if first is None and len(gs.fleet):
                first = time.perf_counter() - t_open
            if all_hb is None and len(gs.fleet) == n:
                all_hb = time.perf_counter() - t_open
            if len(gs.fleet) == n and all(v.north_m is not None and v.lat_deg is not None
                                           and v.battery_pct is not None and v.water_pct is not None
                                           for v in gs.fleet):
                all_shown = time.perf_counter() - t_open
                break
        # then a few seconds of steady state: the message rate of N vehicles at default rates
        m0, t1 = gs.messages, time.perf_counter()
        while time.perf_counter() - t1 < 3.0:
            gs.poll(0.01)
        rate = (gs.messages - m0) / (time.perf_counter() - t1)
        return {"vehicles": n, "sim_open_s": round(t_open - t0, 3),
                "first_vehicle_s": None if first is None else round(first, 3),
                "all_heartbeats_s": None if all_hb is None else round(all_hb, 3),
                "all_shown_s": None if all_shown is None else round(all_shown, 3),
                "steady_msgs_per_s": round(rate), "lost_by_seq": sum(v.lost for v in gs.fleet),
                "bad": gs.link.bad}
    finally:
        sim.close()
        gs.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gcs.bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicles", type=int, default=250)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--rates", default="10000,20000,40000,0",
                    help="target send rates, msgs/s (0: unthrottled)")
    ap.add_argument("--skip-connect", action="store_true")
    a = ap.parse_args(argv)
    out = {}
    if not a.skip_connect:
        out["connect"] = bench_connect(a.vehicles)
    out["throughput"] = [bench_throughput(a.vehicles, float(r), a.seconds)
                         for r in a.rates.split(",") if r.strip()]
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
