"""Stock clients flying a simulated vehicle: ``swarmfire bench sitl-clients`` (docs/sitl.md, "Time
to arm, take off and reach a target, per client").

Each flow is what a user of that client types or writes, against vehicle 0 of an in-process
``vehicle_sim.sitl.Sim`` (real UDP on 127.0.0.1), and returns each phase's wall and sim seconds
from the command to the vehicle's own state (``Sim.vehicles[0]``), so the figure is the client's
and the vehicle's together: connect (-> it has seen the HEARTBEAT), arm, takeoff (within 1 m of
the altitude), goto (within 2 m), rtl (in RTL).  MAVProxy's commands are typed into its stdin
once it has connected (MAVLINK-NOTES: ``--daemon --cmd`` runs them before the first HEARTBEAT
and loses them; ``--non-interactive`` does not read stdin).  tests/test_sitl_clients.py runs the
same flows and asserts every phase happened; every wait is bounded in wall time.
"""
from __future__ import annotations

import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time

from mission.bench.figure import Figure

__all__ = ["mavproxy_flow", "mavproxy_params_flow", "mavproxy_process", "type_into",
           "dronekit_flow", "mavsdk_flow", "stock_script_flow",
           "STOCK_SCRIPTS", "bench_mavproxy_params", "bench_sitl_clients", "FlowError",
           "mavproxy_executable", "TAKEOFF_ALT_M", "TARGET_NE_M"]

TAKEOFF_ALT_M = 20.0
TARGET_NE_M = (80.0, 60.0)          # the goto target: 80 m north, 60 m east of the take-off point
PHASE_WALL_S = 30.0                 # the bound on every phase
PORT_TRIES = 20                     # ports tried when another job binds the probed one first


class FlowError(AssertionError):
    pass


def _wait(cond, what: str, wall_s: float = PHASE_WALL_S, every_s: float = 0.01) -> None:
    deadline = time.monotonic() + wall_s
    while not cond():
        if time.monotonic() > deadline:
            raise FlowError(f"{what}: not done within {wall_s:g} s wall")
        time.sleep(every_s)


class _Clock:
    """Phase times in wall and sim seconds, from a command to the condition on the vehicle."""

    def __init__(self, sim):
        self.sim = sim
        self.phases: dict[str, dict] = {}
        self.mark()

    def mark(self) -> None:
        """Where the next ``done`` measures from (now)."""
        self.w0, self.s0 = time.monotonic(), self.sim.t

    def done(self, phase: str) -> None:
        self.phases[phase] = {"wall_s": round(time.monotonic() - self.w0, 3),
                              "sim_s": round(self.sim.t - self.s0, 3)}

    def until(self, phase: str, cond, act=None) -> None:
        self.mark()
        if act is not None:
            act()
        _wait(cond, phase)
        self.done(phase)


def _target(sim, v):
    """The goto target in scenario x east / y north, and as WGS-84 (lat, lon) for the clients."""
    from vehicle_sim.protocol import ned_to_geodetic, scenario_to_ned
    x, y = (float(c) for c in sim.position(v))
    tx, ty = x + TARGET_NE_M[1], y + TARGET_NE_M[0]
    n, e, d = scenario_to_ned(tx, ty, TAKEOFF_ALT_M)
    lat, lon, _ = ned_to_geodetic(n, e, d, *sim.home)
    return (tx, ty), (lat, lon)


def _near(sim, v, xy, tol_m: float = 2.0) -> bool:
    p = sim.position(v)
    return abs(p[0] - xy[0]) < tol_m and abs(p[1] - xy[1]) < tol_m


def mavproxy_executable() -> str | None:
    """``mavproxy.py`` of this interpreter's environment (``make setup`` installs it there),
    else from PATH."""
    here = os.path.join(os.path.dirname(sys.executable), "mavproxy.py")
    if os.path.exists(here):
        return here
    import shutil
    return shutil.which("mavproxy.py")


