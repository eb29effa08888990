"""``swarmfire scenario upgrade FILE [-o OUT]``: a scenario file of an older schema written in the
current one, its comments kept (vehicle_sim/scenario/upgrade.py says what each schema added)."""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

__all__ = ["add_parser"]


def add_parser(sub) -> None:
    p = sub.add_parser("scenario", help="scenario files: upgrade one of an older schema",
                       description="Scenario files.  'upgrade' writes a file of an older schema "
                                   "(or with no [scenario] schema) in the current schema: every "
                                   "key its release did not have is added with the value that "
                                   "flies that release's missions, each with its reason as a "
                                   "comment; the file's own comments are kept.")
    tasks = p.add_subparsers(dest="task", metavar="TASK", required=True)
    up = tasks.add_parser("upgrade", help="write FILE in the current schema")
    up.add_argument("file", help="scenario TOML to upgrade")
    up.add_argument("-o", "--output", default=None,
                    help="where to write it ('-': standard output; default: FILE itself)")
    up.set_defaults(func=_cmd_upgrade)


def _cmd_upgrade(args) -> int:
    from vehicle_sim.scenario import ScenarioError
    from vehicle_sim.scenario.load import loads_scenario
    from vehicle_sim.scenario.upgrade import CURRENT_SCHEMA, ScenarioUpgradeNotice, upgrade_text
    src = Path(args.file)
    try:
        text = src.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{src}: cannot read scenario file ({exc.strerror or exc})") from None
    new, filled, schema = upgrade_text(text, str(src))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ScenarioUpgradeNotice)   # the result loads without one
        loads_scenario(new, str(src) + " (upgraded)")
    out = args.output or str(src)
    if out == "-":
        sys.stdout.write(new)
    else:
        Path(out).write_text(new, encoding="utf-8")
    was = "no schema" if schema is None else f"schema {schema}"
    keys = ", ".join(f"{e.table}.{e.key}" for e in filled) or "no keys"
    print(f"swarmfire: {src} ({was}) -> {'stdout' if out == '-' else out} "
          f"(schema {CURRENT_SCHEMA}): filled {keys}", file=sys.stderr)
    return 0
