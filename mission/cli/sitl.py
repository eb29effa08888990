"""``swarmfire sitl``: the full stack for a demo or a test, as three processes (``sim``, ``gcs``,
``mission``: each ``sys.executable -m mission.cli ...``, with the options docs/sitl.md "The full
stack" lists), on free UDP ports picked at start (or given).  Exits when the mission process
ends, with its status; every child is stopped on exit, SIGINT and SIGTERM, in order: the mission
first (SIGTERM: its safe stop turns every sprayer off, confirmed, then Hold, while the simulator
still runs), then the GCS (its summary), then the simulator.  The children run in sessions of
their own, so a terminal's Ctrl-C does not stop the simulator under the mission.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from mission.cli.args import add_options
from mission.link.ports import free_udp_block
from vehicle_sim.cli.sim import PORT_CLASH
from vehicle_sim.cli.args import (add_signing_options, failure, instances, non_negative, port,
                                  positive, probability, seed)

__all__ = ["add_parser", "main"]

STARTUP_TIMEOUT_S = 60.0
GCS_FINISH_S = 10.0
STOP_GRACE_S = 5.0
# the mission's safe stop (sprayers off, then Hold): two commands of up to RETRIES x 0.5 s each,
# then its result written.  Its own bounded retries decide when it ends; the margin is for a
# loaded machine, where killing the mission before its pumps are confirmed off (and its result
# written) is the one outcome to avoid: a stop that goes well ends long before the grace.
COMMAND_TRY_S = 0.5
MISSION_STOP_MARGIN_S = 30.0
RETRIES, LOSSY_RETRIES = 3, 10      # --command-retries: the mission's default; on a lossy link
TICK_COPIES = 3             # lockstep over a lossy link: copies of each tick and its answer
PY = [sys.executable, "-m", "mission.cli"]
PORT_TRIES = 5      # starts on new ports when another process takes one picked free at start
# set by the first SIGINT / SIGTERM; the wait loop raises KeyboardInterrupt itself when the
# handler's was lost (raised inside a C callback, e.g. numba compiling: safe_stop's reason)
_STOP_ASKED = threading.Event()


class _PortsTaken(Exception):
    """A child or the fault proxy could not open a port; ``drawn``: the port was picked free
    here (another process bound it between the probe and the bind), not given by the user."""

    def __init__(self, what: str, drawn: bool):
        super().__init__(what)
        self.drawn = drawn


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sitl", help="start sim, GCS and mission layer together and fly one mission",
        description="Start swarmfire sim, swarmfire gcs and swarmfire mission as three processes, "
                    "print where each listens, and exit when the mission ends (status 0 when "
                    "every fire is out). See docs/sitl.md and docs/mission_layer.md.")
    p.add_argument("--scenario", type=Path, default=None, help="scenario TOML (default: the paper's)")
    add_options(p, "method", "swarms", "seed", swarms="swarm sizes for MSCIDC, e.g. 3,2,2")
    clock = p.add_mutually_exclusive_group()
    clock.add_argument("--speedup", type=positive, default=None, metavar="K",
                       help="real-time clock K times faster (default: lockstep)")
    clock.add_argument("--lockstep", action="store_true",
                       help="lockstep clock (the default): reproduces swarmfire run of the same seed")
    p.add_argument("--autopilot", default="px4", metavar="px4|ardupilot[,...]",
                   help="the autopilot the simulated vehicles imitate: one name for all, or a "
                        "comma list with one per vehicle (mixed fleet); the mission layer flies "
                        "each as its HEARTBEAT says (default px4)")
    p.add_argument("--summary", type=Path, default=None, metavar="FILE", help="GCS JSON summary")
    p.add_argument("--tlog", type=Path, default=None, metavar="FILE", help="GCS .tlog")
    p.add_argument("--mission-out", type=Path, default=None, metavar="FILE",
                   help="the mission layer's result JSON")
    p.add_argument("--base-port", type=port, default=None, help="vehicle 0's port (default: a free block)")
    p.add_argument("--gcs-port", type=port, default=None, help="GCS listen port (default: a free one)")
    p.add_argument("--no-gcs", action="store_true", help="do not start the ground station")
    p.add_argument("--gcs-web", default=None, metavar="HOST:PORT",
                   help="also serve the GCS's live web view there (e.g. 127.0.0.1:8080)")
    p.add_argument("--airborne", action="store_true",
                   help="vehicles start hovering at altitude (SITL shortcut; skips the takeoff)")
    p.add_argument("--time-cap", type=positive, default=None, metavar="S", help="sim seconds")
    p.add_argument("--fail", type=failure, action="append", default=[], metavar="I@T",
                   help="fault injection passed to the sim: vehicle I stops answering at sim time T")
    p.add_argument("--wall-timeout", type=positive, default=None, metavar="S",
                   help="stop everything after S wall seconds")
    p.add_argument("--quiet", action="store_true", help="less output from the children")
    f = p.add_argument_group("link faults (vehicle_sim/sitl/faults.py, docs/reliability.md)")
    f.add_argument("--link-loss", type=probability, default=0.0, metavar="P",
                   help="drop each datagram with probability P, both links, both directions")
    f.add_argument("--link-delay-ms", type=non_negative, default=0.0, metavar="MS", help="fixed delay (sim ms)")
    f.add_argument("--link-jitter-ms", type=non_negative, default=0.0, metavar="MS",
                   help="extra delay uniform in [0, MS] (sim ms; reorders datagrams closer than MS)")
    f.add_argument("--link-dup", type=probability, default=0.0, metavar="P", help="duplicate with probability P")
    f.add_argument("--link-reorder", type=probability, default=0.0, metavar="P",
                   help="hold a datagram back --link-reorder-ms more with probability P")
    f.add_argument("--link-reorder-ms", type=non_negative, default=100.0, metavar="MS")
    f.add_argument("--setpoint-interval", type=positive, default=None, metavar="S",
                   help="mission layer's real-time setpoint period in sim s (default 0.2; 0.05 "
                        "whenever link faults are on)")
    f.add_argument("--link-seed", type=seed, default=0, metavar="S", help="fault generator seed")
    f.add_argument("--link-vehicles", type=instances, default=None, metavar="I,J,...",
                   help="only these vehicle instances get the faults (default: every vehicle)")
    f.add_argument("--link-no-gcs", action="store_true",
                   help="faults on the mission link only (the GCS link stays clean and direct)")
    add_signing_options(p)
    p.set_defaults(func=main)
    return p


def _options(**given) -> list[str]:
    """``--NAME VALUE`` (NAME's underscores as dashes) for each value given that is not None."""
    argv = []
    for name, value in given.items():
        if value is not None:
            argv += [f"--{name.replace('_', '-')}", str(value)]
    return argv


def _progress_bar(quiet: bool):
    """A tqdm bar (sim time against the cap, with ETA) fed by the mission layer's progress lines;
    None when quiet or when stdout is not a terminal (the lines are then simply not printed)."""
    if quiet or not sys.stdout.isatty():
        return lambda line: None
    from tqdm import tqdm
    bar = {}

    def update(line: str) -> None:
        try:
            t, cap, out, n_f = line.rsplit("progress ", 1)[1].split()
        except ValueError:
            return
        if "b" not in bar:
            bar["b"] = tqdm(total=int(float(cap)), unit="sim-s", desc="mission", dynamic_ncols=True)
        b = bar["b"]
        b.n = min(int(float(t)), b.total)
        b.set_postfix_str(f"fires out {out}/{n_f}", refresh=True)
    return update


class _Child:
    def __init__(self, name: str, argv: list[str], quiet: bool, progress=None):
        self.name = name
        self.progress = progress
        # a session of its own: a terminal's Ctrl-C reaches the orchestrator alone, which then
        # stops the children in order (the mission first: its safe stop needs the simulator)
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, bufsize=1, start_new_session=True,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.lines: list[str] = []
        self.quiet = quiet
        self._cv = threading.Condition()
        self._t = threading.Thread(target=self._pump, name=f"pump-{name}", daemon=True)
        self._t.start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            line = line.rstrip("\n")
            with self._cv:
                self.lines.append(line)
                self._cv.notify_all()
            if self.progress is not None and "swarmfire mission: progress " in line:
                self.progress(line)          # drives the orchestrator's bar, not printed
                continue
            if not self.quiet or "error" in line.lower() or "lost" in line:
                print(f"[{self.name}] {line}", flush=True)
        with self._cv:
            self._cv.notify_all()

    def wait_line(self, needle: str, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        with self._cv:
            while not any(needle in l for l in self.lines):
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    return any(needle in l for l in self.lines)
                self._cv.wait(min(left, 0.2))
        return True

    def said(self, text: str) -> str:
        """The child's first line that holds ``text`` ("" when none does)."""
        with self._cv:
            return next((line for line in self.lines if text in line), "")

    def tail(self, k: int = 12) -> str:
        """What the child said last (and how it ended), for a message when it did not start."""
        with self._cv:
            lines = self.lines[-k:]
        code = self.proc.poll()
        state = "still running" if code is None else f"exited with code {code}"
        head = f"{state}; its last output:" if lines else f"{state}, no output"
        return "\n".join(f"  [{self.name}] {line}" for line in [head, *lines])

    def stop(self, sig=signal.SIGTERM, grace: float = STOP_GRACE_S) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.send_signal(sig)
                self.proc.wait(grace)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(grace)
            except ProcessLookupError:
                pass
        self._t.join(timeout=1.0)


class _Plan:
    """What ``main`` starts: the three command lines, the fault proxy, the ports."""

    def __init__(self, args, setup, autopilots, key, tmp):
        from vehicle_sim.sitl.faults import FaultSpec
        self.args, self.setup, self.autopilots, self.key = args, setup, autopilots, key
        self.n = sum(setup.swarm_sizes)
        self.lockstep = args.speedup is None
        self.spec = FaultSpec(loss=args.link_loss, delay_ms=args.link_delay_ms,
                              jitter_ms=args.link_jitter_ms, duplicate=args.link_dup,
                              reorder=args.link_reorder, reorder_ms=args.link_reorder_ms)
        self.faulty = not self.spec.clean
        self.have_gcs = not args.no_gcs and importlib.util.find_spec("gcs.cli") is not None
        self.base = args.base_port if args.base_port is not None else free_udp_block(self.n)
        self.gport = args.gcs_port if args.gcs_port is not None else free_udp_block(1)
        self.proxy, self.sim_base, self.sim_gcs_out = self._fault_proxy()
        self.p0_file = Path(tmp.name) / "start_positions.json"
        self.mission_out = args.mission_out or Path(tmp.name) / "mission.json"
        from vehicle_sim.scenario import default_scenario_path
        # Every child gets the scenario by name, the default too: the GCS needs its fire count to
        # know when the mission is complete (without it, "every fire seen is out" ended it early).
        self.scn = ["--scenario", str(args.scenario if args.scenario is not None
                                      else default_scenario_path())]
        self.sim_argv, self.gcs_argv = self._sim_argv(), self._gcs_argv()
        self.mission_argv = self._mission_argv()
        if key is not None:
            for argv in (self.sim_argv, self.gcs_argv, self.mission_argv):
                argv += ["--signing-key", key.hex()]
        retries = LOSSY_RETRIES if self.faulty else RETRIES
        self.mission_grace = MISSION_STOP_MARGIN_S + 2 * retries * COMMAND_TRY_S

    def _fault_proxy(self):
        """(proxy or None, the simulator's base port, where the simulator sends the GCS stream):
        the proxy takes the vehicles' ports the mission layer sends to; the sim moves."""
        from vehicle_sim.sitl.faults import FaultProxy, FaultSpec
        args, n = self.args, self.n
        if not self.faulty:
            return None, self.base, self.gport
        specs = {i: (self.spec if i in set(args.link_vehicles) else FaultSpec()) for i in range(n)} \
            if args.link_vehicles else {}
        sim_base = free_udp_block(n)
        gproxy = free_udp_block(1) if self.have_gcs and not args.link_no_gcs else None
        try:
            proxy = FaultProxy(n, sim_base, self.base,
                               None if gproxy is None else (gproxy, ("127.0.0.1", self.gport)),
                               default=FaultSpec() if specs else self.spec, specs=specs,
                               seed=args.link_seed, time_scale=1.0 if self.lockstep else args.speedup)
        except OSError as exc:
            raise _PortsTaken(f"the link fault proxy cannot open udp {self.base}..{self.base + n - 1}"
                              f" or {gproxy}: {exc}", drawn=args.base_port is None) from None
        return proxy, sim_base, (gproxy if gproxy is not None else self.gport)

    def _sim_argv(self) -> list[str]:
        args = self.args
        argv = PY + ["sim", *self.scn, "--vehicles", str(self.n), "--seed", str(args.seed),
                     "--base-port", str(self.sim_base), "--start-positions", str(self.p0_file),
                     "--autopilot", ",".join(self.autopilots)]
        argv += ["--lockstep"] + ([] if args.airborne else ["--wait-mission-start"]) \
            if self.lockstep else ["--speedup", str(args.speedup)]
        argv += ["--airborne"] if args.airborne else []
        for inst, at in args.fail:
            argv += ["--fail", f"{inst}@{at!r}"]
        return argv + _options(gcs_out=f"127.0.0.1:{self.sim_gcs_out}" if self.have_gcs else None,
                               tick_copies=TICK_COPIES if self.faulty and self.lockstep else None)

    def _gcs_argv(self) -> list[str]:
        args = self.args
        return PY + ["gcs", *self.scn, "--listen", f"127.0.0.1:{self.gport}", "--until-complete",
                     "--quiet"] + _options(summary=args.summary, tlog=args.tlog, web=args.gcs_web)

    def _mission_argv(self) -> list[str]:
        args = self.args
        argv = PY + ["mission", *self.scn, "--method", args.method, "--seed", str(args.seed),
                     "--base-port", str(self.base), "--out", str(self.mission_out),
                     "--autopilot", ",".join(self.autopilots)]
        argv += self._lossy_link_options() + (["--lockstep"] if self.lockstep else [])
        return argv + _options(
            setpoint_interval=None if self.faulty else args.setpoint_interval,
            swarms=",".join(str(s) for s in args.swarms) if args.swarms else None,
            gcs=f"127.0.0.1:{self.gport}" if self.have_gcs else None,
            time_cap=args.time_cap, wall_timeout=args.wall_timeout)

    def _lossy_link_options(self) -> list[str]:
        """The mission layer's options on a faulty link (none on a clean one)."""
        if not self.faulty:
            return []
        # a lossy link: P(no ACK in 10 tries) = (1 - (1 - loss)^2)^10
        argv = ["--command-retries", str(LOSSY_RETRIES), "--setpoint-interval", "0.05"]
        # and a longer liveness timeout: at 20 % loss plus jitter three 1 Hz heartbeats in a row
        # go missing too often for MAVSDK's 3 s rule to mean "this vehicle is gone"
        argv += ["--heartbeat-timeout", "10"]
        if not self.lockstep:      # one fresh FIRE_REPORT per planner period despite the loss
            argv += ["--sensor-rate", "5"]
        else:
            # each tick (with its setpoint) and each tick observation goes TICK_COPIES times, so
            # one attempt fails only when every copy one way is lost; an unanswered tick is
            # repeated just after the worst round trip (link times in wall ms in lockstep);
            # liveness in attempts
            rtt_s = 2.0 * self.spec.max_delay_ms / 1000.0
            argv += ["--tick-copies", str(TICK_COPIES), "--lost-after-ticks", "8",
                     "--tick-resend", f"{max(0.1, 1.1 * rtt_s + 0.05):.3f}"]
        return argv


def main(args) -> int:
    from mission.cli.mission import start_positions
    from mission.link.runner import MissionSetup
    from vehicle_sim.cli.args import catch_stop_signals, fail, fleet_autopilots, signing_key_of
    from vehicle_sim.scenario import load_scenario
    try:
        key = signing_key_of(args)
    except ValueError as exc:
        return fail("sitl", exc)
    setup = MissionSetup.build(load_scenario(args.scenario), args.method, args.swarms, args.seed)
    try:
        autopilots = fleet_autopilots(args.autopilot, None, sum(setup.swarm_sizes))
    except ValueError as exc:
        return fail("sitl", exc)
    tmp = tempfile.TemporaryDirectory(prefix="swarmfire-sitl-")
    _STOP_ASKED.clear()

    def interrupt() -> None:
        # the first stops; a later one must not cut the children's stop short (the mission
        # child, in a session of its own, would fly on with its pumps): it is only noted
        if _STOP_ASKED.is_set():
            print("swarmfire sitl: stopping: the mission first (sprayers off, Hold), then the "
                  "GCS and the simulator", file=sys.stderr, flush=True)
            return
        _STOP_ASKED.set()
        raise KeyboardInterrupt
    restore = catch_stop_signals(interrupt)
    rc, plan = 1, None
    try:
        for attempt in range(PORT_TRIES):
            try:
                plan = _Plan(args, setup, autopilots, key, tmp)
                if attempt == 0 and not args.no_gcs and not plan.have_gcs:
                    print("swarmfire sitl: the gcs package is not installed; flying without a "
                          "ground station")
                plan.p0_file.write_text(json.dumps(start_positions(setup)), encoding="utf-8")
                rc = _run(plan)
                break
            except _PortsTaken as exc:
                if not exc.drawn or attempt == PORT_TRIES - 1:
                    print(f"swarmfire sitl: {exc}", file=sys.stderr)
                    break
                print(f"swarmfire sitl: {exc}; another process took a port picked free at "
                      "start: new ports", file=sys.stderr, flush=True)
    finally:
        restore()
        tmp.cleanup()
    if plan is not None and plan.have_gcs and args.summary and args.summary.exists():
        m = json.loads(args.summary.read_text(encoding="utf-8")).get("metrics", {})
        print(f"swarmfire sitl: GCS summary {args.summary}: completed {m.get('completed')}, "
              f"detection {m.get('detection_time_s')} s, mission {m.get('mission_time_s')} s, "
              f"FER {m.get('fer')}", flush=True)
    return rc


def _run(plan: _Plan) -> int:
    """Fly once: the mission's exit status (130 when interrupted); every child is stopped on the
    way out, in order (the mission's safe stop, the GCS's summary, the simulator), then the
    proxy.  _PortsTaken when a child could not open a port."""
    children: list[_Child] = []
    try:
        return _fly(plan, children)
    except KeyboardInterrupt:
        print("swarmfire sitl: interrupted, stopping", file=sys.stderr)
        return 130
    finally:
        for c in reversed(children):
            c.stop(signal.SIGINT if c.name == "sim" else signal.SIGTERM,
                   plan.mission_grace if c.name == "mission" else STOP_GRACE_S)
        if plan.proxy is not None:
            plan.proxy.close()


def _announce(plan: _Plan) -> None:
    """The first lines: what flies, and the faults injected."""
    args, spec, base, n = plan.args, plan.spec, plan.base, plan.n
    clock = "lockstep" if plan.lockstep else f"speed-up {args.speedup:g}"
    kinds = sorted(set(plan.autopilots))
    print(f"swarmfire sitl: {plan.setup.method} swarms {plan.setup.swarm_sizes} seed {args.seed}, "
          f"{n} vehicles ({'/'.join(kinds) if len(kinds) > 1 else kinds[0]}), {clock}",
          flush=True)
    if plan.proxy is not None:
        plan.proxy.start()
        sim_base = plan.sim_base
        print(f"  faults   loss {spec.loss:g}, delay {spec.delay_ms:g} ms, jitter "
              f"{spec.jitter_ms:g} ms, dup {spec.duplicate:g}, reorder {spec.reorder:g}, seed "
              f"{args.link_seed} on udp 127.0.0.1:{base}..{base + n - 1} -> sim "
              f"{sim_base}..{sim_base + n - 1}"
              + ("" if plan.proxy.gcs_listen is None else f"; gcs link via {plan.proxy.gcs_listen[1]}"),
              flush=True)


def _start(plan: _Plan, children: list) -> "_Child | None":
    """The simulator, then the GCS, then the mission layer, each once the one before listens;
    the mission child, or None (with the reason on stderr) when a child did not start."""
    args, n, base, gport = plan.args, plan.n, plan.base, plan.gport
    sim = _Child("sim", plan.sim_argv, args.quiet)
    children.append(sim)
    if not sim.wait_line("Ctrl-C to stop.", STARTUP_TIMEOUT_S):
        if said := sim.said(PORT_CLASH):
            raise _PortsTaken(f"udp {plan.sim_base}..{plan.sim_base + n - 1}: {said}",
                              drawn=plan.proxy is not None or args.base_port is None)
        print("swarmfire sitl: the simulator did not start\n" + sim.tail(), file=sys.stderr)
        return None
    print(f"  sim      vehicles on udp 127.0.0.1:{base}..{base + n - 1} (sysid 1..{n})", flush=True)
    if plan.have_gcs:
        gcs = _Child("gcs", plan.gcs_argv, args.quiet)
        children.append(gcs)
        if not gcs.wait_line("listening on", STARTUP_TIMEOUT_S):
            if said := gcs.said("cannot listen on"):
                raise _PortsTaken(said, drawn=args.gcs_port is None)
            print("swarmfire sitl: the ground station did not start\n" + gcs.tail(),
                  file=sys.stderr)
            return None
        print(f"  gcs      listening on udp 127.0.0.1:{gport}"
              + (f", summary {args.summary}" if args.summary else "")
              + (f", tlog {args.tlog}" if args.tlog else "")
              + (f", live view http://{args.gcs_web}/" if args.gcs_web else ""), flush=True)
    mission = _Child("mission", plan.mission_argv, args.quiet, progress=_progress_bar(args.quiet))
    children.append(mission)
    from vehicle_sim.protocol import MISSION_SYSID
    print(f"  mission  sysid {MISSION_SYSID} component 191, one udp socket per vehicle"
          + (f", phases to 127.0.0.1:{gport}" if plan.have_gcs else ""), flush=True)
    return mission


def _fly(plan: _Plan, children: list) -> int:
    """Start the children, wait for the mission to end; its exit status."""
    args, wall0 = plan.args, time.monotonic()
    _announce(plan)
    mission = _start(plan, children)
    if mission is None:
        return 1
    while mission.proc.poll() is None:
        if _STOP_ASKED.is_set():
            raise KeyboardInterrupt         # (the handler's own was lost)
        if args.wall_timeout is not None and time.monotonic() - wall0 > args.wall_timeout + 30:
            print("swarmfire sitl: wall-time limit reached", file=sys.stderr)
            mission.stop(grace=plan.mission_grace)
            break
        time.sleep(0.05)
    rc = mission.proc.returncode if mission.proc.returncode is not None else 1
    for gcs in (c for c in children if c.name == "gcs"):   # it stops by itself once all are out
        try:
            gcs.proc.wait(GCS_FINISH_S if rc == 0 else 1.0)
        except subprocess.TimeoutExpired:
            pass
    if plan.mission_out.exists():
        res = json.loads(plan.mission_out.read_text(encoding="utf-8"))
        if plan.proxy is not None:          # what was injected, beside what it did
            res["link_faults"] = plan.proxy.stats()
            plan.mission_out.write_text(json.dumps(res, indent=2), encoding="utf-8")
        print(f"swarmfire sitl: mission {'completed' if res['completed'] else 'NOT completed'}: "
              f"detection {res['detection_time_s']} s, mission {res['mission_time_s']} s, "
              f"FER {res['fer']:.4f}, {res['link']['sim_s_per_wall_s']} sim s per wall s",
              flush=True)
    return rc
