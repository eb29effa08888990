"""SITL in real time and memory (targets 5 and 6): ``swarmfire bench sitl-realtime [--quick]``.

Three processes, as deployed on one machine (docs/performance.md, "Target 5"): one
``vehicle_sim`` ``Sim`` of N airborne vehicles in real time, each physics step's wall start and
CPU recorded; a load driver built from the mission layer's own link code (``Fleet``,
``MavlinkMission._setpoint``) that enters OFFBOARD and sends **5 Hz setpoints to every vehicle**
on 40 m circles; and the GCS (this process), sampling once a second its socket's queue and drops
(``/proc/net/udp``), every LOCAL_POSITION_NED's lag and every process's RSS and CPU.  Phases:
**baseline** (no mission layer), then **load**.  Memory: a Sim's RSS at 1, 50 and 250 vehicles,
and the Monte-Carlo's PSS per concurrent mission; the GCS ceiling from ``gcs.bench``.

    python -m mission.bench.sitl [--quick] [--load-s S] [--json FILE]
"""
from __future__ import annotations

import contextlib
import json
import multiprocessing as mp
import os
import queue
import socket
import statistics
import threading
import time

import numpy as np

from mission.bench import host_stalls
from mission.bench.figure import Figure

os.environ.setdefault("MAVLINK20", "1")

__all__ = ["bench_sitl_realtime", "realtime_run", "sim_memory", "mc_memory", "gcs_ceiling"]

SETPOINT_HZ = 5.0


# -- /proc helpers (Linux) ---------------------------------------------------------------------
def _proc_kib_field(path: str, field: str) -> float | None:
    """The ``field: N kB`` line of a /proc file, in MiB (None when absent or unreadable)."""
    try:
        with open(path) as fh:
            return next(int(line.split()[1]) / 1024.0 for line in fh if line.startswith(field))
    except (OSError, StopIteration):
        return None


def proc_rss_mib(pid: int) -> float | None:
    return _proc_kib_field(f"/proc/{pid}/status", "VmRSS:")


def proc_pss_mib(pid: int) -> float | None:
    return _proc_kib_field(f"/proc/{pid}/smaps_rollup", "Pss:")


