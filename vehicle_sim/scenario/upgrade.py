"""Scenario files of older releases: the schema version and the keys each release added.

``[scenario] schema`` numbers the scenario format (docs/parameters.md, "Scenario files and their
schema"): schema 1, the first reading (sessions 1-3, up to commit 56adc40, no schema key); schema 2,
the second reading (sessions 4-5, up to commit 6e4708e; its optional tables mean "off" when absent,
so they need no filling); schema 3, this release (``schema`` itself, the optional ``reproduces``,
``merging.repulsion``).  A file of an older schema, or without the key, loads with each key its
release lacked filled in with the value that flies that release's missions (``LEGACY``, each value
read from that release's code), and one notice naming them; ``swarmfire scenario upgrade FILE``
writes the file in the current schema, comments kept.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

from vehicle_sim.scenario.schema import ScenarioError

__all__ = ["CURRENT_SCHEMA", "LEGACY", "Legacy", "ScenarioUpgradeNotice", "declared_schema",
           "fill_legacy", "notice", "upgrade_text"]

CURRENT_SCHEMA = 3


@dataclass(frozen=True)
class Legacy:
    """One key a release added: files of an older schema get ``value``, the older behaviour."""
    schema: int       # the first schema whose files carry the key
    table: str
    key: str
    value: Any
    why: str
    required: bool = False   # schema 2 could not load without it (the others had defaults)


_NO_ENV = "schema 1 had no RL environment: schema 2's weight, no mission reads it"
LEGACY: tuple[Legacy, ...] = (
    Legacy(2, "quench", "model", "coupled",
           "schema 1's fire kept spreading at R under the spray", True),
    Legacy(2, "search", "brownian_leg", "signed",
           "schema 1 drew eq 17's Brownian leg l ~ N(0, 1) with its sign", True),
    Legacy(2, "swarm", "member_waypoints", "swarm",
           "schema 1 replanned the whole swarm when any member reached its waypoint", True),
    Legacy(2, "baselines", "oms_variant", "chemotaxis",
           "schema 1's OMS levelled on the temperature detector"),
    Legacy(2, "baselines", "dfc_rules", "none", "schema 1's DFC was the spacing law alone"),
    Legacy(2, "baselines", "dfc_footprint_m2", 1256.6,
           "read only with dfc_rules = \"oms\"; schema 2's A_fp, pi (20 m)^2"),
    Legacy(2, "objective", "w1", 1.0, _NO_ENV),
    Legacy(2, "objective", "w2", 1.0, _NO_ENV),
    Legacy(2, "objective", "w3_m2_per_s", 100.0, _NO_ENV),
    Legacy(3, "merging", "repulsion", "on",
           "schemas 1 and 2 always repelled (Algorithm 1's global regulative repulsion)"),
)


class ScenarioUpgradeNotice(UserWarning):
    """A scenario file of an older schema was read with keys filled in (one per file)."""


def declared_schema(data: dict[str, Any], source: str) -> int | None:
    """``[scenario] schema`` of a file, None when it has none; an error for a bad or newer one."""
    table = data.get("scenario")
    if not isinstance(table, dict) or "schema" not in table:
        return None
    value = table["schema"]
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ScenarioError(f"{source}: [scenario] schema: expected an integer from 1 to "
                            f"{CURRENT_SCHEMA}, got {value!r}")
    if value > CURRENT_SCHEMA:
        raise ScenarioError(f"{source}: [scenario] schema: {value} is newer than this swarmfire "
                            f"reads (schema {CURRENT_SCHEMA}); upgrade swarmfire")
    return value


def _missing(data: dict[str, Any], schema: int | None) -> list[Legacy]:
    """The ``LEGACY`` keys a file of ``schema`` (None: before the key existed) lacks."""
    older = 1 if schema is None else schema
    return [e for e in LEGACY if e.schema > older
            and not (isinstance(data.get(e.table), dict) and e.key in data[e.table])]


def fill_legacy(data: dict[str, Any], source: str) -> tuple[dict[str, Any], str | None]:
    """``data`` in the current schema (a copy when anything changes) and the notice to give, or
    ``(data, None)`` for a file already in the current schema."""
    schema = declared_schema(data, source)
    if schema == CURRENT_SCHEMA:
        return data, None
    filled = _missing(data, schema)
    out = copy.deepcopy(data)
    for entry in filled:
        table = out.setdefault(entry.table, {})
        if isinstance(table, dict):
            table[entry.key] = entry.value
    if isinstance(out.setdefault("scenario", {}), dict):
        out["scenario"]["schema"] = CURRENT_SCHEMA
    return out, notice(source, schema, filled)


def _literal(value: Any) -> str:
    return f'"{value}"' if isinstance(value, str) else repr(value)


def notice(source: str, schema: int | None, filled: list[Legacy]) -> str:
    """The one notice for a file read from an older schema."""
    if schema is None:             # a key schema 2 required is missing: a schema 1 file
        era = (f"no [scenario] schema (a file from before schema {CURRENT_SCHEMA}; read as "
               f"schema {1 if any(e.required for e in filled) else 2})")
    else:
        era = f"[scenario] schema = {schema}"
    what = ("; ".join(f"[{e.table}] {e.key} = {_literal(e.value)} ({e.why})" for e in filled)
            if filled else "nothing to fill")
    return (f"{source}: {era}: filled as its release flew it: {what}. "
            f"'swarmfire scenario upgrade {source}' writes it as schema {CURRENT_SCHEMA}")


def upgrade_text(text: str, source: str) -> tuple[str, list[Legacy], int | None]:
    """The file's TOML text in the current schema, its comments and layout kept (tomlkit): each
    filled key is appended to its table with its reason as a comment, ``[scenario] schema`` set.
    Returns ``(text, filled keys, the file's schema)``."""
    import tomlkit
    doc = tomlkit.parse(_with_scenario_table(text))
    schema = declared_schema(doc.unwrap(), source)
    filled = [] if schema == CURRENT_SCHEMA else _missing(doc.unwrap(), schema)
    for entry in filled:
        if entry.table not in doc:
            doc.add(tomlkit.nl())
            doc.add(entry.table, tomlkit.table())
        item = tomlkit.item(entry.value)
        item.comment(f"filled by the schema {CURRENT_SCHEMA} upgrade: {entry.why}")
        doc[entry.table].add(entry.key, item)
    head = doc["scenario"]
    if "schema" in head:
        head["schema"] = CURRENT_SCHEMA
    else:
        item = tomlkit.item(CURRENT_SCHEMA)
        item.comment("scenario file format (vehicle_sim/scenario/upgrade.py)")
        head.add("schema", item)
    return tomlkit.dumps(doc), filled, schema


def _with_scenario_table(text: str) -> str:
    """``text`` with an empty ``[scenario]`` table after its opening comments, if it has none."""
    import tomllib
    if "scenario" in tomllib.loads(text):
        return text
    lines = text.splitlines(keepends=True)
    head = 0
    while head < len(lines) and (not lines[head].strip() or lines[head].lstrip().startswith("#")):
        head += 1
    return "".join(lines[:head]) + "[scenario]\n\n" + "".join(lines[head:])
