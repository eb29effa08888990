"""swarmfire: the command line (``swarmfire --help`` lists the subcommands, README "What you
get" says what each gives).  Every subcommand takes ``--scenario FILE`` (default: the paper's
scenario shipped with the package); sim, sense, mission, gcs, sitl, new-planner and scenario
add their parsers from their own modules.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from mission.cli.args import METHOD_HELP, add_options, parse_method, parse_methods
from vehicle_sim.cli.args import count, fail, non_negative, positive

__all__ = ["main", "build_parser"]


def _parser(sub, name: str, func, help: str, description: str):
    p = sub.add_parser(name, help=help, description=description)
    p.set_defaults(func=func)
    return p


def _add_run(sub) -> None:
    p = _parser(sub, "run", _cmd_run, "fly one mission in-process and print its metrics",
                "Fly one mission in-process (no sockets) and print detection time, mission time, "
                "FER, burnt area and per-fire times.")
    add_options(p, "method", "swarms", "seed", "scenario", "time-cap",
                swarms="swarm sizes for MSCIDC, e.g. 3,2,2,2,2,2,2 (default: the scenario's "
                       "table3_swarms); baselines fly the same number of UAVs on their own",
                scenario="scenario TOML (default: the paper's)",
                time_cap="stop after this many simulated seconds")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--engine", default="compiled", choices=("compiled", "python"),
                   help="compiled loop (default); or the per-tick loop (the planner's step, as "
                        "the other links fly it; the same world and mission either way)")


def _cmd_run(args) -> int:
    from mission.link.runner import run_mission
    from vehicle_sim.scenario import load_scenario
    res = run_mission(load_scenario(args.scenario), args.method, args.swarms, args.seed,
                      time_cap_s=args.time_cap, engine=args.engine)
    if args.json:
        print(json.dumps(res.to_dict(), indent=2))
        return 0 if res.completed else 3
    def m(x):
        return "not reached" if x is None else f"{x:8.1f} s ({x / 60:6.2f} min)"
    print(f"method {res.method}  swarms {res.swarm_sizes}  seed {res.seed}  "
          f"{'completed' if res.completed else 'NOT completed (time cap)'}")
    print(f"  detection time  {m(res.detection_time_s)}")
    print(f"  mission time    {m(res.mission_time_s)}")
    print(f"  FER             {res.fer:.3f}")
    print(f"  burnt area      {res.burnt_area_m2 / 1e6:.4f} km^2 (initial {res.initial_area_m2 / 1e6:.4f} km^2)")
    if res.repulsions is not None:      # MSCIDC's global regulative repulsion (Sec. III-B)
        print(f"  repulsions      {res.repulsions} begun, {res.repulsion_legs} legs flown to their "
              f"waypoint, {res.repulsion_time_s:.0f} swarm-s repelled")
    def short(x):
        return "-" if x is None else f"{x:.0f} s"
    print("  fire  centre (m)         initial (m^2)   detected        out   burnt (m^2)")
    for f in res.fires:
        print(f"  {f.index + 1:4d}  ({f.centre_m[0]:6.0f}, {f.centre_m[1]:6.0f})  {f.initial_area_m2:12.0f}"
              f"  {short(f.detection_time_s):>9s}  {short(f.extinction_time_s):>9s}  {f.burnt_area_m2:12.0f}")
    if res.resources_on:
        _print_resources(res)
    return 0 if res.completed else 3


DOCKED_NAMES = ("free", "refilling", "swapping", "failsafe", "down")


def _print_resources(res) -> None:
    """Issue 14's totals and the per-vehicle table (only when the scenario has resources)."""
    print(f"  refills {res.refills}  swaps {res.swaps}  lost to failsafe {res.lost_to_failsafe}")
    print("  uav  refills  swaps  failsafes  water (kg)  battery  at the end")
    for v in res.vehicles:
        water = "-" if v["water_kg"] is None else f"{v['water_kg']:.1f}"
        batt = "-" if v["battery_frac"] is None else f"{100 * v['battery_frac']:.0f} %"
        print(f"  {v['vehicle']:3d}  {v['refills']:7d}  {v['swaps']:5d}  {v['failsafes']:9d}"
              f"  {water:>10s}  {batt:>7s}  {DOCKED_NAMES[v['docked']]}")