def _stat(pid) -> list[str]:
    """The fields of /proc/PID/stat after the command name ([] when the process is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return []


def proc_cpu_s(pid: int) -> float | None:
    f = _stat(pid)
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK") if f else None


def udp_queue(port: int) -> tuple[int, int]:
    """(bytes in the receive queue, datagrams dropped) of a local UDP port, from /proc/net/udp."""
    with open("/proc/net/udp") as fh:
        for f in (line.split() for line in list(fh)[1:]):
            if int(f[1].rsplit(":", 1)[1], 16) == port:
                return int(f[4].split(":")[1], 16), int(f[12])
    return 0, 0


def load_avg() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _free_block(n: int) -> int:
    """n free consecutive UDP ports below the ephemeral range (32768-), as `swarmfire sitl` finds them."""
    from mission.link.ports import free_udp_block
    return free_udp_block(n, tries=200, lo=20000, hi=32000)


def _slope_per_min(ts, ys) -> float:
    if len(ts) < 3:
        return float("nan")
    return float(np.polyfit(np.asarray(ts) / 60.0, np.asarray(ys), 1)[0])


def _pct(xs, q):
    """The q-th percentile of xs (q = 100: its maximum), NaN when there is none."""
    return float(np.percentile(xs, q)) if len(xs) else float("nan")


def _warm_up(scn) -> None:
    """Compile the world's kernels (numba) on a throwaway world, so the first real-time step
    is not a compile."""
    from vehicle_sim.scenario.models import PhysicsParams
    from vehicle_sim.seam import Commands
    from vehicle_sim.world.core import World
    w = World(scn, PhysicsParams.from_scenario(scn), 1)
    w.reset(np.array([[10.0, 10.0]]), np.random.default_rng(0))
    w.step(Commands(p_ref=np.array([[20.0, 20.0]]), v_ff=np.zeros((1, 2)), spray=np.zeros(1, bool)))


# -- vehicle_sim process -------------------------------------------------------------------------
def _sim_child(n: int, base_port: int, gcs, conn, profile: str | None = None) -> None:
    from vehicle_sim.scenario import load_scenario
    from vehicle_sim.sitl import Sim
    nice = int(os.environ.get("SWARMFIRE_BENCH_SIM_NICE") or 0)
    if nice:                                # attribution runs: the sim ahead of other jobs
        with contextlib.suppress(OSError):
            os.nice(nice)
    rss_imports = proc_rss_mib(os.getpid())
    scn = load_scenario()
    _warm_up(scn)
    sim = Sim(scn, n, base_port=base_port, gcs_out=gcs, airborne=True)
    starts, durs, cpus = [], [], []         # each step's wall start, wall and CPU duration
    step, profiling, prof = sim._physics_step, threading.Event(), []

    def timed_step():
        if profiling.is_set() and not prof:     # the profiler runs in the sim's own thread
            from pyinstrument import Profiler
            prof.append(Profiler(interval=0.001))
            prof[0].start()
        t0, c0 = time.monotonic(), time.thread_time()
        step()
        starts.append(t0)
        durs.append(time.monotonic() - t0)
        cpus.append(time.thread_time() - c0)
    sim._physics_step = timed_step
    setpoints = [0]
    h = sim._handlers["SET_POSITION_TARGET_LOCAL_NED"]

    def counted(s, v, m):
        setpoints[0] += 1
        h(s, v, m)
    sim._handlers["SET_POSITION_TARGET_LOCAL_NED"] = counted
    conn.send({"pid": os.getpid(), "rss_imports_mib": rss_imports, "epoch": sim.unix_epoch_s})

    def control():
        while (cmd := conn.recv()) != "stop":
            if cmd == "profile-start" and profile:
                profiling.set()
        sim._stop.set()
    conn.recv()                             # "go"
    threading.Thread(target=control, name="control", daemon=True).start()
    sim.run()                               # in this (main) thread, until "stop"
    if prof:
        prof[0].stop()
        with open(profile, "w") as fh:
            fh.write(prof[0].output_text(unicode=False, color=False))
    vs = sim.vehicles
    conn.send({"steps": sim.steps, "overruns": sim.overruns, "late_steps": sim.late_steps,
               "max_step_lag_s": sim.max_step_lag_s, "starts": starts, "durs": durs, "cpus": cpus,
               "step_wall_s": sim.physics.physics_dt_s / sim.speedup, "sim_t": sim.t,
               "setpoints": setpoints[0], "tx": sum(v.tx_packets for v in vs),
               "tx_dropped": sum(v.tx_dropped for v in vs), "rx": sum(v.rx_packets for v in vs),
               "offboard": sum(1 for v in vs if v.mode == 393216),
               "failsafes": sum(1 for v in vs if v.failsafe),
               "rss_mib": proc_rss_mib(os.getpid())})
    sim.close()


# -- mission-layer load driver process -----------------------------------------------------------
def _driver_child(n: int, base_port: int, seconds: float, q, go) -> None:
    from mission.link.mavlink.fleet import Fleet
    from vehicle_sim.protocol import load_dialect
    fleet = Fleet(n, load_dialect(), base_port)
    q.put(("ready", os.getpid()))
    go.wait(120)
    drv = _Driver(fleet, n)
    t0 = time.monotonic()
    while any(link.ned is None for link in fleet) and time.monotonic() - t0 < 30:
        drv.pump(0.02)
    t_conn = time.monotonic() - t0
    drv.circles()
    drv.enter_offboard()
    offboard0, t_off = drv.offboard(), time.monotonic() - t0 - t_conn
    drv.stats["burst_s"], drv.stats["burst_late_s"] = [], []
    q.put(("done", {**drv.load(seconds, q, offboard0), "offboard_at_start": offboard0,
                    "connect_s": t_conn, "offboard_s": t_off}))
    fleet.close()


class _Driver:
    """The mission layer's load, as it flies: heartbeats at 1 Hz, SET_POSITION_TARGET_LOCAL_NED
    bursts at SETPOINT_HZ (its own ``_setpoint``), OFFBOARD entered as it enters it."""

    def __init__(self, fleet, n: int):
        from types import SimpleNamespace
        from mission.link.mavlink.mission import MODE_OFFBOARD, MavlinkMission
        from vehicle_sim.scenario import load_scenario
        from vehicle_sim.scenario.models import PhysicsParams
        phys = PhysicsParams.from_scenario(load_scenario())
        self.shim = SimpleNamespace(alt_m=float(phys.altitude_m))   # all _setpoint reads
        self.setpoint, self.MODE_OFFBOARD = MavlinkMission._setpoint, MODE_OFFBOARD
        self.fleet, self.n, self.beat = fleet, n, -1e9
        self.stats = {"bursts": 0, "sent": 0, "burst_s": [], "burst_late_s": []}
        self.iv = 1.0 / SETPOINT_HZ

    def offboard(self) -> int:
        return sum(1 for link in self.fleet if link.custom_mode == self.MODE_OFFBOARD)

    def pump(self, timeout: float) -> None:
        self.fleet.poll(timeout)
        if time.monotonic() - self.beat >= 1.0:
            self.beat = time.monotonic()
            for link in self.fleet:
                self.fleet.heartbeat(link)

    def circles(self) -> None:
        """A 40 m circle round a point 50 m north-east of where each vehicle is (inside the
        area), flown at 0.1 rad/s."""
        self.centre = np.array([[l.ned[1] + 50.0, l.ned[0] + 50.0] if l.ned else [100.0, 100.0]
                                for l in self.fleet])
        self.phase = np.linspace(0, 2 * np.pi, self.n, endpoint=False)

    def burst(self, t_rel: float) -> None:
        omega, radius = 0.1, 40.0
        a = omega * t_rel + self.phase
        p = self.centre + radius * np.stack([-np.cos(a), -np.sin(a)], axis=1)
        v = radius * omega * np.stack([np.sin(a), -np.cos(a)], axis=1)
        b0 = time.monotonic()
        for link in self.fleet:
            self.setpoint(self.shim, link, p[link.instance], v[link.instance])
        self.stats["burst_s"].append(time.monotonic() - b0)
        self.stats["bursts"] += 1
        self.stats["sent"] += self.n

    def enter_offboard(self) -> None:
        """OFFBOARD as the mission layer enters it: stream first, then DO_SET_MODE until each
        says so (at most 30 s)."""
        from mission.link.mavlink.mission import MAV_CMD_DO_SET_MODE
        from vehicle_sim.protocol import Px4Mode
        t_start = next_sp = time.monotonic()
        asked = 0.0
        while time.monotonic() - t_start < 30 and self.offboard() < self.n:
            now = time.monotonic()
            if now >= next_sp:
                self.burst(0.0)
                next_sp += self.iv
            if now >= t_start + 0.4 and now - asked > 0.5:
                asked = now
                for link in self.fleet:
                    if link.custom_mode != self.MODE_OFFBOARD:
                        self.fleet.command(link, MAV_CMD_DO_SET_MODE, 1 | 128,
                                           Px4Mode.MAIN_OFFBOARD, 0)
            self.pump(max(0.0, min(0.02, next_sp - time.monotonic())))

    def load(self, seconds: float, q, offboard0: int) -> dict:
        """``seconds`` of setpoint bursts on the circles; what it cost and what came back."""
        fleet, stats = self.fleet, self.stats
        cpu0, rx0 = proc_cpu_s(os.getpid()), sum(link.rx for link in fleet)
        failsafes = [0]                         # a count: no list growing under the RSS probe

        def on_text(link, text):
            failsafes[0] += text.startswith("Failsafe")
        fleet.on_text = on_text
        t_load = next_sp = time.monotonic()
        q.put(("streaming", t_load, offboard0))
        sent0, bursts0 = stats["sent"], stats["bursts"]
        while (now := time.monotonic()) - t_load < seconds:
            if now >= next_sp:
                stats["burst_late_s"].append(now - next_sp)
                self.burst(now - t_load)
                next_sp += self.iv
                if next_sp < now:               # fell a whole period behind: do not burst twice
                    next_sp = now + self.iv
            self.pump(max(0.0, min(0.05, next_sp - time.monotonic())))
        el = time.monotonic() - t_load
        return {
            "seconds": el, "setpoints_sent": stats["sent"] - sent0,
            "bursts": stats["bursts"] - bursts0, "setpoints_per_s": (stats["sent"] - sent0) / el,
            "burst_ms_p50": 1e3 * _pct(stats["burst_s"], 50),
            "burst_ms_max": 1e3 * max(stats["burst_s"], default=0),
            "burst_late_ms_p99": 1e3 * _pct(stats["burst_late_s"], 99),
            "burst_late_ms_max": 1e3 * max(stats["burst_late_s"], default=0),
            "rx_per_s": (sum(link.rx for link in fleet) - rx0) / el,
            "cpu_frac": (proc_cpu_s(os.getpid()) - cpu0) / el,
            "setpoints_sent_total": stats["sent"], "failsafes_in_load": failsafes[0],
            "offboard_at_end": self.offboard(), "rx_bad": sum(link.rx_bad for link in fleet)}


# -- the run ---------------------------------------------------------------------------------
class _Sampler:
    """A GroundStation whose ``handle`` also records each LOCAL_POSITION_NED's lag, and one
    sample a second of the real-time run: the GCS's message rate, its socket's queue and drops,
    the lag of the positions it got, every process's RSS and CPU, the load average."""

    def __init__(self):
        from gcs.station import GroundStation
        from vehicle_sim.scenario import load_scenario
        self.gs = GroundStation(("127.0.0.1", 0), scenario=load_scenario())
        self.lags: list[float] = []
        inner = self.gs.handle

        def handle(msg, src=None, *, now=None, frame=None, t_unix=None):
            inner(msg, src, now=now, frame=frame, t_unix=t_unix)
            if t_unix is not None and msg.get_msgId() == 32:
                self.lags.append(t_unix - msg.time_boot_ms / 1000.0)
        self.gs.handle = handle

    def start(self, pids: dict) -> None:
        self.pids, self.lags = pids, []
        self.m_last, self.t_last = self.gs.messages, time.monotonic()
        self.cpu_last = {p: proc_cpu_s(p) for p in pids.values()}

    def sample(self, now: float, phase: str) -> dict:
        rxq, drops = udp_queue(self.gs.address[1])
        cpu = {p: proc_cpu_s(p) for p in self.pids.values()}
        dt, lags, last = now - self.t_last, self.lags, self.cpu_last
        x = {"t": now, "phase": phase, "msgs_per_s": (self.gs.messages - self.m_last) / dt,
             "rxq_bytes": rxq, "drops": drops,
             "lag_med": statistics.median(lags) if lags else None,
             "lag_min": min(lags) if lags else None,
             "lag_max": max(lags) if lags else None,
             "rss": {k: proc_rss_mib(p) for k, p in self.pids.items()},
             "cpu": {k: None if cpu[p] is None or last[p] is None else (cpu[p] - last[p]) / dt
                     for k, p in self.pids.items()},
             "load": load_avg()}
        self.m_last, self.cpu_last, self.t_last, self.lags = self.gs.messages, cpu, now, []
        return x


