"""``swarmfire mission``: the mission layer, flying the planner over MAVLink (docs/mission_layer.md).

Wired into ``mission.cli`` through ``add_parser(subparsers)``.  Exit status: 0 on a completed
mission (every fire out), 3 when it ended at the time cap, 1 when the link failed (no vehicles,
refused commands, every vehicle lost), 2 on bad arguments, 130 when stopped by SIGINT/SIGTERM
(every sprayer turned off and confirmed, the vehicles sent to Hold, and the partial result still
written to ``--out``; mission/link/mavlink/safe_stop.py).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mission.cli.args import add_options
from vehicle_sim.cli.args import (add_signing_options, bounded_count, count, fail, fleet_autopilots,
                                  host_port, non_negative, non_negative_int, port, positive,
                                  signing_key_of)
from vehicle_sim.protocol import DEFAULT_BASE_PORT

__all__ = ["add_parser", "main", "start_positions"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "mission", help="the mission layer: fly MSCIDC or a baseline over MAVLink (SITL or PX4)",
        description="Connect to every vehicle (UDP BASE+i, sysid i+1), check health, arm, take "
                    "off, switch to OFFBOARD and fly the planner on MAVLink telemetry. "
                    "See docs/mission_layer.md.")
    p.add_argument("--scenario", type=Path, default=None, help="scenario TOML (default: the paper's)")
    add_options(p, "method", "swarms", "seed", seed="mission seed (planner and start positions)",
                swarms="swarm sizes for MSCIDC, e.g. 3,2,2 (default: the scenario's table3_swarms)")
    p.add_argument("--autopilot", default="auto", metavar="auto|px4|ardupilot[,...]",
                   help="the autopilot each vehicle runs, checked against its HEARTBEAT: one name "
                        "for all or one per vehicle; 'auto' (default) flies each as its HEARTBEAT "
                        "says (PX4: OFFBOARD, ArduPilot: GUIDED)")
    p.add_argument("--sensors", default="auto", choices=("auto", "standard"),
                   help="'auto' (default): our dialect's THERMAL_READING/FIRE_REPORT where a "
                        "vehicle gives them; 'standard': only what any autopilot could send "
                        "(NAMED_VALUE_FLOAT SF_TEMP/SF_DTDT from a companion; no fire detection)")
    p.add_argument("--lockstep", action="store_true",
                   help="drive the simulator's lockstep clock (LOCKSTEP_TICK / LOCKSTEP_READY)")
    p.add_argument("--host", default="127.0.0.1", help="vehicles' host (default 127.0.0.1)")
    p.add_argument("--base-port", type=port, default=DEFAULT_BASE_PORT,
                   help=f"UDP port of vehicle 0; vehicle i is BASE+i (default {DEFAULT_BASE_PORT})")
    p.add_argument("--vehicles", type=count, default=None, metavar="N",
                   help="expected fleet size (checked against the swarms; default: from them)")
    p.add_argument("--gcs", type=host_port, default=None, metavar="HOST:PORT",
                   help="announce every vehicle's swarm phase to this ground station "
                        "(NAMED_VALUE_INT SF_PHASE / SF_SWARM)")
    p.add_argument("--time-cap", type=positive, default=None, metavar="S",
                   help="end the mission after S sim seconds (default: the scenario's)")
    p.add_argument("--linger", type=non_negative, default=5.0, metavar="S",
                   help="keep flying S sim seconds after the end, so a GCS sees the fires go "
                        "silent (default 5)")
    p.add_argument("--heartbeat-timeout", type=positive, default=3.0, metavar="S",
                   help="wall seconds without HEARTBEAT before a vehicle is lost (default 3)")
    p.add_argument("--connect-timeout", type=positive, default=15.0, metavar="S",
                   help="wall seconds to wait for every vehicle's first HEARTBEAT (default 15)")
    p.add_argument("--wall-timeout", type=positive, default=None, metavar="S",
                   help="give up after S wall seconds (default: no limit)")
    p.add_argument("--write-start-positions", type=Path, default=None, metavar="JSON",
                   help="write this seed's start positions (for swarmfire sim --start-positions) "
                        "and exit")
    p.add_argument("--tick-resend", type=positive, default=1.0, metavar="S",
                   help="lockstep: repeat an unanswered LOCKSTEP_TICK (and its setpoint) after S "
                        "wall seconds (default 1; lower it on a lossy link)")
    p.add_argument("--tick-copies", type=bounded_count(10), default=1, metavar="K",
                   help="lockstep: send each tick (with its setpoint) K times per attempt (1..10; "
                        "> 1 on a lossy link; default 1)")
    p.add_argument("--lost-after-ticks", type=non_negative_int, default=0, metavar="N",
                   help="lockstep: a vehicle that answers none of N tick attempts in a row is lost "
                        "(default: heartbeat timeout / tick resend, at least 2)")
    p.add_argument("--setpoint-interval", type=positive, default=0.2, metavar="S",
                   help="real time: re-send setpoints every S sim seconds (default 0.2 = 5 Hz; "
                        "0.05 = MAVSDK's 20 Hz rides out a lossy link)")
    p.add_argument("--sensor-rate", type=positive, default=None, metavar="HZ",
                   help="real time: ask every vehicle for FIRE_REPORT and THERMAL_READING at HZ "
                        "(SET_MESSAGE_INTERVAL; default: the vehicle's 1 Hz; 5 on a lossy link)")
    p.add_argument("--command-retries", type=count, default=3, metavar="N",
                   help="tries per COMMAND_LONG, 0.5 wall s each (default 3, MAVSDK's; raise it on "
                        "a lossy link)")
    add_signing_options(p)
    p.add_argument("--out", type=Path, default=None, metavar="FILE", help="write the result JSON here")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=main)
    return p


def start_positions(setup) -> list[list[float]]:
    """The in-process run's initial positions for this setup's seed (``MissionSetup.start``)."""
    _, p0, _ = setup.start()
    return [[float(x), float(y)] for x, y in p0]


class _Refused(Exception):
    """A command line that cannot fly: the message, exit status 2."""


def main(args) -> int:
    from mission.link.mavlink.safe_stop import signals_stop_safely
    with signals_stop_safely():         # before the set-up: no signal meets the default action
        return _main(args)


def _main(args) -> int:
    from mission.link.mavlink.safe_stop import shielded
    from mission.link.runner import MissionSetup
    from vehicle_sim.scenario import load_scenario
    try:
        key = signing_key_of(args)
    except ValueError as exc:
        return fail("mission", exc)
    setup = MissionSetup.build(load_scenario(args.scenario), args.method, args.swarms, args.seed)
    if args.write_start_positions is not None:
        args.write_start_positions.write_text(json.dumps(start_positions(setup)), encoding="utf-8")
        print(f"swarmfire mission: {sum(setup.swarm_sizes)} start positions written to "
              f"{args.write_start_positions}")
        return 0
    try:
        cfg = _link_config(args, setup, key)
    except _Refused as exc:
        return fail("mission", exc)
    res = _fly(setup, cfg)
    if isinstance(res, int):
        return res
    with shielded():                    # the mission is over: its result is written whatever comes
        _report(args, res)
        return _exit_status(res)


def _link_config(args, setup, key):
    """The LinkConfig of the command line; _Refused naming what cannot fly."""
    from mission.link.mavlink import LinkConfig
    n = sum(setup.swarm_sizes)
    if args.vehicles is not None and args.vehicles != n:
        raise _Refused(f"--vehicles {args.vehicles} but the swarms {setup.swarm_sizes} need {n}")
    try:
        autopilots = (None if args.autopilot == "auto"
                      else tuple(fleet_autopilots(args.autopilot, None, n)))
    except ValueError as exc:
        raise _Refused(str(exc)) from None
    if args.sensors == "standard" and args.lockstep:
        raise _Refused("--sensors standard needs real time: lockstep is our simulator's "
                       "clock (LOCKSTEP_TICK/READY are our dialect)")
    return LinkConfig(base_port=args.base_port, host=args.host, lockstep=args.lockstep, gcs=args.gcs,
                      heartbeat_timeout_s=args.heartbeat_timeout, linger_s=args.linger,
                      connect_timeout_s=args.connect_timeout, time_cap_s=args.time_cap,
                      wall_timeout_s=args.wall_timeout, verbose=not args.quiet, signing_key=key,
                      tick_resend_s=args.tick_resend, command_retries=args.command_retries,
                      setpoint_interval_s=args.setpoint_interval, sensor_rate_hz=args.sensor_rate,
                      tick_copies=args.tick_copies, lost_after_ticks=args.lost_after_ticks,
                      autopilots=autopilots, sensors=args.sensors)


def _fly(setup, cfg):
    """The mission's result dict, or the exit status when there is none (a link error or an
    interrupt during set-up).  SIGINT / SIGTERM: ``safe_stop.signals_stop_safely`` (``main``)."""
    from mission.link.mavlink import LinkError, fly
    try:
        return fly(setup, cfg)
    except (LinkError, OSError) as exc:
        print(f"swarmfire mission: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:       # during set-up: nothing flown yet, nothing to keep
        print("swarmfire mission: interrupted during set-up (sprayers off and Hold sent to every "
              "vehicle that answered); sockets closed", file=sys.stderr, flush=True)
        return 130


def _report(args, res: dict) -> None:
    """``--out``, then ``--json`` or the one-line summary."""
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(res, indent=2), encoding="utf-8")
    if args.json:
        print(json.dumps(res, indent=2), flush=True)
        return

    def m(x):
        return "not reached" if x is None else f"{x:.1f} s"
    link = res["link"]
    print(f"swarmfire mission: {res['method']} swarms {res['swarm_sizes']} seed {res['seed']}: "
          f"{'completed' if res['completed'] else 'NOT completed'} ({link['end']}); "
          f"detection {m(res['detection_time_s'])}, mission {m(res['mission_time_s'])}, "
          f"FER {res['fer']:.4f}; {link['planner_ticks']} planner ticks, "
          f"{link['sim_s_per_wall_s']} sim s per wall s; lost {link['lost_vehicles'] or 'none'}",
          flush=True)


def _exit_status(res: dict) -> int:
    """0 completed, 1 link error, 3 not completed, 4 planner error, 130 interrupted."""
    end = res["link"]["end"]
    if end.startswith("link error"):
        return 1
    if end.startswith("planner error"):
        print(f"swarmfire mission: {end}", file=sys.stderr, flush=True)
        return 4
    if end == "interrupted":
        return 130
    return 0 if res["completed"] else 3
