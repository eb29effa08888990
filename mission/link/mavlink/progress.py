"""What the mission layer tells its user on stderr while it flies: log lines and the progress
of a long flight."""
from __future__ import annotations

import sys

import numpy as np

from mission.link.mavlink.config import LinkConfig


class Progress:
    """Progress of a long flight: a tqdm bar (sim time against the cap, with an ETA) on a
    terminal, else a machine-readable line every ``progress_every_s`` sim seconds,
    ``swarmfire mission: progress T CAP FIRES_OUT N_F``, that ``swarmfire sitl`` turns into its own
    bar.  Quiet with ``--quiet``."""

    def __init__(self, cfg: LinkConfig, t0: float, cap: float, n_f: int):
        self.cfg, self.t0, self.cap, self.n_f = cfg, t0, cap, n_f
        self.bar = None
        self.next_line = t0
        if cfg.verbose and sys.stderr.isatty():
            from tqdm import tqdm
            self.bar = tqdm(total=round(cap), unit="sim-s", desc="mission", dynamic_ncols=True)

    def update(self, t: float, metrics) -> None:
        out = int(np.sum(np.isfinite(metrics.out_time)))
        if self.bar is not None:
            self.bar.n = min(round(t - self.t0), self.bar.total)
            self.bar.set_postfix_str(f"fires out {out}/{self.n_f}", refresh=True)
        elif self.cfg.verbose and self.cfg.progress_every_s > 0 and t >= self.next_line:
            print(f"swarmfire mission: progress {t - self.t0:.0f} {self.cap:.0f} {out} {self.n_f}",
                  file=sys.stderr, flush=True)
            self.next_line = t + self.cfg.progress_every_s

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def log(cfg: LinkConfig, text: str) -> None:
    if cfg.verbose:
        print(f"swarmfire mission: {text}", file=sys.stderr, flush=True)