def _correct_lags(samples: list, res: dict) -> None:
    """lag = reception wall time - the message's sim time = the GCS's own delay (its backlog)
    + how far the sim clock is behind the wall clock (steps dropped as overruns) + a constant
    (clock origins).  The sim's part is known from its step times; the constant is the smallest
    lag seen: both taken off, in place."""
    starts = np.asarray(res.get("starts", []))
    step = res.get("step_wall_s", 0.1)
    for x in samples:
        k = int(np.searchsorted(starts, x["t"], side="right")) if len(starts) else 0
        x["sim_deficit_s"] = (x["t"] - starts[0]) - step * k if k else 0.0
    offset = min((x["lag_min"] - x["sim_deficit_s"] for x in samples if x["lag_min"] is not None),
                 default=0.0)
    for x in samples:
        for key in ("lag_med", "lag_max", "lag_min"):
            if x[key] is not None:
                x[key] -= x["sim_deficit_s"] + offset


def realtime_run(n: int = 250, baseline_s: float = 8.0, load_s: float = 20.0,
                 profile_sim: str | None = None, log=print) -> dict:
    """One run: baseline (GCS only) then load (mission layer with 5 Hz setpoints); per-second
    samples of the GCS backlog and every process's RSS and CPU."""
    ctx = mp.get_context("spawn")
    sampler = _Sampler()
    gs, base = sampler.gs, _free_block(n)
    (sim_conn, sim_child), (stall_conn, stall_child) = ctx.Pipe(), ctx.Pipe()
    dq, go, stall_stop = ctx.Queue(), ctx.Event(), ctx.Event()
    procs = [ctx.Process(target=_sim_child, args=(n, base, gs.address, sim_child, profile_sim)),
             ctx.Process(target=_driver_child, args=(n, base, load_s, dq, go)),
             ctx.Process(target=host_stalls.probe, args=(stall_stop, stall_child))]
    for p in procs:
        p.daemon = True
        p.start()
    try:
        if not sim_conn.poll(120):
            raise RuntimeError("vehicle_sim process did not start")
        sim_pid, driver_pid = sim_conn.recv()["pid"], dq.get(timeout=120)[1]
        sim_conn.send("go")
        t0 = time.monotonic()
        while len(gs.fleet) < n and time.monotonic() - t0 < 30:
            gs.poll(0.02)
        t_all = time.monotonic() - t0
        sampler.start({"sim": sim_pid, "driver": driver_pid, "gcs": os.getpid()})
        samples, phase, drv, t_load, t_done = [], "baseline", None, None, None
        t_phase = time.monotonic()
        next_sample, deadline = t_phase + 1.0, t_phase + baseline_s + load_s + 90
        while time.monotonic() < deadline:
            gs.poll(0.02)
            now = time.monotonic()
            if phase == "baseline" and now - t_phase >= baseline_s:
                phase = "connecting"
                go.set()
            try:
                msg = dq.get_nowait() if phase != "baseline" else None
            except queue.Empty:
                msg = None
            if msg and msg[0] == "streaming":
                phase, t_load = "load", msg[1]
                log(f"  load phase: {msg[2]}/{n} vehicles in OFFBOARD, 5 Hz setpoints "
                    f"for {load_s:g} s (load average {load_avg()})")
                if profile_sim:
                    sim_conn.send("profile-start")
            elif msg and msg[0] == "done":
                drv, t_done = msg[1], now
                break
            if now >= next_sample:
                next_sample += 1.0
                samples.append(sampler.sample(now, phase))
        sim_conn.send("stop")
        res = sim_conn.recv() if sim_conn.poll(30) else {}
        stall_stop.set()
        stalls = stall_conn.recv() if stall_conn.poll(10) else {}
        _correct_lags(samples, res)
        return {"n": n, "all_rows_s": t_all, "samples": samples, "sim": res, "driver": drv,
                "t_load": t_load, "t_done": t_done, "gcs_bad": gs.link.bad, "host_stalls": stalls,
                "gcs_lost_by_seq": sum(v.lost for v in gs.fleet),
                "gcs_drops": udp_queue(gs.address[1])[1]}
    finally:
        stall_stop.set()
        for p in procs:
            p.join(10)
            if p.is_alive():
                p.terminate()
        gs.close()