def _add_experiment(sub) -> None:
    p = _parser(sub, "experiment", _cmd_experiment, "the paper's Monte-Carlo (Tables II and III)",
                "Run the Monte-Carlo of Tables II and III, print them beside the paper's values, "
                "and write DIR/runs.csv and DIR/summary.json. An interrupted experiment resumes "
                "where it stopped.")
    p.add_argument("--runs", type=count, default=100, help="missions per configuration (paper: 100)")
    add_options(p, "seed")
    p.add_argument("--out", default="results", help="output directory (default: results)")
    add_options(p, "scenario", "workers", "quiet", workers="worker processes (default: all cores)")
    p.add_argument("--methods", type=parse_methods, default="paper", metavar="M1,M2,...",
                   help="the Table III methods: 'paper' (default) is the paper's five; add a "
                        "plug-in as an extra row, e.g. paper,examples.lawnmower:Lawnmower "
                        "(docs/planners.md). Table II is always MSCIDC's splits")
    p.add_argument("--scheduler", default=os.environ.get("SWARMFIRE_SCHEDULER") or None,
                   metavar="tcp://HOST:8786",
                   help="run the missions on this existing Dask cluster (default: the "
                        "SWARMFIRE_SCHEDULER environment variable, else local worker processes; "
                        "see docs/scale-out.md)")


def _cmd_experiment(args) -> int:
    from mission.lab.experiment import format_tables, run_experiment
    summary = run_experiment(args.out, runs=args.runs, seed=args.seed, scenario_path=args.scenario,
                             workers=args.workers, progress=not args.quiet,
                             scheduler=args.scheduler, methods=args.methods)
    print(format_tables(summary))
    print(f"\nper-run results: {args.out}/runs.csv   summary: {args.out}/summary.json")
    if summary["failed"]:
        print(f"{len(summary['failed'])} mission(s) failed: {args.out}/failures.csv", file=sys.stderr)
        return 4
    return 0


def _add_sweep(sub) -> None:
    p = _parser(sub, "sweep", _cmd_sweep,
                "sensitivity sweep of one scenario parameter over all methods",
                "Fly the same seeds with one scenario parameter varied, for every method named, "
                "and print the means per value.")
    p.add_argument("--set", required=True, metavar="TABLE.KEY=V1,V2,...",
                   help="e.g. quench.water_rate_kg_per_s=1.0,1.85,2.5")
    p.add_argument("--methods", default="MSCIDC,OMS-DFC", type=parse_methods,
                   help="comma-separated methods, built-in or plug-in (module:Class or a "
                        "registered name; 'paper' = the five built-ins; default MSCIDC,OMS-DFC)")
    p.add_argument("--runs", type=count, default=20)
    add_options(p, "seed")
    p.add_argument("--out", default="results/sweeps")
    add_options(p, "scenario", "workers", "quiet")


def _cmd_sweep(args) -> int:
    from mission.lab.sweep import format_sweep, run_sweep
    try:
        rows = run_sweep(args.set, args.methods, args.runs, args.seed, args.out, args.scenario,
                         args.workers, progress=not args.quiet)
    except ValueError as exc:
        return fail("sweep", exc)
    print(format_sweep(rows))
    return 0


