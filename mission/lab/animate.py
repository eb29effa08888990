"""An animation of one mission (``swarmfire animate``, docs/figures.md): an animated GIF, each
frame drawn with matplotlib (Agg) and written by Pillow.  The mission is flown in-process with
``run_mission(record=True)``: the same seed gives the same mission as ``swarmfire run``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mission.link.runner import run_mission
from vehicle_sim.scenario import Scenario

__all__ = ["animate_mission", "frame_indices"]

# roles of the planner protocol (mission.planner.protocol); -1: a plug-in that reports none
ROLE_MARKERS = ((0, "o", "searching"), (1, "s", "approaching"), (2, "^", "quenching"),
                (-1, "D", "role not reported"))
TARGET_FRAMES = 120


def frame_indices(t: np.ndarray, every_s: float, max_frames: int) -> np.ndarray:
    """Indices of the samples drawn: one every ``every_s`` s, the last sample always included,
    at most ``max_frames`` (thinned evenly beyond that)."""
    t = np.asarray(t, float)
    marks = np.arange(0.0, t[-1] + 1e-9, every_s)
    last = len(t) - 1
    idx = np.unique(np.append(np.clip(np.searchsorted(t, marks - 1e-9), 0, last), last))
    if len(idx) > max_frames:
        idx = idx[np.unique(np.linspace(0, len(idx) - 1, max_frames).round().astype(int))]
    return idx


def animate_mission(scn: Scenario, method: str, seed: int, out: str | Path, *,
                    swarm_sizes: list[int] | None = None, every_s: float | None = None,
                    fps: float = 10.0, trail_s: float = 300.0, dpi: int = 80,
                    time_cap_s: float | None = None, max_frames: int = 600) -> tuple[Path, int]:
    """Fly the mission and write the GIF; returns (path, number of frames)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    rec = 5.0 if every_s is None else max(0.5, min(float(every_s), 5.0))
    res = run_mission(scn, method, swarm_sizes, seed, record=True, record_every_s=rec,
                      time_cap_s=time_cap_s)
    t = np.asarray(res.timeline["t"], float)
    if every_s is None:
        every_s = max(rec, math.ceil(t[-1] / TARGET_FRAMES / rec) * rec)
    frame = _Frame(scn, res, max(1, int(round(trail_s / rec))))
    fig, images = frame.fig, []
    out = Path(out)
    fig.set_dpi(dpi)
    try:
        for k in frame_indices(t, float(every_s), max_frames):   # one Agg draw each, into Pillow
            frame.draw(int(k))
            fig.canvas.draw()
            rgb = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3])
            images.append(rgb.quantize(colors=64, method=Image.Quantize.MEDIANCUT))
    finally:
        plt.close(fig)
    out.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(out, save_all=True, append_images=images[1:], loop=0,
                   duration=max(20, int(round(1000.0 / fps))), disposal=1)
    return out, len(images)


class _Frame:
    """The figure of one mission and how to draw its sample k: the area, the fires' fronts,
    the vehicles (colour: swarm, marker: role) and their trails, the title line."""

    def __init__(self, scn: Scenario, res, trail_n: int):
        import matplotlib.pyplot as plt
        from matplotlib.collections import LineCollection
        from matplotlib.lines import Line2D
        tl = self.tl = res.timeline
        self.res, self.trail_n = res, trail_n
        self.t = np.asarray(tl["t"], float)
        self.pos = np.asarray(tl["positions"], float)              # (k, n, 2)
        self.roles = np.asarray(tl["roles"], int)                  # (k, n)
        self.fa, self.fb = np.asarray(tl["fire_a_m"], float), np.asarray(tl["fire_b_m"], float)
        swarm_of = np.repeat(np.arange(len(res.swarm_sizes)), res.swarm_sizes)
        self.colours = plt.cm.tab10(swarm_of % 10)
        self.centres = np.asarray(scn.fire_centres, float)
        self.th = np.linspace(0, 2 * np.pi, 90)
        self.fig, ax = plt.subplots(figsize=(6.4, 6.4 * scn.height_m / scn.width_m + 0.4))
        ax.set(xlim=(0, scn.width_m), ylim=(0, scn.height_m), aspect="equal",
               xlabel="x east (m)", ylabel="y north (m)")
        ax.grid(alpha=0.2)
        self.trails = LineCollection([], linewidths=0.7, alpha=0.55)
        ax.add_collection(self.trails)
        self.fronts = [ax.plot([], [], "-", color="red", lw=1.4)[0] for _ in range(len(self.centres))]
        for j, c in enumerate(self.centres):       # drawn above the trails and fronts
            ax.plot(*c, "x", color="darkred", ms=5)
            ax.annotate(f"f{j + 1}", c, xytext=(4, 4), textcoords="offset points", color="darkred",
                        fontsize=8)
        self.markers = [rm for rm in ROLE_MARKERS if (self.roles == rm[0]).any() or rm[0] >= 0]
        self.dots = {r: ax.scatter([], [], marker=m, s=40, edgecolors="k", linewidths=0.3, label=lab,
                                   zorder=3)
                     for r, m, lab in self.markers}
        ax.legend(handles=[Line2D([], [], marker=m, ls="", color="0.55", mec="k", mew=0.4, label=lab)
                           for _, m, lab in self.markers] +
                          [Line2D([], [], color="red", label="fire front")],
                  loc="upper right", fontsize=7, framealpha=0.8)
        self.title = ax.set_title("", fontsize=9)
        self.fig.tight_layout()

    def draw(self, k: int) -> None:
        from vehicle_sim.world.ellipse import front_point
        pos, tl, res, t = self.pos, self.tl, self.res, self.t
        lo = max(0, k - self.trail_n)
        self.trails.set_segments([pos[lo:k + 1, i] for i in range(pos.shape[1])])
        self.trails.set_color(self.colours)
        for j, c in enumerate(self.centres):
            a, b = self.fa[k, j], self.fb[k, j]
            if a <= 0:
                self.fronts[j].set_data([], [])
                continue
            if "fire_centre_m" in tl:              # a wind-driven fire: moving and rotated
                xy = front_point(*tl["fire_centre_m"][k][j], a, b, self.th,
                                 tl["fire_theta_rad"][k][j])
            else:
                xy = c[0] + a * np.cos(self.th), c[1] + b * np.sin(self.th)
            self.fronts[j].set_data(*xy)
            self.fronts[j].set_color("red" if tl["fire_area_m2"][k][j] > 0 else "grey")
        for r, _, _ in self.markers:
            sel = self.roles[k] == r
            self.dots[r].set_offsets(pos[k, sel] if sel.any() else np.empty((0, 2)))
            self.dots[r].set_facecolors(self.colours[sel] if sel.any() else np.empty((0, 4)))
        self.title.set_text(
            f"{res.method} {res.swarm_sizes} seed {res.seed}   t = {t[k]:6.0f} s ({t[k] / 60:5.1f} min)\n"
            f"swarms searching {tl['searching'][k]} mitigating {tl['mitigating'][k]}   "
            f"fires detected {tl['fires_detected'][k]} remaining {tl['fires_remaining'][k]}")