def _phase_stats(run: dict, phase: str, t_from: float | None, t_to: float | None) -> dict:
    s = [x for x in run["samples"] if x["phase"] == phase]
    if phase == "load" and len(s) > 2:
        s = s[1:]                           # the first second holds the connection's burst
    sim = run["sim"]
    starts, step = np.asarray(sim.get("starts", [])), sim.get("step_wall_s", 0.1)
    # each step's start against the real-time schedule as the server keeps it (one step per
    # period from the first; more than MAX_CATCHUP periods behind, it starts afresh)
    sched = np.zeros(len(starts))
    due = starts[0] if len(starts) else 0.0
    for k in range(1, len(starts)):
        due += step
        sched[k] = starts[k] - due
        if sched[k] > 20 * step:
            due, sched[k] = starts[k], 0.0
    lo, hi = -np.inf if t_from is None else t_from, np.inf if t_to is None else t_to
    sel = (starts >= lo) & (starts < hi)
    st, sl = starts[sel], sched[sel]
    lag = [x["lag_med"] for x in s if x["lag_med"] is not None]
    out = {"seconds": len(s), "steps": int(len(st))}
    for name, key in (("step_ms", "durs"), ("step_cpu_ms", "cpus")):
        xs = np.asarray(sim.get(key, []))[sel]
        for tag, q in (("p50", 50), ("p99", 99), ("max", 100)):
            out[f"{name}_{tag}"] = 1e3 * _pct(xs, q)
    return {
        **out, "gap_ms_max": 1e3 * _pct(np.diff(st), 100),
        "late_ms_p99": 1e3 * _pct(sl, 99), "late_ms_max": 1e3 * _pct(sl, 100),
        "late_steps": int(np.sum(sl >= step)),
        "late_starts": [float(t) for t in st[sl >= step]],
        "gcs_msgs_per_s": statistics.mean(x["msgs_per_s"] for x in s) if s else float("nan"),
        "rxq_max_bytes": max((x["rxq_bytes"] for x in s), default=0),
        "drops": (s[-1]["drops"] - s[0]["drops"]) if s else 0,
        "lag_med_ms": lag and 1e3 * statistics.median(lag),
        "lag_slope_ms_per_min": 1e3 * _slope_per_min([x["t"] for x in s if x["lag_med"] is not None], lag),
        "lag_max_ms": 1e3 * max((x["lag_max"] for x in s if x["lag_max"] is not None), default=float("nan")),
        "sim_behind_s": (s[-1].get("sim_deficit_s", 0.0) - s[0].get("sim_deficit_s", 0.0)) if s else 0.0,
        "cpu": {k: statistics.mean(x["cpu"][k] for x in s if x["cpu"][k] is not None)
                for k in ("sim", "driver", "gcs")} if s else {},
        "rss": {k: [x["rss"][k] for x in s] for k in ("sim", "driver", "gcs")},
        "t": [x["t"] for x in s], "load": s[-1]["load"] if s else "?"}