def _add_calibrate(sub) -> None:
    from mission.lab.calibrate import CONSTANTS, DEFAULT_FIT
    p = _parser(sub, "calibrate", _cmd_calibrate,
                "fit the unknown world constants to Table III's random-walk rows",
                f"Fit the method-neutral world constants (by default {', '.join(DEFAULT_FIT)}) "
                "to the Uniform-, Normal- and Levy-DFC rows of Table III with common random "
                "numbers and optuna's seeded TPE sampler; then predict MSCIDC's and OMS-DFC's "
                "rows (and Table II) from the near-best fits, re-measure the best fit, and write "
                "the fitted scenario and DIR/report.md + DIR/report.json.  An interrupted "
                "calibration resumes with --resume.")
    add_options(p, "scenario", scenario="base scenario TOML (default: the paper's)")
    p.add_argument("--runs", type=count, default=30, help="missions per method per trial (default 30)")
    p.add_argument("--trials", type=count, default=24,
                   help="optimizer trials (default 24: with 30 runs, under 30 min on 2 shared cores)")
    p.add_argument("--out", default="results/calibrate", help="output directory (study, CSVs, report)")
    add_options(p, "seed", "workers", seed="experiment seed (mission seeds) and sampler seed",
                workers="worker processes (default: all cores)")
    p.add_argument("--resume", action="store_true", help="continue the calibration in --out")
    p.add_argument("--fit", default=",".join(DEFAULT_FIT),
                   help=f"comma-separated constants to fit, of: {', '.join(CONSTANTS)}")
    p.add_argument("--bounds", action="append", default=[], metavar="TABLE.KEY=LO:HI",
                   help="other bounds for a fitted constant (repeatable; default: the documented ones)")
    p.add_argument("--near-best", type=count, default=5, help="fits that predict MSCIDC/OMS-DFC (default 5)")
    p.add_argument("--remeasure-runs", type=count, default=100,
                   help="re-fly the best fit at this many runs (0: skip; default 100)")
    p.add_argument("--no-table2", action="store_true", help="predict Table III's rows only")
    p.add_argument("--sensitivity", action="store_true",
                   help="also the one-at-a-time check of every candidate at its bounds")
    add_options(p, "time-cap", time_cap="simulated-seconds cap per mission")
    p.add_argument("--scenario-out", default=None,
                   help="fitted scenario file (default: DIR/<scenario>_calibrated.toml)")
    add_options(p, "quiet", quiet="no progress bars")


def _cmd_calibrate(args) -> int:
    from mission.lab.calibrate import CalibrationError, format_report, run_calibration
    from vehicle_sim.scenario import ScenarioError
    try:
        bounds = {}
        for b in args.bounds:
            try:
                name, rng = b.split("=", 1)
                lo, hi = rng.split(":", 1)
                bounds[name.strip()] = (float(lo), float(hi))
            except ValueError:
                raise CalibrationError(f"--bounds: expected TABLE.KEY=LO:HI, got {b!r}") from None
        rep = run_calibration(args.out, args.scenario, runs=args.runs, trials=args.trials,
                              seed=args.seed, workers=args.workers, resume=args.resume,
                              fit=tuple(x.strip() for x in args.fit.split(",") if x.strip()),
                              time_cap_s=args.time_cap, near_best=args.near_best,
                              remeasure_runs=args.remeasure_runs, table2=not args.no_table2,
                              sensitivity=args.sensitivity, scenario_out=args.scenario_out,
                              bounds=bounds, progress=not args.quiet)
    except (CalibrationError, ScenarioError) as exc:
        return fail("calibrate", exc)
    print(format_report(rep))
    print(f"report: {args.out}/report.md   fitted scenario: {rep['scenario_out']}")
    return 0


def _add_ablation(sub) -> None:
    p = _parser(sub, "ablation", _cmd_ablation, "named variants of a base scenario (each a set "
                "of overrides), same seeds, for a list of methods",
                "Fly each variant (base scenario + overrides) with the experiment's seeds and "
                "print one table (means ± standard errors over completed missions); writes "
                "OUT/ablation.csv. Default variants: issue 12's departures, each alone on the "
                "first reading.")
    p.add_argument("--base", default=None,
                   help="base scenario (default mission/scenarios/paper_first_reading.toml)")
    p.add_argument("--variant", action="append", default=None,
                   metavar="NAME=TABLE.KEY=VALUE[;TABLE.KEY=VALUE...]",
                   help="a variant; repeat for more (replaces the default list)")
    p.add_argument("--only", default=None,
                   help="comma-separated names of the default variants to fly")
    p.add_argument("--methods", default="MSCIDC,OMS-DFC")
    p.add_argument("--runs", type=count, default=100)
    add_options(p, "seed")
    p.add_argument("--out", default="results/ablation")
    add_options(p, "workers")
    p.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    add_options(p, "quiet")


