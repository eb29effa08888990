"""The paper's figures (Figs 6, 9-13), drawn from our own runs (matplotlib, PNG); what each shows:
docs/figures.md.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from mission.lab.experiment import COLUMNS, dash, mission_seed, table3_methods
from mission.link.runner import run_mission
from vehicle_sim.scenario import Scenario

__all__ = ["draw_all", "draw_frame", "quench_slopes", "fig6_quench_time", "fig9_frames", "fig10_11_phases", "fig12_area", "fig13_boxplots"]


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path: Path, dpi: int = 110) -> Path:
    """Lay out, write the PNG and free the figure (matplotlib keeps open figures alive)."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    _plt().close(fig)
    return path


def _fleet(scn: Scenario) -> str:
    """The scenario's own fleet, as the figures' titles name it."""
    return f"{scn.section('fleet').int('n_uavs', lo=1)} UAVs"


def fig13_boxplots(runs_csv: Path, out: Path, t3_split: str, fleet: str = "") -> Path:
    plt = _plt()
    with Path(runs_csv).open(newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if int(r["completed"])]
    order = table3_methods(rows)
    data = {m: [r for r in rows if r["method"] == m and (m != "MSCIDC" or r["swarm_sizes"] == t3_split)]
            for m in order}
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for ax, (col, scale), label in zip(axes, COLUMNS.values(), (
            "detection time (min)", "mission time (min)", "fire expansion ratio")):
        ax.boxplot([[float(r[col]) / scale for r in data[m]] for m in order],
                   tick_labels=[_label(m) for m in order])
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    fig.suptitle("Fig 13: detection time, mission time and FER per method (completed missions"
                 + (f"; {fleet}, MSCIDC {t3_split}" if fleet else "") + ")")
    return _save(fig, out / "fig13_boxplots.png")


def _label(method: str) -> str:
    """A box's tick label: "OMS" for OMS-DFC, a plug-in's class name for ``module:Class``."""
    return method.rpartition(":")[2].replace("-DFC", "")


def _ellipse(ax, c, a, b, **kw):
    t = np.linspace(0, 2 * np.pi, 120)
    ax.plot(c[0] + a * np.cos(t), c[1] + b * np.sin(t), **kw)


def draw_frame(ax, scn: Scenario, t: float, p: np.ndarray, swarm_of: np.ndarray,
               spraying: np.ndarray, fire_a: np.ndarray, fire_b: np.ndarray,
               burning: np.ndarray, detect: np.ndarray) -> None:
    """One frame of a mission on ``ax`` (the RL environment's render): fires as their current
    ellipses (red once detected, grey before), UAVs coloured by launch swarm (filled while
    spraying)."""
    import matplotlib
    colours = matplotlib.colormaps["tab10"](np.arange(int(swarm_of.max()) + 1) % 10)
    for j in range(scn.n_fires):
        c = scn.fire_centres[j]
        if burning[j]:
            _ellipse(ax, c, fire_a[j], fire_b[j], color="grey" if np.isnan(detect[j]) else "red",
                     lw=1.2)
        ax.annotate(f"f{j + 1}", c, color="darkred", fontsize=8)
    for i in range(p.shape[0]):
        col = colours[swarm_of[i]]
        ax.plot(p[i, 0], p[i, 1], "o", ms=5, color=col, mfc=col if spraying[i] else "none")
    ax.set(xlim=(0, scn.width_m), ylim=(0, scn.height_m), aspect="equal",
           title=f"t = {t:.0f} s, {int(np.sum(~np.isnan(detect)))} detected, "
                 f"{int(np.sum(burning))} burning")


