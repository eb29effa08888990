"""Repulsion triggers per mission of the planner of before issue 22 (docs/results.md, "Repulsion
once per leg").  Run it with a checkout of commit 6e4708e first on the path:

    git archive 6e4708e mission vehicle_sim | tar -x -C /tmp/before
    PYTHONPATH=/tmp/before python docs/data/repulsion_triggers_before.py [N]

A trigger: a call of ``MSCIDCPlanner._search_events`` after which the swarm's repulsion heading is
set where it was not (that code cleared it again in the same tick's replan).  The readable planner,
paper.toml, the experiment's seeds mission_seed(1, r), r = 0 .. N-1 (default 20), every split.
"""
import sys

import numpy as np

from mission.lab.experiment import mission_seed
from mission.link.runner import run_mission
from mission.planner import mscidc
from vehicle_sim.scenario import load_scenario

count = [0]
# the readable planner of 6e4708e (removed since: today's MSCIDC is the compiled one)
_search_events = getattr(getattr(mscidc, "MSCIDCPlanner", None), "_search_events", None)


def _counted(self, i, obs):
    before = self.repel_phi[i]
    _search_events(self, i, obs)
    if np.isnan(before) and not np.isnan(self.repel_phi[i]):
        count[0] += 1


def main(n: int) -> None:
    if _search_events is None:
        sys.exit("repulsion_triggers_before.py counts the triggers of the planner of before issue "
                 "22: run it with a checkout of 6e4708e first on PYTHONPATH (module docstring); "
                 "this tree's planner has no MSCIDCPlanner._search_events nor engine='readable'")
    mscidc.MSCIDCPlanner._search_events = _counted
    scn = load_scenario()
    for split in scn.section("fleet").int_lists("table2_swarms"):
        c = []
        for r in range(n):
            count[0] = 0
            run_mission(scn, "MSCIDC", split, mission_seed(1, r), engine="readable")
            c.append(count[0])
        print(f"{len(split)} swarms: triggers per mission mean {np.mean(c):.1f} "
              f"(SE {np.std(c, ddof=1) / np.sqrt(n):.1f}), median {np.median(c):.0f}, max {max(c)}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