# -- memory per simulated vehicle ------------------------------------------------------------------
def _mem_child(n: int, base_port: int, gcs, seconds: float, conn) -> None:
    from vehicle_sim.scenario import load_scenario
    from vehicle_sim.sitl import Sim
    rss0 = proc_rss_mib(os.getpid())
    sim = Sim(load_scenario(), n, base_port=base_port, gcs_out=gcs, airborne=True)
    sim.run(duration_wall_s=seconds)
    conn.send({"rss_mib": proc_rss_mib(os.getpid()), "rss_imports_mib": rss0,
               "overruns": sim.overruns, "late_steps": sim.late_steps})
    sim.close()


def sim_memory(ns=(1, 50, 250), seconds: float = 3.0) -> dict:
    """RSS of a vehicle_sim process holding n airborne vehicles after ``seconds`` of streaming
    (one process per n, run side by side: RSS does not depend on the neighbours)."""
    ctx = mp.get_context("spawn")
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.setblocking(False)
    out, procs = {}, {}
    # One free block for all children, split: the children bind only after spawning (seconds
    # later), so blocks probed one by one could overlap and a child would find its ports taken.
    base = _free_block(sum(ns))
    try:
        for n in ns:
            a, b = ctx.Pipe()
            p = ctx.Process(target=_mem_child, args=(n, base, sink.getsockname(), seconds, b),
                            daemon=True)
            base += n
            p.start()
            procs[n] = (p, a)
        t0 = time.monotonic()
        while len(out) < len(ns) and time.monotonic() - t0 < 120:
            out.update((n, a.recv()) for n, (p, a) in procs.items() if n not in out and a.poll(0))
            with contextlib.suppress(BlockingIOError):   # drain the streams (a GCS's stand-in)
                for _ in range(10000):
                    sink.recv(65536)
            time.sleep(0.005)
    finally:
        for p, a in procs.values():
            p.join(10)
        sink.close()
    rss = {n: out.get(n, {}).get("rss_mib") for n in ns}
    xs = [n for n in ns if rss[n] is not None]
    slope = float(np.polyfit(xs, [rss[n] for n in xs], 1)[0]) if len(xs) >= 2 else float("nan")
    return {"rss_mib": rss, "rss_imports_mib": {n: out.get(n, {}).get("rss_imports_mib") for n in ns},
            "per_vehicle_kib": 1024.0 * slope}