def mavproxy_flow(sim, workdir: str) -> dict:
    """MAVProxy, headless through its stdin, flying an ArduCopter-flavoured vehicle 0."""
    from vehicle_sim.protocol import CopterMode
    v = sim.vehicles[0]
    clock = _Clock(sim)
    with mavproxy_process(sim, workdir) as (p, lines):
        _wait(lambda: any("online system" in line for _, line in lines), "connect")
        clock.done("connect")
        clock.until("mode guided", lambda: v.ap_mode == CopterMode.GUIDED,
                    lambda: type_into(p, "mode guided"))
        clock.until("arm", lambda: v.armed, lambda: type_into(p, "arm throttle"))
        clock.until("takeoff", lambda: v.alt_m >= TAKEOFF_ALT_M - 1.0,
                    lambda: type_into(p, f"takeoff {TAKEOFF_ALT_M:g}"))
        xy, (lat, lon) = _target(sim, v)
        clock.until("goto", lambda: _near(sim, v, xy),
                    lambda: type_into(p, f"guided {lat:.7f} {lon:.7f} {TAKEOFF_ALT_M:g}"))
        clock.until("rtl", lambda: v.ap_mode == CopterMode.RTL, lambda: type_into(p, "rtl"))
    return clock.phases


@contextlib.contextmanager
def mavproxy_process(sim, workdir: str, extra: tuple = ()):
    """MAVProxy on vehicle 0 (``extra``: more of its options) and its output lines (wall time,
    text); a FlowError inside gets its last output.  Stopped by the end of its stdin (its input
    loop stops it; ``exit`` does only with requireexit set)."""
    from vehicle_sim.protocol import pymavlink_url
    exe = mavproxy_executable()
    if exe is None:
        raise FlowError("mavproxy.py not installed (make setup installs it: pip install --no-deps MAVProxy)")
    p = subprocess.Popen([sys.executable, exe, f"--master={pymavlink_url(0, sim.base_port)}", *extra],
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         text=True, bufsize=1, cwd=workdir)
    lines: list = []

    def pump():
        for line in p.stdout:
            lines.append((time.monotonic(), line.rstrip()))
    threading.Thread(target=pump, daemon=True).start()
    try:
        yield p, lines
    except FlowError as exc:
        raise FlowError(f"MAVProxy: {exc}; its output:\n"
                        + "\n".join(line for _, line in lines[-40:])) from None
    finally:
        with contextlib.suppress(BrokenPipeError, OSError):
            p.stdin.close()
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)


def type_into(p, command: str) -> None:
    """One line typed into MAVProxy's stdin."""
    p.stdin.write(command + "\n")
    p.stdin.flush()


