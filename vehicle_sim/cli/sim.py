"""``swarmfire sim``: the simulated flight stack, N vehicles as MAVLink 2 endpoints over UDP.

Wired into ``mission.cli`` through ``add_parser(subparsers)``; ``main(args)`` runs it.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from vehicle_sim.protocol import DEFAULT_BASE_PORT, MAX_VEHICLES
from vehicle_sim.cli.args import (
    add_signing_options, bounded_count, catch_stop_signals, count, fail, failure,
    fleet_autopilots, host_port, parse_start_positions, port, positive, seed, signing_key_of,
)

__all__ = ["add_parser", "main", "PORT_CLASH"]

# what the command says (exit 1) when a port is taken: the retries of swarmfire sitl, the
# testing API's subprocess fleets and the tests look for it
PORT_CLASH = "cannot open the vehicles' UDP ports"


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sim", help="simulated vehicles as MAVLink 2 endpoints over UDP (SITL, PX4 or ArduCopter)",
        description="Host the world and N simulated multirotors, each its own MAVLink system "
                    "(sysid = instance + 1) on UDP port BASE + instance. See docs/sitl.md.")
    p.add_argument("--scenario", type=Path, default=None,
                   help="scenario TOML (default: the paper's)")
    p.add_argument("--vehicles", type=count, default=1, metavar="N",
                   help=f"number of vehicles, 1..{MAX_VEHICLES} (default 1)")
    clock = p.add_mutually_exclusive_group()
    clock.add_argument("--speedup", type=positive, default=1.0, metavar="K",
                       help="run the clock K times faster than real time (default 1)")
    clock.add_argument("--lockstep", action="store_true",
                       help="step one planner period only when every vehicle got LOCKSTEP_TICK")
    p.add_argument("--autopilot", default="px4", metavar="px4|ardupilot[,...]",
                   help="which autopilot the vehicles imitate: one name for all, or a comma list "
                        "with one per vehicle (mixed fleets); a --start-positions entry's "
                        "'autopilot' field overrides it for that vehicle (default px4)")
    p.add_argument("--seed", type=seed, default=1, help="mission seed (sensor-noise stream)")
    p.add_argument("--bind", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument("--base-port", type=port, default=DEFAULT_BASE_PORT,
                   help=f"UDP port of vehicle 0; vehicle i uses BASE + i (default {DEFAULT_BASE_PORT})")
    p.add_argument("--gcs-out", type=host_port, default=None, metavar="HOST:PORT",
                   help="also stream every vehicle's telemetry to this address "
                        "(a ground station listening to all vehicles, e.g. 127.0.0.1:14550)")
    p.add_argument("--start-positions", type=Path, default=None, metavar="JSON",
                   help="JSON list, one entry per vehicle: [x_east_m, y_north_m] or "
                        '{"x_east_m": x, "y_north_m": y, "autopilot": "ardupilot"} (scenario frame)')
    p.add_argument("--airborne", action="store_true",
                   help="start armed, hovering at the flight altitude in Hold (SITL shortcut)")
    p.add_argument("--wait-mission-start", action="store_true",
                   help="lockstep only: hold the world (fires, horizontal state, sensors, clock "
                        "at 0) until MAV_CMD_MISSION_START; earlier ticks only run the autopilot "
                        "(arming, takeoff, climb). Mission t = 0 is then the in-process reset state")
    p.add_argument("--fail", type=failure, action="append", default=[], metavar="I@T",
                   help="fault injection: vehicle instance I stops answering at sim time T s "
                        "(repeatable)")
    p.add_argument("--tick-copies", type=bounded_count(10), default=1, metavar="K",
                   help="lockstep: send each tick observation K times (1..10; > 1 on a lossy "
                        "link, see docs/reliability.md; default 1)")
    p.add_argument("--tcp-base-port", type=port, default=None, metavar="P",
                   help="ArduCopter-flavoured vehicles also listen on TCP P + 10 i, as ArduPilot "
                        "SITL's sim_vehicle.py serves 5760 + 10 i (pymavlink tcp:HOST:PORT)")
    p.add_argument("--no-fire-sensing", action="store_true",
                   help="send none of our dialect's sensing messages (THERMAL_READING, FIRE_REPORT, "
                        "FIRE_OUT, fire STATUSTEXTs) and refuse their stream requests, as a real "
                        "autopilot would: the vehicles for `swarmfire sense` (docs/hil.md)")
    add_signing_options(p)
    p.add_argument("--duration", type=positive, default=None, metavar="S",
                   help="stop after S wall seconds (default: run until interrupted)")
    p.set_defaults(func=main)
    return p


def main(args) -> int:
    from vehicle_sim.scenario import load_scenario

    if not 1 <= args.vehicles <= MAX_VEHICLES:
        return fail("sim", f"--vehicles must be in 1..{MAX_VEHICLES}")
    if not 0 < args.base_port <= 65536 - args.vehicles:
        return fail("sim", "--base-port leaves no room for every vehicle's port")
    try:
        key = signing_key_of(args)
    except ValueError as exc:
        return fail("sim", exc)
    scenario = load_scenario(args.scenario)
    try:
        sim, autopilots = _make_sim(args, scenario, key)
    except OSError as exc:
        return fail("sim", f"{PORT_CLASH}: {exc}", 1)
    except ValueError as exc:
        return fail("sim", exc)
    _banner(args, scenario, sim, autopilots, key)
    _serve(args, sim)
    return 0


def _make_sim(args, scenario, key):
    """(the Sim of the command line, its autopilot per vehicle); ValueError naming a bad
    option, OSError when a port cannot be opened."""
    from vehicle_sim.sitl import Sim
    start, per_vehicle = None, None
    if args.start_positions is not None:
        try:
            data = json.loads(args.start_positions.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"--start-positions: cannot read {args.start_positions}: {exc}")
        start, per_vehicle = parse_start_positions(data)
        if len(start) != args.vehicles:
            raise ValueError(f"--start-positions: {len(start)} entries for "
                             f"{args.vehicles} vehicles")
    autopilots = fleet_autopilots(args.autopilot, per_vehicle, args.vehicles)
    sim = Sim(scenario, args.vehicles, seed=args.seed, speedup=args.speedup,
              lockstep=args.lockstep, bind=args.bind, base_port=args.base_port,
              gcs_out=args.gcs_out, start_positions=start, airborne=args.airborne,
              wait_mission_start=args.wait_mission_start, fail_at=dict(args.fail),
              signing_key=key, tick_copies=args.tick_copies, autopilot=autopilots,
              fire_sensing=not args.no_fire_sensing, tcp_base_port=args.tcp_base_port)
    return sim, autopilots


def _banner(args, scenario, sim, autopilots, key) -> None:
    """What runs and where each vehicle listens; "Ctrl-C to stop." last (callers wait for it)."""
    clock = "lockstep" if args.lockstep else f"speed-up {args.speedup:g}"
    if args.wait_mission_start:
        clock += ", world held until MISSION_START"
    if args.no_fire_sensing:
        clock += ", no fire sensing"
    kinds = sorted(set(autopilots))
    flavours = " and ".join({"px4": "PX4", "ardupilot": "ArduCopter"}[a] for a in kinds)
    print(f"swarmfire sim: scenario {scenario.name!r}, {args.vehicles} vehicle(s), {flavours} "
          f"flavour, {clock}, seed {args.seed}", flush=True)
    for e in sim.endpoints():
        print(f"  vehicle {e['instance']:3d}  sysid {e['sysid']:3d}  {e['autopilot']:9s} port {e['port']}  "
              f"pymavlink {e['pymavlink']}  mavsdk {e['mavsdk']}"
              + (f"  tcp {e['tcp']}" if e.get("tcp") else ""))
    if args.gcs_out:
        print(f"  all telemetry also to udp {args.gcs_out[0]}:{args.gcs_out[1]} "
              f"(listen there with udpin:0.0.0.0:{args.gcs_out[1]})")
    if key is not None:
        print("  MAVLink 2 signing on: only frames signed with the key are accepted")
    print("Ctrl-C to stop.", flush=True)


def _serve(args, sim) -> None:
    """Run until ``--duration``, SIGINT or SIGTERM; then close and say why and how it went."""
    restore = catch_stop_signals(sim._stop.set)
    why = "duration reached"
    try:
        why = sim.serve(args.duration)
    finally:
        restore()
        bad = sum(v.rx_bad for v in sim.vehicles)
        kinds = sim.bad_counts()
        sim.close()
        print(f"swarmfire sim: stopped ({why}) at sim time {sim.t:.1f} s after {sim.steps} steps, "
              f"{sim.overruns} overruns, {bad} bad datagrams"
              + (" (" + ", ".join(f"{k} {n}" for k, n in sorted(kinds.items())) + ")" if kinds else "")
              + "; sockets closed", flush=True)


def standalone(argv=None) -> int:
    """``python -m vehicle_sim.cli.sim ...``: the same command without the mission layer's CLI
    (the testing API starts its subprocess fleets so; ``swarmfire sim`` is the same parser)."""
    parser = argparse.ArgumentParser(prog="python -m vehicle_sim.cli.sim")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parser(sub)
    args = parser.parse_args(["sim", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    sys.exit(standalone())
