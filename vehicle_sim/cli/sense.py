"""``swarmfire sense``: our fire world as the sensor source beside real autopilots.

A command of its own rather than ``swarmfire sim --sensor-only``: it hosts no vehicle (no
flavour, clock, start positions, lockstep or fault injection: none of ``sim``'s options would
mean anything), and what it needs (each autopilot's URL) ``sim`` has no use for.  See
``vehicle_sim.companion`` and docs/hil.md.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from vehicle_sim.cli.args import catch_stop_signals, count, fail, host_port, port, positive, seed
from vehicle_sim.protocol import MAX_VEHICLES

__all__ = ["add_parser", "main", "masters_of"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sense", help="our fire world sensed at real autopilots' positions (HIL companion)",
        description="Sit on each vehicle's MAVLink link as a companion computer: pass the mission "
                    "layer's traffic to the autopilot and back, read the vehicle's position, run "
                    "the scenario's fires there and send THERMAL_READING / FIRE_REPORT as the "
                    "vehicle's component 191. See docs/hil.md.")
    p.add_argument("--scenario", type=Path, default=None, help="scenario TOML (default: the paper's)")
    p.add_argument("--seed", type=seed, default=1,
                   help="mission seed: the sensor-noise stream, as `swarmfire sim --seed` (default 1)")
    p.add_argument("--master", action="append", default=[], metavar="URL",
                   help="one autopilot's endpoint, udpout:HOST:PORT | udpin:HOST:PORT | "
                        "tcp:HOST:PORT; repeat once per vehicle, in vehicle order")
    p.add_argument("--vehicles", type=count, default=None, metavar="N",
                   help="with --autopilot-base-port: N autopilots at BASE + STRIDE * i")
    p.add_argument("--autopilot-base-port", type=port, default=None, metavar="P",
                   help="vehicle i's autopilot at P + STRIDE * i (PX4 SITL 14580, stride 1; "
                        "ArduPilot SITL TCP 5760, stride 10)")
    p.add_argument("--autopilot-stride", type=count, default=1, metavar="K",
                   help="port step between autopilots (default 1)")
    p.add_argument("--autopilot-host", default="127.0.0.1", help="autopilots' host (default 127.0.0.1)")
    p.add_argument("--autopilot-scheme", default="udpout", choices=("udpout", "udpin", "tcp"),
                   help="how to reach the autopilots of --autopilot-base-port (default udpout)")
    p.add_argument("--base-port", type=port, required=True, metavar="P",
                   help="the companion's UDP port for vehicle i is P + i: point `swarmfire "
                        "mission --base-port` here")
    p.add_argument("--bind", default="127.0.0.1", help="address of the companion's ports")
    p.add_argument("--sensor-rate", type=positive, default=1.0, metavar="HZ",
                   help="THERMAL_READING and FIRE_REPORT rate in the vehicles' time (default 1)")
    p.add_argument("--stream-rate", type=positive, default=10.0, metavar="HZ",
                   help="position stream asked of an ArduCopter (REQUEST_DATA_STREAM, default 10)")
    p.add_argument("--gcs-out", type=host_port, default=None, metavar="HOST:PORT",
                   help="also send what the companion sends the mission layer (its HEARTBEAT, "
                        "THERMAL_READING, FIRE_REPORT, FIRE_OUT, fire STATUSTEXTs) to this ground "
                        "station (`swarmfire gcs --listen HOST:PORT`)")
    p.add_argument("--summary", type=Path, default=None, metavar="JSON",
                   help="write counts (world steps, fires out, frames passed) here on exit")
    p.add_argument("--duration", type=positive, default=None, metavar="S",
                   help="stop after S wall seconds (default: run until interrupted)")
    p.set_defaults(func=main)
    return p


def masters_of(args) -> list[str]:
    """The autopilot URLs, one per vehicle, from --master or --autopilot-base-port."""
    if args.master and args.autopilot_base_port is not None:
        raise ValueError("give --master URLs or --autopilot-base-port, not both")
    if args.master:
        if args.vehicles is not None and args.vehicles != len(args.master):
            raise ValueError(f"--vehicles {args.vehicles} but {len(args.master)} --master URL(s)")
        return list(args.master)
    if args.autopilot_base_port is None:
        raise ValueError("say where the autopilots are: --master URL (per vehicle) or "
                         "--autopilot-base-port P with --vehicles N")
    n = 1 if args.vehicles is None else args.vehicles
    last = args.autopilot_base_port + args.autopilot_stride * (n - 1)
    if last > 65535:
        raise ValueError(f"--autopilot-base-port: vehicle {n - 1}'s port {last} is past 65535")
    return [f"{args.autopilot_scheme}:{args.autopilot_host}:"
            f"{args.autopilot_base_port + args.autopilot_stride * i}" for i in range(n)]


def main(args) -> int:
    from vehicle_sim.companion import Companion
    from vehicle_sim.scenario import load_scenario

    try:
        masters = masters_of(args)
        if len(masters) > MAX_VEHICLES:
            raise ValueError(f"at most {MAX_VEHICLES} vehicles, got {len(masters)}")
        if args.base_port + len(masters) - 1 > 65535:
            raise ValueError("--base-port leaves no room for every vehicle's port")
    except ValueError as exc:
        return fail("sense", exc)
    scenario = load_scenario(args.scenario)
    try:
        comp = Companion(scenario, masters, seed=args.seed, base_port=args.base_port,
                         bind=args.bind, sensor_rate_hz=args.sensor_rate,
                         stream_rate_hz=args.stream_rate, gcs_out=args.gcs_out)
    except OSError as exc:
        return fail("sense", f"cannot open the ports: {exc}", 1)
    except ValueError as exc:
        return fail("sense", exc)
    print(f"swarmfire sense: scenario {scenario.name!r}, {len(masters)} vehicle(s), seed "
          f"{args.seed}; the world starts when every vehicle has reported its position", flush=True)
    for e in comp.endpoints():
        print(f"  vehicle {e['instance']:3d}  sysid {e['sysid']:3d}  autopilot {e['autopilot_url']}  "
              f"mission layer -> udp port {e['port']} (component 191)")
    if args.gcs_out:
        print(f"  the companion's messages also to udp {args.gcs_out[0]}:{args.gcs_out[1]} (ground station)")
    print("Ctrl-C to stop.", flush=True)
    restore = catch_stop_signals(comp._stop.set)
    why = "duration reached"
    try:
        why = comp.serve(args.duration)
    finally:
        stop = comp.safe_stop()          # sprayers off (confirmed) and Hold, before the ports close
        restore()
        counts = {**comp.counts(), "safe_stop": stop}
        comp.close()
        if args.summary is not None:
            args.summary.write_text(json.dumps(counts, indent=1) + "\n", encoding="utf-8")
        print(f"swarmfire sense: stopped ({why}): " + json.dumps(counts), flush=True)
    return 0