def fig9_frames(scn: Scenario, seed: int, swarms: list[int], out: Path, times_s=(1, 112, 420, 1581)) -> Path:
    from mission.planner.sectors import sector_angles
    plt = _plt()
    res = run_mission(scn, "MSCIDC", swarms, seed, record=True, record_every_s=1.0)
    tl = res.timeline
    t = np.asarray(tl["t"])
    pos = np.asarray(tl["positions"])            # (k, n, 2)
    roles = np.asarray(tl["roles"])
    swarm_of = np.repeat(np.arange(len(swarms)), swarms)
    colours = plt.cm.tab10(np.arange(len(swarms)) % 10)
    fig, axes = plt.subplots(1, 4, figsize=(20, 5.2))
    for ax, ts in zip(axes, times_s):
        k = int(min(np.searchsorted(t, ts), len(t) - 1))
        lo = max(0, k - 600)
        for i in range(pos.shape[1]):
            ax.plot(pos[lo:k + 1, i, 0], pos[lo:k + 1, i, 1], "-", lw=0.6, color=colours[swarm_of[i]], alpha=0.6)
            marker = "^" if roles[k, i] == 2 else ("s" if roles[k, i] == 1 else "o")
            ax.plot(pos[k, i, 0], pos[k, i, 1], marker, ms=5, color=colours[swarm_of[i]])
        for j in range(scn.n_fires):
            a, b = tl["fire_a_m"][k][j], tl["fire_b_m"][k][j]
            c = scn.fire_centres[j]
            if a > 0:
                _ellipse(ax, c, a, b, color="red", lw=1.2)
                nq = int(np.sum((roles[k] == 2) & (np.hypot(*(pos[k] - c).T) < 1.5 * max(a, b) + 100)))
                if nq > 1:
                    for g in sector_angles(a, b, nq)[:-1]:
                        r = a * b / np.hypot(b * np.cos(g), a * np.sin(g))
                        ax.plot([c[0], c[0] + r * np.cos(g)], [c[1], c[1] + r * np.sin(g)], color="orange", lw=0.8)
            ax.annotate(f"f{j + 1}", c, color="darkred", fontsize=8)
        ax.set(xlim=(0, scn.width_m), ylim=(0, scn.height_m), aspect="equal",
               title=f"t = {t[k]:.0f} s")
    fig.suptitle(f"Fig 9: MSCIDC {swarms}, seed {seed} (o searching, s approaching, ^ quenching; "
                 "orange: equal-area sectors)")
    return _save(fig, out / "fig9_frames.png", dpi=100)


def _on_grid(tl, key, grid):
    t = np.asarray(tl["t"])
    v = np.asarray(tl[key], dtype=float)
    idx = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 1)
    return v[idx]                 # after the mission ends, the last value holds


def fig10_11_phases(scn: Scenario, swarms: list[int], seeds: list[int], out: Path) -> list[Path]:
    plt = _plt()
    tls = [run_mission(scn, "MSCIDC", swarms, s, record=True, record_every_s=10.0).timeline
           for s in seeds]
    t_end = max(tl["t"][-1] for tl in tls)
    grid = np.arange(0.0, t_end + 10.0, 10.0)
    paths = []
    for fig_no, keys, labels in [(10, ("searching", "mitigating"), ("$S_s$ searching", "$S_q$ mitigating")),
                                 (11, ("fires_detected", "fires_under_mitigation", "fires_remaining"),
                                  ("$F_d$ detected", "$F_f$ under mitigation", "$F_r$ remaining"))]:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2))
        for key, lab in zip(keys, labels):
            a1.step(np.asarray(tls[0]["t"]) / 60, tls[0][key], where="post", label=lab)
            a2.plot(grid / 60, np.mean([_on_grid(tl, key, grid) for tl in tls], axis=0), label=lab)
        a1.set_title(f"single run (seed {seeds[0]})")
        a2.set_title(f"Monte-Carlo mean ({len(seeds)} runs)")
        for ax in (a1, a2):
            ax.set_xlabel("time (min)")
            ax.legend()
            ax.grid(alpha=0.3)
        fig.suptitle(f"Fig {fig_no}: MSCIDC {swarms}")
        paths.append(_save(fig, out / f"fig{fig_no}_{'swarms' if fig_no == 10 else 'fires'}.png"))
    return paths