# -- memory per concurrent Monte-Carlo mission -----------------------------------------------------
def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (the second field after the name in their stat)."""
    kids = [d for d in os.listdir("/proc") if d.isdigit()]
    return [int(d) for d in kids if _stat(d)[1:2] == [str(pid)]]


def mc_memory(workers_list=(1, 2), runs: int = 1, scenario_path: str | None = None) -> dict:
    """Peak summed PSS and peak per-worker RSS of ``run_experiment``'s worker processes."""
    out = {}
    _run_pool(1, 1, scenario_path)          # compile / fill the numba cache outside the measure
    for w in workers_list:
        peak = {"pss_sum": 0.0, "rss_max": 0.0, "workers_seen": 0}
        stop = threading.Event()

        def sample():
            while not stop.wait(0.2):
                kids = _children(os.getpid())
                rss = [proc_rss_mib(k) or 0.0 for k in kids]
                peak["pss_sum"] = max(peak["pss_sum"], sum(proc_pss_mib(k) or 0.0 for k in kids))
                peak["rss_max"] = max(peak["rss_max"], max(rss, default=0.0))
                peak["workers_seen"] = max(peak["workers_seen"], sum(r > 0 for r in rss))
        th = threading.Thread(target=sample, daemon=True)
        th.start()
        t0 = time.monotonic()
        _run_pool(runs * w, w, scenario_path)
        stop.set()
        th.join(2)
        out[w] = dict(peak, wall_s=time.monotonic() - t0)
    ws = sorted(out)
    per = (out[ws[-1]]["pss_sum"] - out[ws[0]]["pss_sum"]) / (ws[-1] - ws[0]) if len(ws) > 1 else float("nan")
    return {"by_workers": out, "per_concurrent_mission_pss_mib": per,
            "parent_rss_mib": proc_rss_mib(os.getpid())}


def _run_pool(missions: int, workers: int, scenario_path: str | None) -> None:
    """The experiment's worker function (``mission.lab.experiment._run_job``) on a process pool of
    ``workers``, as ``mission.lab.experiment._execute`` runs it, for the first ``missions`` jobs of
    the experiment's plan (MSCIDC, the paper's Table II splits)."""
    from concurrent.futures import ProcessPoolExecutor
    from mission.lab import experiment
    from vehicle_sim.scenario import load_scenario
    scn = load_scenario(scenario_path)
    jobs = experiment.plan_jobs(scn, max(1, missions), 11)[:missions]
    with ProcessPoolExecutor(max_workers=workers) as ex:
        list(ex.map(experiment._run_job, [(scn.path, j) for j in jobs]))


# -- GCS ceiling ------------------------------------------------------------------------------------
def gcs_ceiling(rates=(10000, 20000, 30000, 40000), seconds: float = 3.0, n: int = 250) -> dict:
    from gcs.bench import bench_throughput
    rows = [bench_throughput(n, float(r), seconds) for r in rates]
    ok = [r["handled_per_s"] for r in rows if r["loss_pct"] < 1.0]
    return {"rows": rows, "lossless_max": max(ok, default=0),
            "handled_max": max(r["handled_per_s"] for r in rows)}


