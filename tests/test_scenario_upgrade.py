"""Scenario files that survive upgrades (vehicle_sim/scenario/upgrade.py, keys.py): a file of the
previous release loads with one notice, flies that release's missions bit for bit and upgrades
with its comments; an unknown or misspelt key is an error naming the nearest known one.

tests/data/paper_56adc40.toml is ``git show 56adc40:mission/scenarios/paper.toml``, byte for byte:
the paper scenario of the first reading's release (sessions 1-3, schema 1, no schema key).
tests/data/first_reading_missions.json was written by that release's code (test_readings.py)."""
import csv
import hashlib
import json
import tomllib
import warnings
from pathlib import Path

import pytest

from mission.cli.main import main
from mission.link.runner import REPULSION_KEYS, run_mission
from vehicle_sim.scenario import ScenarioError, load_scenario
from vehicle_sim.scenario.keys import KNOWN
from vehicle_sim.scenario.upgrade import (CURRENT_SCHEMA, LEGACY, ScenarioUpgradeNotice,
                                          declared_schema, upgrade_text)

from conftest import DATA

OLD = DATA / "paper_56adc40.toml"
ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "mission" / "scenarios").glob("*.toml")) + sorted(DATA.glob("*.toml"))
T3 = [3, 2, 2, 2, 2, 2, 2]