def _cmd_ablation(args) -> int:
    from mission.lab.ablation import ISSUE12_VARIANTS, format_ablation, parse_variant, run_ablation
    from mission.planner.factory import METHODS
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS]
    if bad:
        return fail("ablation", f"unknown method(s) {bad}; expected {', '.join(METHODS)}")
    try:
        if args.variant:
            variants = dict(parse_variant(v) for v in args.variant)
        else:
            variants = dict(ISSUE12_VARIANTS)
            if args.only:
                names = [n.strip() for n in args.only.split(",")]
                missing = [n for n in names if n not in variants]
                if missing:
                    raise ValueError(f"--only: unknown variant(s) {missing}; "
                                     f"expected some of {list(variants)}")
                variants = {n: variants[n] for n in names}
        rows = run_ablation(variants, methods, args.runs, args.seed, args.out, args.base,
                            args.workers, progress=not args.quiet)
    except ValueError as exc:
        return fail("ablation", exc)
    print(format_ablation(rows, markdown=args.markdown))
    print(f"\nper-mission results: {args.out}/ablation.csv")
    return 0


def _add_figures(sub) -> None:
    p = _parser(sub, "figures", _cmd_figures, "draw the paper's figures (6, 9-13) from our runs",
                "Draw Figs 6, 9, 10, 11, 12 (re-flying the seeds they need) and Fig 13 (box plots "
                "from an experiment's runs.csv) as PNG.")
    p.add_argument("--runs-csv", default=None, help="an experiment's runs.csv for Fig 13")
    p.add_argument("--out", default="results/figures")
    add_options(p, "seed", seed="experiment seed (run 0 is drawn)")
    p.add_argument("--mc-runs", type=count, default=20, help="runs for the Monte-Carlo mean curves")
    p.add_argument("--method", default="OMS-DFC", type=parse_method,
                   help="the method Fig 12 draws beside MSCIDC (default OMS-DFC, as the paper); "
                        + METHOD_HELP + ". Fig 13 has every method of --runs-csv")
    add_options(p, "scenario")


def _cmd_figures(args) -> int:
    from mission.lab.figures import draw_all
    from vehicle_sim.scenario import load_scenario
    for path in draw_all(load_scenario(args.scenario), args.runs_csv, args.out, args.seed, args.mc_runs,
                         method=args.method):
        print(path)
    return 0


def _add_report(sub) -> None:
    p = _parser(sub, "report", _cmd_report, "one self-contained HTML report of an experiment",
                "Write one HTML file (no external assets) for an experiment directory: the "
                "scenario and its parameters, Tables II and III beside the paper's, the figures "
                "(DIR/figures/*.png, drawn if missing) and runs.csv for download.")
    p.add_argument("--runs-dir", required=True, help="an experiment's --out directory")
    p.add_argument("--out", default=None, help="HTML file (default: RUNS_DIR/report.html)")
    p.add_argument("--scenario", default=None,
                   help="scenario TOML (default: the one named in RUNS_DIR/summary.json)")
    p.add_argument("--no-draw", action="store_true",
                   help="embed only the PNGs already in RUNS_DIR/figures; draw none")
    p.add_argument("--mc-runs", type=count, default=20, help="runs for the mean curves when drawing")
    p.add_argument("--claims", action="store_true",
                   help="judge the paper's claims first (swarmfire claims; RUNS_DIR/claims.md); "
                        "without it the report shows RUNS_DIR/claims.json if there is one")


def _cmd_report(args) -> int:
    from mission.lab.report import write_report
    try:
        path = write_report(args.runs_dir, args.out, scenario_path=args.scenario,
                            draw=not args.no_draw, mc_runs=args.mc_runs, claims=args.claims)
    except FileNotFoundError as exc:
        return fail("report", exc)
    print(path)
    return 0