def mavproxy_params_flow(sim, workdir: str, param: str = "RTL_ALT", value: float = 2000.0, *,
                         answer_ftp: bool = True, mavproxy_options: tuple = ()) -> dict:
    """MAVProxy's connect to parameters loaded on an ArduCopter-flavoured vehicle 0, then
    ``param set`` right after.  Wall seconds: ``connect`` (MAVProxy started -> "online system"),
    ``params`` ("online system" -> "Received N parameters"), of which ``first_ftp_request``
    (-> the vehicle's first FILE_TRANSFER_PROTOCOL: the wait is MAVProxy's own, its param
    module's 1 Hz check) and ``ftp_transfer`` (first request -> loaded); ``param_set``
    (typed -> the vehicle's parameter changed).  ``output``: every line MAVProxy printed.
    ``answer_ftp=False``: the vehicle drops FILE_TRANSFER_PROTOCOL, as before it had MAVFTP
    (the baseline: MAVProxy falls back to PARAM_REQUEST_LIST after its FTP timeout).
    ``first_packet``: MAVProxy started -> the vehicle's first frame from it (its HEARTBEAT),
    ``start_to_loaded``: MAVProxy started -> loaded.  ``mavproxy_options``: e.g.
    ``("--target-system", "1")`` (its param module's timer then starts with MAVProxy, not at
    the vehicle's first packet: docs/sitl.md "MAVProxy's parameters")."""
    v = sim.vehicles[0]
    table = sim.handlers[v.autopilot]
    ftp_times: list[float] = []
    rx_times: list[float] = []
    inner, inner_beat = table["FILE_TRANSFER_PROTOCOL"], table["HEARTBEAT"]

    def counted(s, veh, m):
        ftp_times.append(time.monotonic())
        if answer_ftp:
            inner(s, veh, m)

    def heard(s, veh, m):                    # the first frame MAVProxy sends is its HEARTBEAT
        rx_times.append(time.monotonic())
        inner_beat(s, veh, m)
    table["FILE_TRANSFER_PROTOCOL"], table["HEARTBEAT"] = counted, heard
    w0 = time.monotonic()
    try:
        with mavproxy_process(sim, workdir, mavproxy_options) as (p, lines):
            def seen(text):
                return next((t for t, line in list(lines) if text in line), None)
            # "online system N" (target system found from the first HEARTBEAT), or with
            # --target-system given only "Detected vehicle N:1 on link 0"
            _wait(lambda: seen("online system") or seen("Detected vehicle"), "online",
                  every_s=0.005)
            _wait(lambda: seen("parameters (ftp)") or seen("Received "), "parameters loaded",
                  every_s=0.005)
            online = min(t for t in (seen("online system"), seen("Detected vehicle")) if t)
            loaded = seen("parameters (ftp)") or seen("Received ")
            t_set = time.monotonic()
            type_into(p, f"param set {param} {value:g}")
            _wait(lambda: v.params[param] == value, f"{param} set", every_s=0.005)
            done = time.monotonic()
    finally:
        table["FILE_TRANSFER_PROTOCOL"], table["HEARTBEAT"] = inner, inner_beat
    first = ftp_times[0] if ftp_times and answer_ftp else None
    return {"connect": round(online - w0, 3), "params": round(loaded - online, 3),
            "first_packet": round(rx_times[0] - w0, 3) if rx_times else None,
            "start_to_loaded": round(loaded - w0, 3),
            "first_ftp_request": None if first is None else round(first - online, 3),
            "ftp_transfer": None if first is None else round(loaded - first, 3),
            "param_set": round(done - t_set, 3), "output": [line for _, line in lines]}


def dronekit_flow(sim) -> dict:
    """DroneKit (``dronekit2``) flying an ArduCopter-flavoured vehicle 0."""
    import dronekit
    from vehicle_sim.protocol import CopterMode, pymavlink_url
    v = sim.vehicles[0]
    clock = _Clock(sim)
    vehicle = dronekit.connect(pymavlink_url(0, sim.base_port), wait_ready=True, heartbeat_timeout=15,
                               timeout=30)
    clock.done("connect")
    try:
        clock.until("mode guided", lambda: v.ap_mode == CopterMode.GUIDED,
                    lambda: setattr(vehicle, "mode", dronekit.VehicleMode("GUIDED")))
        clock.until("arm", lambda: v.armed, lambda: setattr(vehicle, "armed", True))
        clock.until("takeoff", lambda: v.alt_m >= TAKEOFF_ALT_M - 1.0,
                    lambda: vehicle.simple_takeoff(TAKEOFF_ALT_M))
        xy, (lat, lon) = _target(sim, v)
        clock.until("goto", lambda: _near(sim, v, xy), lambda: vehicle.simple_goto(
            dronekit.LocationGlobalRelative(lat, lon, TAKEOFF_ALT_M)))
        clock.until("rtl", lambda: v.ap_mode == CopterMode.RTL,
                    lambda: setattr(vehicle, "mode", dronekit.VehicleMode("RTL")))
        # what DroneKit itself saw of the flight
        clock.phases["client_view"] = {"mode": vehicle.mode.name, "armed": bool(vehicle.armed)}
    finally:
        vehicle.close()
    return clock.phases


# The stock scripts of examples/ (no swarmfire import, no MAVLINK20): the lines they print at
# each phase, and the phase each line ends.
STOCK_SCRIPTS = {"dronekit": "stock_dronekit.py", "pymavlink": "stock_pymavlink_px4.py"}
_STOCK_PHASES = {"connected": "connect", "armed": "arm", "took off": "takeoff",
                 "at target": "goto", "returned": "rtl"}