# -- the registered benchmark ----------------------------------------------------------------------
def bench_sitl_realtime(scn, quick: bool, load_s: float | None = None) -> list:
    """Target 5 (250 vehicles in real time with 5 Hz setpoints each, no tick overrun, the GCS
    keeping up; its ceiling) and target 6 (memory per vehicle, per concurrent Monte-Carlo
    mission, growth over the run).  Quick: about a minute; full: a 10-minute load phase."""
    n = 250
    print(f"  sitl-realtime: {n} vehicles, real time (load average {load_avg()})", flush=True)
    run = realtime_run(n, baseline_s=5.0 if quick else 15.0,
                       load_s=load_s if load_s is not None else (12.0 if quick else 600.0))
    sim = run["sim"]
    b = _phase_stats(run, "baseline", None, run["t_load"] and run["t_load"] - 3.0)
    l = _phase_stats(run, "load", run["t_load"], run["t_done"])
    load_figs, hs = _load_figures(run, n, b, l)
    mem_figs, mem, cei, mc = _memory_figures(scn, quick, l, n)
    figs = load_figs + mem_figs
    bench_sitl_realtime.last = {"run": {k: v for k, v in run.items() if k not in ("samples", "sim")},
                                "sim": {k: v for k, v in sim.items() if k not in ("starts", "durs", "cpus")},
                                "step_starts": sim.get("starts"), "step_cpu": sim.get("cpus"),
                                "samples": run["samples"], "baseline": b, "load": l, "memory": mem,
                                "host_stalls": hs,
                                "ceiling": cei, "mc": mc, "load_avg_end": load_avg()}
    return figs


def _load_figures(run: dict, n: int, b: dict, l: dict) -> tuple[list, dict]:
    """The load phase against the baseline: setpoints handled, late steps, host stalls, step
    CPU, process CPU, the GCS stream and its lag, the sim clock, RSS growth; and the stall
    summary."""
    figs = []
    sim = run["sim"]
    d = run["driver"] or {}
    la = l["load"]
    delivered = sim.get("setpoints", 0) / max(1, d.get("setpoints_sent_total", 0))
    figs.append(Figure(f"sitl {n} veh: setpoints in", d.get("setpoints_per_s", 0) * delivered,
                       "msg/s", n * SETPOINT_HZ, f"target {n} x {SETPOINT_HZ:g} Hz",
                       f"sent {d.get('setpoints_per_s', 0):,.0f}/s, {100 * delivered:.1f}% handled; "
                       f"OFFBOARD {d.get('offboard_at_end')}/{n} at the end of the load; setpoint-loss "
                       f"failsafes in it {d.get('failsafes_in_load')}; "
                       f"load avg {la}"))
    figs.append(Figure(f"sitl {n} veh: steps >=1 period late", l["late_steps"], "steps",
                       b["late_steps"], "no mission layer",
                       f"of {l['steps']} (baseline {b['steps']}); p99 {l['late_ms_p99']:.0f} ms late "
                       f"(baseline {b['late_ms_p99']:.0f}); server: late_steps {sim.get('late_steps')}, "
                       f"overruns {sim.get('overruns')}, max lag {1e3 * sim.get('max_step_lag_s', 0):.0f} ms "
                       f"(whole run)"))
    hs = host_stalls.stall_summary(run.get("host_stalls") or {}, run["t_load"] or 0.0,
                                   run["t_done"] or 0.0, l["late_starts"])
    figs.append(Figure("host stalls >= 50 ms (probe)", hs["over_50ms_per_min"], "per min",
                       l["late_steps"] / max(1e-9, hs["minutes"]), "late steps per min",
                       f"a {hs['nominal_ms']:.1f} ms chunk every 20 ms in its own process, billed "
                       f">10/20/50/100 ms of CPU {hs['over_10ms']}/{hs['over_20ms']}/"
                       f"{hs['over_50ms']}/{hs['over_100ms']} times over the load (max "
                       f"{hs['max_ms']:.0f} ms): the VM's vCPU descheduled; late steps with a "
                       f"probe stall in the 300 ms before: {hs['late_steps_after_a_stall']} of "
                       f"{l['late_steps']}"))
    figs.append(Figure(f"sitl {n} veh: step CPU p99", l["step_cpu_ms_p99"], "ms", b["step_cpu_ms_p99"],
                       "no mission layer",
                       f"p50 {l['step_cpu_ms_p50']:.1f} ms; wall p50/p99 {l['step_ms_p50']:.0f}/"
                       f"{l['step_ms_p99']:.0f} ms (baseline {b['step_ms_p50']:.0f}/{b['step_ms_p99']:.0f}) "
                       f"of a 100 ms period"))
    figs.append(Figure(f"sitl {n} veh: sim process CPU", 100 * l["cpu"].get("sim", float("nan")), "% core",
                       100 * b["cpu"].get("sim", float("nan")), "no mission layer",
                       f"mission-layer driver {100 * l['cpu'].get('driver', float('nan')):.0f}%, GCS "
                       f"{100 * l['cpu'].get('gcs', float('nan')):.0f}% of a core"))
    figs.append(Figure(f"gcs stream, {n} veh", l["gcs_msgs_per_s"], "msg/s", b["gcs_msgs_per_s"],
                       "no mission layer",
                       f"kernel drops {l['drops']} (baseline {b['drops']}), rx queue max "
                       f"{l['rxq_max_bytes'] / 1024:.0f} KiB (baseline {b['rxq_max_bytes'] / 1024:.0f}), "
                       f"lost by seq {run['gcs_lost_by_seq']} (whole run)"))
    figs.append(Figure("gcs lag trend", l["lag_slope_ms_per_min"], "ms/min", b["lag_slope_ms_per_min"],
                       "no mission layer",
                       f"GCS delay median {l['lag_med_ms']:.0f} ms, max {l['lag_max_ms']:.0f} ms over the "
                       f"least (baseline {b['lag_med_ms']:.0f}/{b['lag_max_ms']:.0f}); ~0 = no growing backlog"))
    figs.append(Figure("sim clock fell behind wall", l["sim_behind_s"], "s", b["sim_behind_s"],
                       "no mission layer", f"over the {l['seconds']} s of load (overruns drop backlog); 0 = real time"))
    for k in ("sim", "driver", "gcs"):
        ys = [y for y in l["rss"][k] if y is not None]
        ts = l["t"][:len(ys)]
        third = len(ys) // 3                # after the first third (warm-up of caches, buffers)
        figs.append(Figure(f"RSS growth, {k} process", _slope_per_min(ts[third:], ys[third:]), "MiB/min",
                           ys[0] if ys else None, "RSS at start of load, MiB",
                           f"{ys[-1] if ys else float('nan'):.1f} MiB at the end of "
                           f"{(ts[-1] - ts[0]) / 60 if len(ts) > 1 else 0:.1f} min of load"))
    return figs, hs