def _add_claims(sub) -> None:
    p = _parser(sub, "claims", _cmd_claims, "every measurable claim of the paper, with its verdict",
                "Judge the paper's claims on an experiment's runs.csv (re-flying MSCIDC's Table "
                "III seeds, with repulsion and merging each off, for what runs.csv lacks) and "
                "write the table (docs/claims.md). Repeat --runs-csv / --scenario for one column "
                "per reading.")
    p.add_argument("--runs-csv", action="append", required=True,
                   help="an experiment's runs.csv (repeatable)")
    p.add_argument("--scenario", action="append", default=None,
                   help="the scenario those runs flew, one per --runs-csv (default: the one "
                        "named in the summary.json beside runs.csv, else the paper's)")
    p.add_argument("--out", default=None, help="Markdown page (default: beside the first runs.csv, "
                                               "claims.md); its JSON goes beside it (.json)")


def _cmd_claims(args) -> int:
    from mission.lab.claims import run_claims
    scenarios = args.scenario or [None] * len(args.runs_csv)
    if len(scenarios) != len(args.runs_csv):
        return fail("claims", "give one --scenario per --runs-csv (or none)")
    out = Path(args.out) if args.out else Path(args.runs_csv[0]).parent / "claims.md"
    try:
        readings = run_claims(list(zip(args.runs_csv, scenarios)), out, out.with_suffix(".json"),
                              progress=lambda msg: print(msg, file=sys.stderr))
    except (OSError, ValueError) as exc:        # a missing file, runs of another scenario
        return fail("claims", exc)
    for r in readings:
        print(f"{r['name']}: " + ", ".join(f"{k} {sum(c['verdict'] == k for c in r['claims'])}"
                                           for k in ("holds", "partly", "fails")))
    print(f"claims: {out}")
    return 0


def _add_animate(sub) -> None:
    p = _parser(sub, "animate", _cmd_animate, "an animated GIF of one mission",
                "Fly one mission in-process and write it as an animated GIF: fires, vehicles "
                "coloured by swarm and marked by role, trails.")
    add_options(p, "method", "swarms", "seed")
    p.add_argument("--out", default="results/mission.gif", help="GIF file")
    p.add_argument("--every", type=positive, default=None, metavar="SECONDS",
                   help="simulated seconds between frames (default: the mission in about 120 frames)")
    p.add_argument("--fps", type=positive, default=10.0)
    p.add_argument("--trail", type=non_negative, default=300.0, metavar="SECONDS", help="trail length")
    p.add_argument("--dpi", type=count, default=80)
    add_options(p, "time-cap", "scenario")


def _cmd_animate(args) -> int:
    from mission.lab.animate import animate_mission
    from vehicle_sim.scenario import load_scenario
    path, n = animate_mission(load_scenario(args.scenario), args.method, args.seed, args.out,
                              swarm_sizes=args.swarms, every_s=args.every, fps=args.fps,
                              trail_s=args.trail, dpi=args.dpi, time_cap_s=args.time_cap)
    print(f"{path} ({n} frames)")
    return 0


def _add_export(sub) -> None:
    p = _parser(sub, "export", _cmd_export, "one mission as GeoJSON (detections, tracks) and CSV",
                "Fly one mission in-process and write DIR/detections.geojson, DIR/tracks.geojson "
                "(WGS-84 through the scenario's home position), DIR/metrics.csv (time series), "
                "DIR/mission.csv and DIR/fires.csv.")
    add_options(p, "method", "swarms", "seed")
    p.add_argument("--out", default="results/export", help="output directory")
    p.add_argument("--every", type=positive, default=5.0, metavar="SECONDS",
                   help="simulated seconds between track points and metric rows (default 5)")
    add_options(p, "time-cap", "scenario")


def _cmd_export(args) -> int:
    from mission.lab.export import export_mission
    from vehicle_sim.scenario import load_scenario
    for path in export_mission(load_scenario(args.scenario), args.method, args.seed, args.out,
                               swarm_sizes=args.swarms, every_s=args.every,
                               time_cap_s=args.time_cap):
        print(path)
    return 0