def stock_script_flow(sim, client: str, *, mavlink20: bool = False) -> dict:
    """A stock script of examples/ (``STOCK_SCRIPTS``) flying vehicle 0 from a process of its
    own, with MAVLINK20 unset (``mavlink20=False``) or set.  pymavlink reads MAVLINK20 once per
    process, at import (and this process has it set: vehicle_sim.protocol), so only a process of
    its own shows what a script without it does.  Each phase ends when the script prints it
    (the script's own view of its vehicle); ``client_view`` is its last JSON line."""
    from vehicle_sim.protocol import pymavlink_url
    script = os.path.join(os.path.dirname(__file__), "..", "..", "examples", STOCK_SCRIPTS[client])
    env = {k: v for k, v in os.environ.items() if k != "MAVLINK20"}
    if mavlink20:
        env["MAVLINK20"] = "1"
    args = [sys.executable, os.path.abspath(script), pymavlink_url(0, sim.base_port),
            f"{TAKEOFF_ALT_M:g}", f"{TARGET_NE_M[0]:g}", f"{TARGET_NE_M[1]:g}"]
    clock, lines = _Clock(sim), []
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         bufsize=1, env=env)
    killer = threading.Timer(6 * PHASE_WALL_S, p.kill)     # the bound on the whole flight
    killer.start()
    try:
        for line in p.stdout:
            line = line.rstrip()
            lines.append(line)
            if line in _STOCK_PHASES:       # each phase from the one before (connect: the start)
                clock.done(_STOCK_PHASES[line])
                clock.mark()
            elif line.startswith("{"):
                clock.phases["client_view"] = json.loads(line)
        p.wait(10)
    finally:
        killer.cancel()
        if p.poll() is None:
            p.kill()
            p.wait(5)
    phases = clock.phases
    if p.returncode != 0 or "client_view" not in phases:
        raise FlowError(f"stock {client} script (MAVLINK20 {'set' if mavlink20 else 'unset'}) "
                        f"exited {p.returncode}; its output:\n" + "\n".join(lines[-40:]))
    return phases


def mavsdk_flow(sim) -> dict:
    """MAVSDK (native binding) flying a PX4-flavoured vehicle 0: arm, takeoff, offboard goto, RTL."""
    import asyncio

    import mavsdk.asyncio as mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from vehicle_sim.protocol import Px4Mode, px4_custom_mode, scenario_to_ned
    v = sim.vehicles[0]
    clock = _Clock(sim)
    rtl_mode = px4_custom_mode(Px4Mode.MAIN_AUTO, Px4Mode.SUB_RTL)

    async def until(phase, cond, act):
        clock.mark()
        await act()
        deadline = time.monotonic() + PHASE_WALL_S
        while not cond():
            if time.monotonic() > deadline:
                raise FlowError(f"MAVSDK {phase}: not done within {PHASE_WALL_S:g} s wall")
            await asyncio.sleep(0.01)
        clock.done(phase)

    async def fly():
        clock.mark()
        cfg = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
        async with mavsdk.Mavsdk(cfg) as m:
            await m.add_any_connection(f"udpout://127.0.0.1:{sim.base_port}")
            system = await m.first_autopilot(timeout_s=10.0)
            if system is None:
                raise FlowError("MAVSDK: no autopilot discovered")
            clock.done("connect")
            tel, act, off = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
            deadline = time.monotonic() + PHASE_WALL_S
            while not await tel.health_all_ok():
                if time.monotonic() > deadline:
                    raise FlowError("MAVSDK: health never all ok")
                await asyncio.sleep(0.05)
            await until("arm", lambda: v.armed, act.arm)

            async def takeoff():
                await act.set_takeoff_altitude(TAKEOFF_ALT_M)
                await act.takeoff()
            await until("takeoff", lambda: v.alt_m >= TAKEOFF_ALT_M - 1.0, takeoff)
            xy, _ = _target(sim, v)
            e0, n0 = (float(c) for c in sim.position(v))
            n_t, e_t, _ = scenario_to_ned(xy[0], xy[1])

            async def goto():
                await off.set_position_ned(PositionNedYaw(n0, e0, -TAKEOFF_ALT_M, 0.0))
                await off.start()
                await off.set_position_ned(PositionNedYaw(n_t, e_t, -TAKEOFF_ALT_M, 0.0))
            # keep the setpoint streaming while waiting (MAVSDK streams it itself at 20 Hz)
            await until("goto", lambda: _near(sim, v, xy), goto)
            await off.stop()
            await until("rtl", lambda: v.mode == rtl_mode, act.return_to_launch)

    asyncio.run(asyncio.wait_for(fly(), 5 * PHASE_WALL_S))
    return clock.phases


