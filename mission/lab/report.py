"""One self-contained HTML report per experiment (``swarmfire report --runs-dir DIR``; its parts:
docs/figures.md, "The report"): inline CSS, the figures as base64 PNG ``data:`` images, runs.csv
and summary.json as ``data:`` download links; no script, nothing fetched.  Tables II and III carry
the paper's columns only for a scenario that declares itself the paper's (``[scenario]
reproduces = "paper"``); missing figures are drawn first (``draw_all``, unless ``draw=False``), the
claims judged first when asked (``claims=True``).
"""
from __future__ import annotations

import base64
import csv
import datetime as _dt
import html
import json
import math
from pathlib import Path

from mission.lab.claims import run_claims
from mission.lab.experiment import CSV_FIELDS, METRIC_TITLES as _LABELS, METRICS, dash, \
    fleet_summary, fleet_titles, shows_paper
from mission.lab.figures import draw_all
from vehicle_sim.scenario import Scenario, load_scenario

__all__ = ["write_report", "render_report", "FIGURE_TITLES"]

FIGURE_TITLES = {
    "fig6_quench_time": "Fig 6: quench time against fire area for several UAV counts",
    "fig9_frames": "Fig 9: simulation frames of one MSCIDC mission",
    "fig10_swarms": "Fig 10: swarms searching and mitigating over time",
    "fig11_fires": "Fig 11: fires detected, under mitigation and remaining",
    "fig12_area": "Fig 12: total fire area against time, OMS-DFC and MSCIDC",
    "fig13_boxplots": "Fig 13: detection time, mission time and FER per method",
}

_CSS = """
body{font:15px/1.45 system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;max-width:1200px;
padding:0 1em;color:#1d2330}
h1{font-size:1.6em;margin-bottom:.2em}h2{border-bottom:2px solid #e2e6ee;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0 1.2em;font-size:.92em}
th,td{border:1px solid #d5dae3;padding:.25em .55em;text-align:right;vertical-align:top}
th{background:#f1f4f9}td.l,th.l{text-align:left}
.ratio-ok{background:#e6f4ea}.ratio-far{background:#fdecea}.v-holds{background:#e6f4ea}
.v-fails{background:#fdecea}.v-partly{background:#fff6e0}.muted{color:#6b7385;font-size:.85em}
figure{margin:1.2em 0}figure img{max-width:100%;border:1px solid #e2e6ee}
figcaption{font-weight:600;margin-bottom:.3em}
.params{display:flex;flex-wrap:wrap;gap:0 1.5em;align-items:flex-start}.params table{margin-top:.2em}
a.dl{display:inline-block;padding:.4em .8em;border:1px solid #3b6fd8;border-radius:4px;color:#3b6fd8;
text-decoration:none;margin-right:.6em}
code{background:#f1f4f9;padding:0 .25em;border-radius:3px}
"""


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _num(x, nd: int = 2) -> str:
    if x is None:
        return "&ndash;"
    return str(x) if isinstance(x, int) else f"{float(x):.{nd}f}"       # (an int: a bool too)