def fig12_area(scn: Scenario, seed: int, swarms: list[int], out: Path,
               other: str = "OMS-DFC") -> Path:
    """Fig 12: ``other`` (the paper's OMS-DFC by default, any planner name) beside MSCIDC."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), sharey=True)
    for ax, method in zip(axes, (other, "MSCIDC")):
        r = run_mission(scn, method, swarms, seed, record=True, record_every_s=10.0)
        t = np.asarray(r.timeline["t"]) / 60
        area = np.asarray(r.timeline["fire_area_m2"]) / 1e6
        for j in range(area.shape[1]):
            ax.plot(t, area[:, j], lw=1, label=f"fire {j + 1}")
        ax.plot(t, area.sum(axis=1), "k-", lw=2, label="total")
        ax.set(title=f"{method}: burnt {r.burnt_area_m2 / 1e6:.4f} km², FER {r.fer:.2f}",
               xlabel="time (min)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("fire area (km²)")
    axes[1].legend()
    fig.suptitle(f"Fig 12: fire area against time, one run (seed {seed}; {_fleet(scn)}, "
                 f"MSCIDC {dash(swarms)})")
    return _save(fig, out / "fig12_area.png")


def quench_time(scn: Scenario, area_m2: float, n_uavs: int, growth: bool = True, cap_s: float = 20000.0) -> float:
    """Time for ``n_uavs`` spaced evenly on a circular fire's front (joining together) to put it
    out, in the world model (growth on or off); the UAVs track the shrinking front."""
    from vehicle_sim.scenario.models import PhysicsParams
    from vehicle_sim.seam import Commands
    from vehicle_sim.world.core import World
    r0 = float(np.sqrt(area_m2 / np.pi))
    c = np.array([scn.width_m / 2, scn.height_m / 2])
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in scn.data.items()}
    data["fires"] = [{"x_m": float(c[0]), "y_m": float(c[1]), "a_m": r0, "b_m": r0}]
    if not growth:
        data["fire_spread"]["alpha"] = 1e-12
    from vehicle_sim.scenario import parse_scenario
    one = parse_scenario(data, scn.path + " (quench-time experiment)")
    prm = PhysicsParams.from_scenario(one)
    w = World(one, prm, n_uavs)
    th = np.arange(n_uavs) * 2 * np.pi / n_uavs
    w.reset(np.stack([c[0] + r0 * np.cos(th), c[1] + r0 * np.sin(th)], 1), np.random.default_rng(0))
    while w.fires.burning[0] and w.t < cap_s:
        r = w.fires.a[0]
        tgt = np.stack([c[0] + r * np.cos(th), c[1] + r * np.sin(th)], 1)
        w.step(Commands(tgt, np.zeros((n_uavs, 2)), np.ones(n_uavs, bool)))
    return float(w.fires.out_time[0]) if not w.fires.burning[0] else float("nan")


FIG6_AREAS_M2 = np.linspace(2e4, 6e5, 8)
FIG6_UAV_COUNTS = (1, 2, 3, 4, 6, 8)


def quench_slopes(scn: Scenario) -> list[dict]:
    """Fig 6's experiment: per UAV count of ``FIG6_UAV_COUNTS``, the quench times (s) of
    ``FIG6_AREAS_M2`` (NaN where the cap was reached) and the least-squares slope of quench time
    against area (s per m²) with its standard error (NaN with fewer than four finished areas)."""
    areas = np.asarray(FIG6_AREAS_M2, dtype=float)
    out = []
    for n in FIG6_UAV_COUNTS:
        qt = np.array([quench_time(scn, A, n) for A in areas])
        ok = np.isfinite(qt)
        slope = se = np.nan
        if ok.sum() > 3:
            coef, cov = np.polyfit(areas[ok], qt[ok], 1, cov=True)
            slope, se = float(coef[0]), float(np.sqrt(max(cov[0, 0], 0.0)))
        elif ok.sum() > 1:
            slope = float(np.polyfit(areas[ok], qt[ok], 1)[0])
        out.append({"n_uavs": int(n), "areas_m2": areas.tolist(), "quench_s": qt.tolist(),
                    "slope_s_per_m2": slope, "slope_se": se})
    return out


def fig6_quench_time(scn: Scenario, out: Path) -> Path:
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2))
    lines = quench_slopes(scn)
    for line in lines:
        areas, qt = np.asarray(line["areas_m2"]), np.asarray(line["quench_s"])
        ok = np.isfinite(qt)
        a1.plot(areas[ok] / 1e6, qt[ok] / 60, "o-", label=f"{line['n_uavs']} UAVs")
    a1.set(xlabel="fire area (km²)", ylabel="quench time (min)",
           title="quench time against fire area (growth on)")
    a1.legend()
    a1.grid(alpha=0.3)
    a2.plot([line["n_uavs"] for line in lines],
            [line["slope_s_per_m2"] * 1e6 / 60 for line in lines], "o-")       # min per km²
    a2.set(xlabel="number of UAVs", ylabel="slope (min per km²)",
           title="slope of quench time against area")
    a2.grid(alpha=0.3)
    fig.suptitle("Fig 6: quench model (eqs 9-13) in the world")
    return _save(fig, out / "fig6_quench_time.png")


def draw_all(scn: Scenario, runs_csv: Path | None, out: Path, seed: int = 1, mc_runs: int = 20,
             method: str = "OMS-DFC") -> list[Path]:
    """Every figure; ``method`` is the one Fig 12 draws beside MSCIDC."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    swarms = scn.section("fleet").int_list("table3_swarms")
    s1 = mission_seed(seed, 0)
    paths = [fig6_quench_time(scn, out), fig9_frames(scn, s1, swarms, out),
             *fig10_11_phases(scn, swarms, [mission_seed(seed, r) for r in range(mc_runs)], out),
             fig12_area(scn, s1, swarms, out, other=method)]
    if runs_csv is not None and Path(runs_csv).exists():
        paths.append(fig13_boxplots(runs_csv, out, dash(swarms), _fleet(scn)))
    return paths