def _load_with_notices(path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scn = load_scenario(path)
    return scn, [w for w in caught if issubclass(w.category, ScenarioUpgradeNotice)]


@pytest.fixture(scope="module")
def old():
    return _load_with_notices(OLD)


def test_previous_release_file_loads_with_one_notice_naming_each_key_and_value(old):
    scn, notices = old
    assert len(notices) == 1
    text = str(notices[0].message)
    assert "no [scenario] schema" in text and "read as schema 1" in text
    for e in LEGACY:                   # every key the release lacked, with the value used
        value = f'"{e.value}"' if isinstance(e.value, str) else repr(e.value)
        assert f"[{e.table}] {e.key} = {value}" in text
        assert scn.data[e.table][e.key] == e.value
    assert "swarmfire scenario upgrade" in text
    # the values are the first reading's, as paper_first_reading.toml states them
    first = load_scenario(ROOT / "mission" / "scenarios" / "paper_first_reading.toml")
    strip = lambda d: {k: v for k, v in d.items() if k != "scenario"}     # noqa: E731
    assert strip(scn.data) == strip(first.data)


@pytest.mark.parametrize("method,seed", [("MSCIDC", 1), ("OMS-DFC", 1), ("Uniform-DFC", 1)])
def test_previous_release_file_flies_that_releases_missions_bit_for_bit(old, method, seed):
    """The whole mission record hashes as the old release's code wrote it (MSCIDC's entries as
    re-recorded by issue 22's repulsion fix, which changed MSCIDC's missions in every reading:
    tests/test_readings.py)."""
    expected = json.loads((DATA / "first_reading_missions.json").read_text())[f"{method}/{seed}"]
    r = run_mission(old[0], method, T3 if method == "MSCIDC" else None, seed, record=True,
                    record_every_s=60.0)
    d = r.to_dict()
    assert d.pop("dfc_buffer_s", 0.0) == 0.0         # a field added since (DFC rule 2), 0 here
    for k in REPULSION_KEYS:                          # MSCIDC's repulsion counts (issue 22), since
        d.pop(k, None)
    assert hashlib.sha256(json.dumps(d).encode()).hexdigest() == expected["sha256"]


def test_previous_release_file_flies_the_first_reading_archive(old):
    """Rows of docs/data/paper-100-runs.csv (the first reading's 100-run experiment) re-flown."""
    rows = list(csv.DictReader((ROOT / "docs" / "data" / "paper-100-runs.csv").open()))
    pick = [r for r in rows if r["run"] == "3" and (r["method"] == "Levy-DFC" or
                                                     r["swarm_sizes"] == "5-5-5")]
    assert len(pick) == 2
    for r in pick:
        swarms = [int(x) for x in r["swarm_sizes"].split("-")] if r["method"] == "MSCIDC" else None
        res = run_mission(old[0], r["method"], swarms, int(r["seed"]))
        assert (repr(res.fer), repr(res.mission_time_s), repr(res.sim_time_s)) == (
            r["fer"], r["mission_time_s"], r["sim_time_s"])


def test_upgrade_writes_the_current_schema_with_the_files_comments(tmp_path, old, capsys):
    out = tmp_path / "paper.toml"
    assert main(["scenario", "upgrade", str(OLD), "-o", str(out)]) == 0
    assert "filled quench.model" in capsys.readouterr().err
    text, new = OLD.read_text(), out.read_text()
    comments = [line[line.index("#"):] for line in text.splitlines() if "#" in line]
    assert comments and all(c in new for c in comments)            # every comment kept
    data = tomllib.loads(new)
    assert declared_schema(data, str(out)) == CURRENT_SCHEMA
    upgraded, notices = _load_with_notices(out)
    assert notices == []                                           # no notice any more
    assert upgraded.data == old[0].data                            # the same scenario
    for e in LEGACY:                                               # each fill says why
        assert e.why in new
    # upgrading again changes nothing; neither does upgrading a current file
    assert upgrade_text(new, str(out))[0] == new
    paper = (ROOT / "mission" / "scenarios" / "paper.toml").read_text()
    assert upgrade_text(paper, "paper.toml")[0] == paper


def test_upgrade_in_place_and_a_file_without_a_scenario_table(tmp_path):
    text = OLD.read_text()
    head, rest = text.split("[scenario]", 1)
    body = rest.split("\n[area]", 1)[1]
    path = tmp_path / "bare.toml"
    path.write_text(head + "[area]" + body)                         # no [scenario] at all
    assert main(["scenario", "upgrade", str(path)]) == 0
    data = tomllib.loads(path.read_text())
    assert data["scenario"]["schema"] == CURRENT_SCHEMA
    assert path.read_text().startswith(head.rstrip("\n"))          # opening comments first
    scn, notices = _load_with_notices(path)
    assert notices == [] and scn.data["quench"]["model"] == "coupled"


def test_every_shipped_scenario_is_at_the_current_schema():
    shipped = [p for p in SHIPPED if p != OLD]
    assert len(shipped) >= 11
    for p in shipped:
        assert declared_schema(tomllib.loads(p.read_text()), str(p)) == CURRENT_SCHEMA, p
        assert _load_with_notices(p)[1] == []


@pytest.mark.parametrize("overrides,match", [
    ({"quench": {"modle": "paper"}}, r"\[quench\] modle: unknown key \(did you mean 'model'\?\)"),
    ({"fleet": {"baseline_strat": "swarm_sites"}},
     r"\[fleet\] baseline_strat: unknown key \(did you mean 'baseline_start'\?\)"),
    ({"quenhc": {"model": "paper"}}, r"\[quenhc\]: unknown table \(did you mean 'quench'\?\)"),
    ({"search": {"zzz": 1}}, r"\[search\] zzz: unknown key \(known: brownian_leg, "),
    ({"scenario": {"shcema": 3}}, r"did you mean 'schema'"),
])
def test_unknown_or_misspelt_key_is_an_error_naming_the_nearest(paper, overrides, match):
    with pytest.raises(ScenarioError, match=match):
        paper.with_overrides(overrides)


def test_misspelt_key_in_an_array_of_tables_and_in_a_file(tmp_path):
    text = (DATA / "resources_small.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("refill_rate_kg_per_s", "refil_rate_kg_per_s", 1))
    with pytest.raises(ScenarioError, match=r"\[water.sources #1\] refil_rate_kg_per_s: unknown "
                                            r"key \(did you mean 'refill_rate_kg_per_s'\?\)"):
        load_scenario(bad)
    bad.write_text(OLD.read_text().replace("a_m = 300.0", "a_n = 300.0"))     # a schema 1 file too
    with pytest.raises(ScenarioError, match=r"\[fires #1\] a_n: unknown key \(did you mean 'a_m'"):
        _load_with_notices(bad)


@pytest.mark.parametrize("value,match", [(4, "newer than this swarmfire"), ("3", "an integer"),
                                         (0, "an integer"), (True, "an integer")])
def test_bad_or_newer_schema_is_refused(tmp_path, value, match):
    path = tmp_path / "s.toml"
    path.write_text(OLD.read_text().replace('name = "paper"\n', f"name = \"paper\"\nschema = "
                                            f"{json.dumps(value).lower()}\n"))
    with pytest.raises(ScenarioError, match=r"\[scenario\] schema: .*" + match):
        load_scenario(path)


def test_an_explicit_older_schema_is_filled_too(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(OLD.read_text().replace('name = "paper"\n', 'name = "paper"\nschema = 1\n'))
    scn, notices = _load_with_notices(path)
    assert len(notices) == 1 and "[scenario] schema = 1" in str(notices[0].message)
    assert scn.data["swarm"]["member_waypoints"] == "swarm"


def test_the_legacy_table_names_known_keys_only():
    for e in LEGACY:
        assert e.key in KNOWN[e.table] and 1 < e.schema <= CURRENT_SCHEMA


def test_a_key_the_code_reads_must_be_known(paper):
    with pytest.raises(ScenarioError, match="missing from vehicle_sim/scenario/keys.py"):
        paper.section("quench").float("not_a_key")
