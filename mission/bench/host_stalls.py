"""A probe for stalls of the machine itself: what a real-time figure cannot be better than.

This machine is a virtual machine (Firecracker) whose vCPUs the host deschedules now and then;
the guest does not see that as steal time, so a thread is billed CPU time for a stretch in which
it did not run.  The probe, in its own process, runs a fixed ~1 ms chunk of pure-Python work
every ``period_s`` (about 5 % of a core) and records every chunk whose *CPU time* exceeds
``threshold_s``: a chunk cannot need 10-50x its own work, so those are stalls of the vCPU, not
contention from other processes of the guest (waiting for a CPU is not billed as CPU time).
``bench sitl-realtime`` runs it beside the three SITL processes and sets the simulator's late
steps against it.
"""
from __future__ import annotations

import time
from types import SimpleNamespace

__all__ = ["probe", "calibrate", "stall_summary", "main"]


def _work(n: int) -> int:
    s = 0
    for i in range(n):
        s += i * i
    return s


def calibrate(target_s: float = 0.001) -> int:
    """Loop count of a chunk taking about ``target_s`` of CPU here (best of five)."""
    n = 20000
    best = min(_timed(n) for _ in range(5))
    return max(1000, int(n * target_s / max(best, 1e-6)))


def _timed(n: int) -> float:
    c0 = time.thread_time()
    _work(n)
    return time.thread_time() - c0


def probe(stop, conn, period_s: float = 0.02, threshold_s: float = 0.01) -> None:
    """Run until ``stop`` (an Event) is set; send {"chunks", "nominal_s", "events"} on ``conn``,
    ``events`` a list of (monotonic start, wall s, CPU s) of the stalled chunks."""
    n = calibrate()
    nominal = min(_timed(n) for _ in range(5))
    events, chunks = [], 0
    nxt = time.monotonic()
    while not stop.is_set():
        t0, c0 = time.monotonic(), time.thread_time()
        _work(n)
        c = time.thread_time() - c0
        chunks += 1
        if c > threshold_s:
            events.append((t0, time.monotonic() - t0, c))
        nxt += period_s
        d = nxt - time.monotonic()
        if d > 0:
            time.sleep(d)
        else:
            nxt = time.monotonic()
    conn.send({"chunks": chunks, "nominal_s": nominal, "events": events})


def stall_summary(res: dict, t_from: float, t_to: float, late_starts=()) -> dict:
    """Stalls within [t_from, t_to] by size, per minute, and how many of ``late_starts`` (the
    monotonic start times of late steps) have a stall in the 300 ms before them."""
    ev = [e for e in res.get("events", []) if t_from <= e[0] <= t_to]
    minutes = max(1e-9, (t_to - t_from) / 60.0)
    out = {"chunks": res.get("chunks", 0), "nominal_ms": 1000.0 * res.get("nominal_s", 0.0),
           "minutes": round(minutes, 2)}
    for ms in (10, 20, 50, 100):
        k = sum(1 for e in ev if e[2] * 1000.0 > ms)
        out[f"over_{ms}ms"] = k
        out[f"over_{ms}ms_per_min"] = round(k / minutes, 2)
    out["max_ms"] = round(max((1000.0 * e[2] for e in ev), default=0.0), 1)
    out["late_steps_after_a_stall"] = sum(
        1 for t in late_starts if any(t - 0.3 <= e[0] <= t for e in ev))
    return out


def main(argv=None) -> int:
    """``python -m mission.bench.host_stalls [--seconds S]``: how often this machine stalls, alone."""
    import argparse
    import threading
    ap = argparse.ArgumentParser(prog="python -m mission.bench.host_stalls", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0)
    a = ap.parse_args(argv)
    if not a.seconds > 0:
        ap.error(f"--seconds must be positive, got {a.seconds}")
    stop, got = threading.Event(), []
    t0 = time.monotonic()
    threading.Timer(a.seconds, stop.set).start()
    probe(stop, SimpleNamespace(send=got.append))          # as a pipe's end would take it
    s = stall_summary(got[0], t0, time.monotonic())
    print(f"{s['chunks']} chunks of {s['nominal_ms']:.2f} ms over {s['minutes']} min: billed "
          f"> 10/20/50/100 ms of CPU {s['over_10ms']}/{s['over_20ms']}/{s['over_50ms']}/"
          f"{s['over_100ms']} times ({s['over_50ms_per_min']} a minute over 50 ms), max "
          f"{s['max_ms']} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