def _add_bench(sub) -> None:
    from mission.bench import BENCHMARKS
    p = _parser(sub, "bench", _cmd_bench,
                "run the benchmark suite (figures beside same-run baselines)",
                f"Benchmarks: {', '.join(BENCHMARKS)}. Each figure is printed beside a baseline "
                "measured in the same run.")
    p.add_argument("names", nargs="*", help="benchmarks to run (default: all)")
    p.add_argument("--json", default=None, help="also write the figures to this JSON file")
    p.add_argument("--quick", action="store_true", help="shorter runs (noisier figures)")
    add_options(p, "scenario")
    p.add_argument("--plot-dir", default=None, help="write the benchmarks' plots here (growth)")


def _cmd_bench(args) -> int:
    from mission.bench import run_benchmarks
    try:
        run_benchmarks(args.names, args.scenario, args.quick, args.json, args.plot_dir)
    except ValueError as exc:
        return fail("bench", exc)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="swarmfire",
        description="SITL-style simulator for multi-swarm UAV forest firefighting (MSCIDC, John et al.). "
                    "Start with 'swarmfire run' for one mission or 'swarmfire experiment --runs 10' "
                    "for a quick reproduction of the paper's tables.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for add in (_add_run, _add_experiment, _add_sweep, _add_calibrate, _add_ablation, _add_figures,
                _add_report, _add_claims, _add_animate, _add_export, _add_bench):
        add(sub)
    for mod in ("vehicle_sim.cli.sim", "vehicle_sim.cli.sense", "mission.cli.mission", "gcs.cli", "mission.cli.sitl",
                "mission.cli.new_planner", "mission.cli.scenario"):
        try:
            module = __import__(mod, fromlist=["add_parser"])
        except ModuleNotFoundError as exc:   # a subcommand not installed in this build
            if exc.name != mod:
                raise
            continue
        module.add_parser(sub)
    return p


PROFILE_ENV = "SWARMFIRE_PROFILE_DIR"


def _profiled(args):
    """``SWARMFIRE_PROFILE_DIR=DIR swarmfire ...``: the command runs under pyinstrument (pip extra
    ``profile``) and its profile goes to DIR/<command>-<pid>.txt; with ``swarmfire sitl`` every
    child process (sim, mission, gcs) writes its own, which is how docs/performance.md's SITL
    profiles were taken."""
    try:
        from pyinstrument import Profiler
    except ImportError as exc:
        raise SystemExit(f"swarmfire: {PROFILE_ENV} needs pyinstrument "
                         "(pip install -e '.[profile]')") from exc
    out = Path(os.environ[PROFILE_ENV])
    out.mkdir(parents=True, exist_ok=True)
    prof = Profiler(interval=0.001)
    prof.start()
    try:
        return args.func(args) or 0
    finally:
        prof.stop()
        name = getattr(args, "command", None) or args.func.__name__.removeprefix("_cmd_")
        (out / f"{name}-{os.getpid()}.txt").write_text(
            prof.output_text(unicode=False, color=False), encoding="utf-8")


def _show_notices() -> None:
    """A scenario file of an older schema: its one notice as a plain stderr line."""
    import warnings
    from vehicle_sim.scenario.upgrade import ScenarioUpgradeNotice
    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, ScenarioUpgradeNotice):
            print(f"swarmfire: notice: {message}", file=sys.stderr)
        else:
            shown(message, category, filename, lineno, file, line)
    warnings.showwarning = show


def main(argv: list[str] | None = None) -> int:
    from mission.planner.protocol import PlannerError
    from vehicle_sim.scenario import ScenarioError
    _show_notices()
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(_profiled(args) if os.environ.get(PROFILE_ENV) else args.func(args) or 0)
    except ScenarioError as exc:
        print(f"swarmfire: scenario error: {exc}", file=sys.stderr)
        return 2
    except PlannerError as exc:          # a plug-in refused at the seam (docs/planners.md)
        print(f"swarmfire: {exc}", file=sys.stderr)
        return 4
    except KeyboardInterrupt:
        print("swarmfire: interrupted; results written so far are kept", file=sys.stderr)
        return 130
    except BrokenPipeError:              # output piped into head & co.: not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