@contextlib.contextmanager
def _vehicle(flavour: str, speedup: float = 1.0):
    """One vehicle of the paper's scenario on an in-process Sim, and a scratch directory."""
    from vehicle_sim.scenario import load_scenario
    from vehicle_sim.sitl import Sim
    from vehicle_sim.testing.ports import on_free_block
    sim = on_free_block(1, lambda base: Sim(load_scenario(), 1, speedup=speedup, autopilot=flavour,
                                            base_port=base).start(), PORT_TRIES)
    try:
        with tempfile.TemporaryDirectory(prefix="swarmfire-mavproxy-") as tmp:
            yield sim, tmp
    finally:
        sim.close()


def bench_sitl_clients(scn=None, quick: bool = False) -> list:
    """Each stock client's phase times on its flavour, at speed-up 1 (real time: what a user
    sees) and 5 (quick: 5 only)."""
    figs = []
    for speedup in ((5.0,) if quick else (1.0, 5.0)):
        for name, flavour in (("MAVProxy", "ardupilot"), ("DroneKit", "ardupilot"), ("MAVSDK", "px4")):
            with _vehicle(flavour, speedup) as (sim, tmp):
                ph = (mavproxy_flow(sim, tmp) if name == "MAVProxy" else
                      dronekit_flow(sim) if name == "DroneKit" else mavsdk_flow(sim))
            total = sum(ph[k]["wall_s"] for k in ("arm", "takeoff", "goto"))
            sim_total = sum(ph[k]["sim_s"] for k in ("arm", "takeoff", "goto"))
            figs.append(Figure(
                f"{name} on {flavour} x{speedup:g}", total, "wall s", sim_total / speedup,
                "vehicle's sim time / speed-up",
                "; ".join(f"{k} {ph[k]['wall_s']:.2f} s wall / {ph[k]['sim_s']:.1f} s sim"
                          for k in ("connect", "arm", "takeoff", "goto", "rtl") if k in ph)))
    figs += bench_mavproxy_params(1 if quick else 3)
    return figs


def bench_mavproxy_params(runs: int = 3) -> list:
    """MAVProxy's connect to parameters loaded on ArduCopter at speed-up 1, ``runs`` times as
    started by default and ``runs`` times with ``--target-system 1``, alternately: the median of
    each part (docs/performance.md, docs/sitl.md "MAVProxy's parameters")."""
    def flow(**kw):
        with _vehicle("ardupilot") as (sim, tmp):
            return mavproxy_params_flow(sim, tmp, **kw)
    plain, target = [], []
    for _ in range(runs):
        plain.append(flow())
        target.append(flow(mavproxy_options=("--target-system", "1")))
    base = flow(answer_ftp=False)["params"]      # the baseline: the vehicle without MAVFTP
    return [_mavproxy_figure("MAVProxy online->params (AP x1)", plain, base, runs),
            _mavproxy_figure("same, --target-system 1", target, base, runs)]


def _mavproxy_figure(name: str, results: list, base: float, runs: int):
    def med(k):
        return statistics.median(r[k] for r in results)
    breach = sum(any("fence breach" in line for line in r["output"]) for r in results)
    return Figure(name, med("params"), "s", base, "no MAVFTP",
                  f"median of {runs}: {med('params'):.3f} s, of it MAVProxy's own wait before its FTP "
                  f"request {med('first_ftp_request'):.3f} s, FTP transfer {med('ftp_transfer'):.3f} s; "
                  f"start->online {med('connect'):.3f} s, start->its first HEARTBEAT at the vehicle "
                  f"{med('first_packet'):.3f} s, start->loaded {med('start_to_loaded'):.3f} s; "
                  f"param set {med('param_set'):.3f} s; 'fence breach' in {breach} of {runs}")