def _data_url(data: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _value(v) -> str:
    if isinstance(v, list):
        return _e(", ".join(dash(x) if isinstance(x, list) else str(x) for x in v))
    return _e(v)


def _scenario_html(scn: Scenario) -> str:
    out = [f"<p><b>{_e(scn.name)}</b> &mdash; {_e(scn.data.get('scenario', {}).get('description', ''))}"
           f"<br><span class=muted>{_e(scn.path)}</span></p>",
           f"<p>Search area {scn.width_m:.0f} m &times; {scn.height_m:.0f} m, {scn.n_fires} fires.</p>",
           "<table><tr><th>fire</th><th>x (m)</th><th>y (m)</th><th>a<sub>0</sub> (m)</th>"
           "<th>b<sub>0</sub> (m)</th><th>initial area (m&sup2;)</th></tr>"]
    for j, f in enumerate(scn.data.get("fires", [])):
        area = math.pi * float(f["a_m"]) * float(f["b_m"])
        out.append(f"<tr><td>{j + 1}</td><td>{_num(f['x_m'], 0)}</td><td>{_num(f['y_m'], 0)}</td>"
                   f"<td>{_num(f['a_m'], 1)}</td><td>{_num(f['b_m'], 1)}</td><td>{_num(area, 0)}</td></tr>")
    out.append("</table><h3>Parameters</h3><div class=params>")
    for name, tbl in scn.data.items():
        if name in ("fires", "scenario") or not isinstance(tbl, dict):
            continue
        out.append(f"<table><tr><th class=l colspan=2>[{_e(name)}]</th></tr>")
        for k, v in tbl.items():
            out.append(f"<tr><td class=l><code>{_e(k)}</code></td><td>{_value(v)}</td></tr>")
        out.append("</table>")
    out.append("</div><p class=muted>Every value's source or rationale: docs/parameters.md.</p>")
    return "\n".join(out)


def _ratio_class(r) -> str:
    if r is None:
        return ""
    return " class=ratio-ok" if 0.8 <= r <= 1.25 else (" class=ratio-far" if r < 0.5 or r > 2 else "")


def _table_html(title: str, table: dict, label, paper: bool) -> str:
    """One table; the paper's column and our ratio to it only when ``paper``."""
    head = "".join(f"<th colspan={3 if paper else 1}>{_LABELS[k]}</th>" for k in METRICS)
    sub = "".join(("<th>ours</th><th>paper</th><th>ratio</th>" if paper else "<th>ours</th>")
                  for _ in METRICS)
    out = [f"<h3>{_e(title)}</h3><table><tr><th class=l rowspan=2></th>{head}"
           "<th rowspan=2>done / runs</th><th rowspan=2 class=l>spread (sd; IQR)</th></tr>",
           f"<tr>{sub}</tr>"]
    for name, c in table.items():
        cells, spread = [], []
        for k in METRICS:
            nd = 3 if k == "fer" else 2
            r = c["ratio"][k]
            cells.append(f"<td>{_num(c[k], nd)}</td><td>{_num(c['paper'][k], nd)}</td>"
                         f"<td{_ratio_class(r)}>{_num(r)}</td>" if paper
                         else f"<td>{_num(c[k], nd)}</td>")
            st = c[f"{k}_stats"]
            spread.append(f"{_LABELS[k]}: {_num(st['std'], nd)}; [{_num(st['q1'], nd)}, {_num(st['q3'], nd)}]")
        inc = (f"<br><span class=muted>incomplete seeds: {_e(', '.join(map(str, c['incomplete_seeds'])))}</span>"
               if c.get("incomplete") else "")
        out.append(f"<tr><td class=l>{_e(label(name, c))}</td>{''.join(cells)}"
                   f"<td>{c['completed']} / {c['runs']}</td>"
                   f"<td class=l><span class=muted>{'<br>'.join(spread)}</span>{inc}</td></tr>")
    out.append("</table>")
    return "\n".join(out)


def _tables_html(summary: dict) -> str:
    paper = shows_paper(summary)
    title2, title3 = fleet_titles(summary.get("fleet"))
    parts = [_table_html(title2, summary["table2"],
                         lambda n, c: f"{n} swarms ({c.get('swarm_sizes', '')})", paper),
             _table_html(title3, summary["table3"], lambda n, c: n, paper)]
    red, pr = summary.get("reduction_vs_oms_pct", {}), summary.get("paper_reduction_vs_oms_pct")
    if red:
        parts.append("<p>MSCIDC's reduction against OMS-DFC: " + ", ".join(
            f"{_LABELS[k]} {_num(red.get(k), 1)} %"
            + (f" (paper {_num(pr.get(k), 1)} %)" if paper and pr else "")
            for k in ("detection_min", "mission_min", "fer")) + "</p>")
    parts.append("<p class=muted>Means over completed missions; ratio = ours / paper (green within "
                 "0.8&ndash;1.25, red beyond 0.5&ndash;2). Minutes of simulated time.</p>" if paper
                 else "<p class=muted>Means over completed missions, minutes of simulated time. "
                 "This scenario does not declare itself the paper's ([scenario] reproduces), so "
                 "the paper's values, which belong to its own scenario, are not shown.</p>")
    failed = summary.get("failed") or []
    if failed:          # plug-in planners refused at the seam (docs/planners.md)
        parts.append(f"<p><b>Failed missions ({len(failed)})</b>, not in runs.csv (flown again "
                     "when the experiment is resumed):</p><ul>" + "".join(
                         f"<li>{_e(f['table'])} {_e(f['method'])} run {_e(str(f['run']))} seed "
                         f"{_e(str(f['seed']))}: {_e(f['error'])}</li>" for f in failed) + "</ul>")
    return "\n".join(parts)


def _claims_html(runs_dir: Path) -> str:
    """The claims table of ``DIR/claims.json`` (one column per reading it holds)."""
    path = runs_dir / "claims.json"
    if not path.exists():
        return ("<p class=muted>No claims table (judge the paper's claims on these runs with "
                f"<code>swarmfire claims --runs-csv {_e(runs_dir / 'runs.csv')}</code>).</p>")
    readings = json.loads(path.read_text(encoding="utf-8"))
    head = "".join(f"<th>{_e(r['name'])}</th>" for r in readings)
    out = [f"<table><tr><th>#</th><th class=l>claim</th><th class=l>where</th>{head}</tr>"]
    for i, c in enumerate(readings[0]["claims"]):
        cells = "".join(f"<td class='l v-{_e(r['claims'][i]['verdict'])}'><b>"
                        f"{_e(r['claims'][i]['verdict'])}</b><br><span class=muted>"
                        f"{_e(r['claims'][i]['summary'])}</span></td>" for r in readings)
        out.append(f"<tr><td>{i + 1}</td><td class=l>{_e(c['title'])}</td>"
                   f"<td class=l>{_e(c['where'])}</td>{cells}</tr>")
    out.append("</table><p class=muted>Each verdict is computed by its rule (mission/lab/claims.py, "
               "docs/claims.md): 95 % bootstrap intervals over the runs; holds = every part "
               "holds, fails = every part fails, partly otherwise.</p>")
    return "\n".join(out)


def _figures_html(fig_dir: Path) -> str:
    order = {stem: i for i, stem in enumerate(FIGURE_TITLES)}
    pngs = sorted(fig_dir.glob("*.png"), key=lambda p: (order.get(p.stem, len(order)), p.name))
    if not pngs:
        return "<p class=muted>No figures (draw them with <code>swarmfire figures</code>).</p>"
    titles = {p: _e(FIGURE_TITLES.get(p.stem, p.stem)) for p in pngs}
    return "\n".join(f"<figure id={_e(p.stem)}><figcaption>{t}</figcaption><img alt='{t}' "
                     f"src='{_data_url(p.read_bytes(), 'image/png')}'></figure>"
                     for p, t in titles.items())


def render_report(runs_dir: Path, summary: dict, scn: Scenario, fig_dir: Path) -> str:
    # a summary written before it recorded them: the scenario's own fleet and declaration
    summary = {"fleet": fleet_summary(scn), "reproduces": scn.reproduces, **summary}
    exp = summary.get("experiment", {})
    runs_csv = runs_dir / "runs.csv"
    csv_bytes = runs_csv.read_bytes() if runs_csv.exists() else b""
    n_rows = max(0, len(list(csv.reader(csv_bytes.decode("utf-8").splitlines()))) - 1) if csv_bytes else 0
    summary_bytes = json.dumps(summary, indent=2, sort_keys=True).encode("utf-8")
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    title = f"swarmfire experiment: {scn.name}, {exp.get('runs', '?')} runs, seed {exp.get('seed', '?')}"
    return f"""<!DOCTYPE html>
<html lang=en><head><meta charset=utf-8>
<meta name=viewport content="width=device-width, initial-scale=1">
<title>{_e(title)}</title><style>{_CSS}</style></head><body>
<h1>{_e(title)}</h1>
<p class=muted>MSCIDC and the baselines of John et al., "An Efficient Approach with Dynamic Multi-Swarm
of UAVs for Forest Firefighting", reproduced by swarmfire. Report written {now} from
<code>{_e(runs_dir)}</code>.</p>
<h2>Experiment</h2>
<table><tr><th class=l>runs per configuration</th><td>{_e(exp.get('runs', '?'))}</td></tr>
<tr><th class=l>experiment seed</th><td>{_e(exp.get('seed', '?'))}</td></tr>
<tr><th class=l>missions planned / in runs.csv</th><td>{_e(exp.get('missions', '?'))} / {n_rows}</td></tr>
<tr><th class=l>scenario file</th><td class=l><code>{_e(exp.get('scenario', scn.path))}</code></td></tr></table>
<p>Reproduce any mission: <code>swarmfire run --method M --seed SEED</code> with a seed from runs.csv.</p>
<h2>Scenario</h2>
{_scenario_html(scn)}
<h2>{"Results beside the paper's" if shows_paper(summary) else "Results"}</h2>
{_tables_html(summary)}
<h2>The paper's claims</h2>
{_claims_html(runs_dir)}
<h2>Figures</h2>
{_figures_html(fig_dir)}
<h2>Data</h2>
<p><a class=dl download="runs.csv" href="{_data_url(csv_bytes, 'text/csv')}">runs.csv</a>
<a class=dl download="summary.json" href="{_data_url(summary_bytes, 'application/json')}">summary.json</a>
<span class=muted>{n_rows} missions, one row each ({_e(", ".join(CSV_FIELDS))}).</span></p>
</body></html>
"""


def write_report(runs_dir: str | Path, out: str | Path | None = None, *,
                 scenario_path: str | None = None, draw: bool = True, mc_runs: int = 20,
                 claims: bool = False) -> Path:
    """Write the report of the experiment in ``runs_dir``; returns the HTML file's path.
    ``claims``: judge the paper's claims first (``DIR/claims.md``, ``DIR/claims.json``)."""
    runs_dir = Path(runs_dir)
    summary_path = runs_dir / "summary.json"
    if not summary_path.exists():
        raise FileNotFoundError(f"{summary_path}: no summary.json (run swarmfire experiment --out {runs_dir})")
    summary = json.loads(summary_path.read_text(encoding="utf-8"))
    exp = summary.get("experiment", {})
    scn = load_scenario(scenario_path or exp.get("scenario"))
    fig_dir = runs_dir / "figures"
    if draw and not any(fig_dir.glob("*.png")):
        draw_all(scn, runs_dir / "runs.csv", fig_dir, int(exp.get("seed", 1)), mc_runs)
    if claims:
        run_claims([(runs_dir / "runs.csv", str(scn.path))], runs_dir / "claims.md",
                   runs_dir / "claims.json")
    out = Path(out) if out is not None else runs_dir / "report.html"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render_report(runs_dir, summary, scn, fig_dir), encoding="utf-8")
    return out
