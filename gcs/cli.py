"""``swarmfire gcs``: the ground station, headless.

Wired into ``mission.cli`` through ``add_parser(subparsers)``; ``main(args)`` runs it and returns
the exit code: 0 after a clean stop (duration reached, SIGINT or SIGTERM, or ``--until-complete``
with the mission completed), 1 when the listen socket cannot be opened, 2 on bad arguments.
See docs/gcs.md.
"""
from __future__ import annotations

import argparse
import json
import threading
import time
from pathlib import Path

from vehicle_sim.protocol import DEFAULT_BASE_PORT, MAX_VEHICLES
from vehicle_sim.cli.args import (add_signing_options, catch_stop_signals, count, fail, host_port,
                                  non_negative_int, port, positive, signing_key_of)

__all__ = ["add_parser", "main"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "gcs", help="ground station: fleet table, fused fires, live metrics, .tlog and summary",
        description="Listen to every vehicle's MAVLink telemetry on one UDP socket, keep the fleet "
                    "table, fuse FIRE_REPORTs into one estimate per fire and track the mission "
                    "metrics; write a .tlog and a JSON summary. Start the simulator with "
                    "--gcs-out pointing at --listen, or give --vehicles to connect to each "
                    "vehicle port. See docs/gcs.md.")
    p.add_argument("--listen", type=host_port, default=("127.0.0.1", 14550), metavar="HOST:PORT",
                   help="UDP address to receive telemetry on (default 127.0.0.1:14550; port 0 "
                        "picks a free one)")
    p.add_argument("--vehicles", type=non_negative_int, default=0, metavar="N",
                   help="also connect to vehicles 0..N-1 on BASE-PORT+i by sending them "
                        "HEARTBEATs (for a simulator started without --gcs-out)")
    p.add_argument("--base-port", type=port, default=DEFAULT_BASE_PORT, metavar="P",
                   help=f"UDP port of vehicle 0 for --vehicles (default {DEFAULT_BASE_PORT})")
    p.add_argument("--host", default="127.0.0.1", help="vehicles' host for --vehicles")
    p.add_argument("--scenario", type=Path, default=None,
                   help="scenario TOML: fire count and initial sizes (FER), model constants; "
                        "without it FER uses the first-seen fire sizes")
    p.add_argument("--summary", type=Path, default=None, metavar="FILE",
                   help="write the JSON summary here at the end")
    p.add_argument("--tlog", type=Path, default=None, metavar="FILE",
                   help="write every received frame to this .tlog")
    p.add_argument("--duration", type=positive, default=None, metavar="SECONDS",
                   help="stop after this many wall seconds (default: until interrupted)")
    p.add_argument("--until-complete", action="store_true",
                   help="stop once every fire is out (the mission completed)")
    p.add_argument("--every", type=positive, default=2.0, metavar="SECONDS",
                   help="print the table every SECONDS (default 2)")
    p.add_argument("--rows", type=count, default=20, help="vehicle rows in the table (default 20)")
    p.add_argument("--quiet", action="store_true", help="print no periodic table")
    add_signing_options(p)                      # MAVLink 2 signing (docs/reliability.md)
    p.add_argument("--web", type=host_port, default=None, metavar="HOST:PORT",
                   help="also serve the live web view on this TCP address, e.g. 127.0.0.1:8080 "
                        "(port 0 picks a free one; see gcs/web.py)")
    p.set_defaults(func=main)
    return p


def main(args, stop: threading.Event | None = None) -> int:
    from gcs.station import GroundStation

    if not 0 <= args.vehicles <= MAX_VEHICLES:
        return fail("gcs", f"--vehicles must be in 0..{MAX_VEHICLES}")
    if args.vehicles and not 0 < args.base_port <= 65536 - args.vehicles:
        return fail("gcs", "--base-port leaves no room for every vehicle's port")
    try:
        key = signing_key_of(args)
    except ValueError as exc:
        return fail("gcs", exc)
    scenario = None
    if args.scenario is not None:
        from vehicle_sim.scenario import ScenarioError, load_scenario
        try:
            scenario = load_scenario(args.scenario)
        except ScenarioError as exc:
            return fail("gcs", exc)
    targets = [(args.host, args.base_port + i) for i in range(args.vehicles)]
    try:
        gs = GroundStation(args.listen, targets, scenario=scenario, tlog_path=args.tlog)
        gs.link.enable_signing(key)
    except OSError as exc:
        return fail("gcs", f"cannot listen on {args.listen[0]}:{args.listen[1]}: {exc}", 1)

    web = None
    if getattr(args, "web", None) is not None:
        from gcs.web import WebView
        try:
            web = WebView(gs, args.web).start()
        except OSError as exc:
            gs.close()
            return fail("gcs", f"cannot serve the web view on {args.web[0]}:{args.web[1]}: {exc}", 1)

    stop = stop if stop is not None else threading.Event()
    restore = catch_stop_signals(stop.set)

    host, port = gs.address
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    print(f"swarmfire gcs: listening on udp {host}:{port}"
          + (f", connecting to {len(targets)} vehicle(s) on {args.host}:{args.base_port}+i"
             if targets else "")
          + (f", tlog {args.tlog}" if args.tlog else "")
          + (f", web view {web.url}" if web is not None else ""), flush=True)
    t0 = time.monotonic()
    next_print = t0 + args.every
    try:
        while not stop.is_set():
            now = time.monotonic()
            if args.duration is not None and now - t0 >= args.duration:
                break
            gs.poll(0.05)
            now = time.monotonic()
            if web is not None:
                web.publish(now)
            if now >= next_print:
                next_print = now + args.every
                say(gs.table(now, max_rows=args.rows))
            if args.until_complete and gs.metrics(now)["completed"]:
                break
    except KeyboardInterrupt:
        pass
    finally:
        restore()
        if web is not None:
            web.close()
        gs.close()
        summary = gs.summary()
        if args.summary is not None:
            args.summary.parent.mkdir(parents=True, exist_ok=True)
            tmp = args.summary.with_suffix(args.summary.suffix + ".tmp")
            tmp.write_text(json.dumps(summary, indent=2), encoding="utf-8")
            tmp.replace(args.summary)
        if not args.quiet:
            print(gs.table(max_rows=args.rows), flush=True)
        m = summary["metrics"]
        print(f"swarmfire gcs: stopped; {m['vehicles']} vehicle(s) seen, {gs.messages} messages, "
              f"{gs.link.bad} bad frames {gs.link.bad_kinds() or ''}; fires detected {m['fires_detected']}, out {m['fires_out']}; "
              f"FER {m['fer']} ({m['fer_basis']})"
              + (f"; summary {args.summary}" if args.summary else ""), flush=True)
    return 0