def _memory_figures(scn, quick: bool, l: dict, n: int) -> tuple[list, dict, dict, dict]:
    """Target 6 and the GCS's ceiling: memory per vehicle, the GCS's lossless rate, memory per
    concurrent Monte-Carlo mission; and their raw measurements."""
    figs = []
    mem = sim_memory((1, 50, 250), seconds=2.0 if quick else 5.0)
    figs.append(Figure("sim memory per vehicle", mem["per_vehicle_kib"], "KiB", 1024 * (mem["rss_mib"][1] or 0),
                       "1-vehicle sim RSS, KiB",
                       "RSS " + ", ".join(f"{k}: {r:.1f}" for k, r in mem["rss_mib"].items() if r) + " MiB"))
    cei = gcs_ceiling((10000, 20000, 30000) if quick else (10000, 15000, 20000, 30000, 40000),
                      1.5 if quick else 4.0)
    figs.append(Figure("gcs ceiling (<1% loss)", cei["lossless_max"], "msg/s", l["gcs_msgs_per_s"],
                       f"{n}-veh stream under load",
                       f"handled max {cei['handled_max']:,}; offered->handled (loss) " + "; ".join(
                           f"{r['target_rate'] / 1000:.0f}k->{r['handled_per_s'] / 1000:.1f}k ({r['loss_pct']}%)"
                           for r in cei["rows"]) + f"; load avg {load_avg()}"))
    mc = mc_memory((1, 2), runs=1, scenario_path=scn.path)
    bw = mc["by_workers"]
    figs.append(Figure("MC memory per concurrent mission", mc["per_concurrent_mission_pss_mib"], "MiB PSS",
                       bw[1]["pss_sum"], "1 worker, PSS",
                       f"worker RSS {bw[1]['rss_max']:.0f}/{bw[2]['rss_max']:.0f} MiB with 1/2 workers; "
                       f"parent {mc['parent_rss_mib']:.0f} MiB"))
    return figs, mem, cei, mc


def main(argv=None) -> int:
    import argparse
    from vehicle_sim.scenario import load_scenario
    ap = argparse.ArgumentParser(prog="python -m mission.bench.sitl", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--load-s", type=float, default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    for f in bench_sitl_realtime(load_scenario(), a.quick, a.load_s):
        print(f.line(), flush=True)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(bench_sitl_realtime.last, fh, indent=1, default=str)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
