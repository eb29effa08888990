"""``swarmfire new-planner NAME [--dir D]``: scaffold a plug-in planner package (docs/planners.md):
D/NAME/ with a pyproject (the entry point ``NAME`` in the group ``swarmfire.planners``), the
planner class (a random-waypoint search with nearest-fire mitigation to start from), a test that
passes as generated, installed or not, and a README.
"""
from __future__ import annotations

import argparse
import re
from pathlib import Path

from vehicle_sim.cli.args import fail

__all__ = ["add_parser", "main", "scaffold", "names_of"]

NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_-]*\Z")

PYPROJECT = '''\
[build-system]
requires = ["setuptools>=64"]          # PEP 660: pip install -e
build-backend = "setuptools.build_meta"

[project]
name = "swarmfire-{name}"
version = "0.1.0"
description = "{cls}: a planner plug-in for swarmfire"
requires-python = ">=3.11"
dependencies = ["swarmfire", "numpy"]    # install beside swarmfire (pip install -e .)

# `swarmfire ... --method {name}` finds the planner through this group once installed;
# without installing, `--method {module}.planner:{cls}` works from this directory.
[project.entry-points."swarmfire.planners"]
{name} = "{module}.planner:{cls}"

[tool.setuptools]
packages = ["{module}"]

[tool.pytest.ini_options]
testpaths = ["tests"]
'''

INIT = '''\
"""{cls}: a planner plug-in for swarmfire (docs/planners.md of swarmfire)."""
from {module}.planner import {cls}

__all__ = ["{cls}"]
'''

PLANNER = '''\
"""{cls}: random-waypoint search, nearest-fire mitigation.  A starting point: replace the search
and the mitigation with your method, keep the contract (swarmfire docs/planners.md):

* built once per mission as {cls}(params, swarm_sizes, rng); ``params`` is the scenario's
  mission.planner.params.PlannerParams, ``rng`` the mission's planner generator;
* ``step(obs) -> Commands`` once per planner period: finite float (n, 2) p_ref and v_ff, bool
  (n,) spray;
* every random number from ``rng`` (same seed, same mission, on every link);
* a UAV uses a fire's profile only while it sees the fire itself (P > gamma).
"""
from __future__ import annotations

import numpy as np

from mission.planner.mitigation import front_waypoint, nominal_angular_velocity
from vehicle_sim.world.ellipse import signed_distance_to_front
from vehicle_sim.seam import Commands, Observation

SEARCH, QUENCH = 0, 2              # the roles figures and the ground station show


class {cls}:
    swarms = False                 # True: fly the scenario's swarm split, start as MSCIDC's swarms

    def __init__(self, params, swarm_sizes, rng: np.random.Generator):
        self.prm, self.rng = params, rng
        self.n = sum(swarm_sizes)
        self.wp = self._waypoints(self.n)
        self.role = np.full(self.n, SEARCH, dtype=np.int64)

    def _waypoints(self, k: int) -> np.ndarray:
        return self.rng.random((k, 2)) * np.array([self.prm.width_m, self.prm.height_m])

    def step(self, obs: Observation) -> Commands:
        reached = np.hypot(*(self.wp - obs.p).T) < self.prm.waypoint_tolerance_m
        self.wp[reached] = self._waypoints(int(reached.sum()))
        p_ref, v_ff, spray = self.wp.copy(), np.zeros((obs.n, 2)), np.zeros(obs.n, dtype=bool)
        for k in range(obs.n):
            seen = np.flatnonzero((obs.P[k] > self.prm.gamma) & np.isfinite(obs.fire_a))
            self.role[k] = QUENCH if seen.size else SEARCH
            if seen.size:          # along the nearest front it sees, spraying within range
                c, a, b = obs.fire_centre[seen], obs.fire_a[seen], obs.fire_b[seen]
                d, t = signed_distance_to_front(obs.p[k, 0] - c[:, 0], obs.p[k, 1] - c[:, 1], a, b)
                j = int(np.argmin(np.abs(d)))
                w = nominal_angular_velocity(self.prm.quench_speed_mps, a[j], b[j])
                p_ref[k], v_ff[k] = front_waypoint(c[j], a[j], b[j], t[j] + w * self.prm.dt, w)
                spray[k] = abs(d[j]) < self.prm.spray_range_m
        return Commands(p_ref=p_ref, v_ff=v_ff, spray=spray)

    def phase_counts(self) -> tuple[int, int]:
        """(UAVs searching, UAVs quenching), for the timelines of swarmfire's figures."""
        q = int(np.sum(self.role == QUENCH))
        return self.n - q, q
'''

TEST = '''\
"""{cls} against the seam's contract, on swarmfire's paper scenario (a short mission)."""
import json
import tomllib
from pathlib import Path

import numpy as np

from mission.link.runner import run_mission
from mission.planner.params import PlannerParams
from mission.planner.protocol import command_problem
from mission.planner.registry import resolve
from vehicle_sim.scenario import load_scenario
from vehicle_sim.seam import Observation

from {module}.planner import {cls}

TARGET = "{module}.planner:{cls}"


def test_the_entry_point_names_the_planner():
    pyproject = tomllib.loads((Path(__file__).parent.parent / "pyproject.toml").read_text())
    target = pyproject["project"]["entry-points"]["swarmfire.planners"]["{name}"]
    assert target == TARGET and resolve(target).factory is {cls}


def test_step_gives_flyable_commands():
    scn = load_scenario()
    n, n_f = 4, scn.n_fires
    planner = {cls}(PlannerParams.from_scenario(scn), [n], np.random.default_rng(1))
    obs = Observation(t=0.0, p=np.full((n, 2), 5000.0), v=np.zeros((n, 2)), T=np.zeros(n),
                      dTdt=np.zeros(n), P=np.zeros((n, n_f)), fire_centre=np.full((n_f, 2), np.nan),
                      fire_a=np.full(n_f, np.nan), fire_b=np.full(n_f, np.nan),
                      alive=np.ones(n, dtype=bool))
    assert command_problem(planner.step(obs), n) is None


def test_a_short_mission_flies_and_the_seed_fixes_it():
    scn = load_scenario()
    a = run_mission(scn, TARGET, seed=1, time_cap_s=600.0)   # PlannerError if the contract breaks
    b = run_mission(scn, TARGET, seed=1, time_cap_s=600.0)
    assert a.sim_time_s == 600.0 and a.method == TARGET
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())
'''

README = '''\
# swarmfire-{name}

`{cls}`, a planner plug-in for swarmfire (scaffolded by `swarmfire new-planner {name}`).

```sh
PYTHONPATH=. python -m pytest                       # its own test, not installed
swarmfire run --method {module}.planner:{cls}       # from this directory, not installed
pip install -e .                                    # registers the entry point, then:
swarmfire run --method {name} --seed 1
swarmfire experiment --runs 10 --methods paper,{name}   # an extra row of Table III
swarmfire sitl --lockstep --method {name} --seed 1      # over MAVLink
```
'''


def names_of(name: str) -> dict[str, str]:
    """The entry point name, module name and class name a plug-in called ``name`` gets."""
    if not NAME_RE.match(name):
        raise ValueError(f"planner name {name!r}: expected a letter then letters, digits, '_' "
                         f"or '-' (it is the entry point, the package and the class name)")
    module = name.lower().replace("-", "_")
    cls = "".join(part[:1].upper() + part[1:] for part in re.split(r"[-_]", name) if part)
    return {"name": name, "module": module, "cls": cls}


def scaffold(name: str, directory: str | Path = ".") -> Path:
    """Write the package for ``name`` under ``directory``; returns its root.  Refuses a built-in
    name and an existing directory (nothing is overwritten)."""
    from mission.planner.factory import METHODS
    n = names_of(name)
    if name.lower() in {m.lower() for m in METHODS}:
        raise ValueError(f"planner name {name!r} is one of the paper's methods ({', '.join(METHODS)})")
    root = Path(directory) / name
    if root.exists():
        raise ValueError(f"{root} exists already; choose another name or --dir")
    files = {"pyproject.toml": PYPROJECT, f"{n['module']}/__init__.py": INIT,
             f"{n['module']}/planner.py": PLANNER, f"tests/test_{n['module']}.py": TEST,
             "README.md": README}
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text.format(**n), encoding="utf-8")
    return root


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "new-planner", help="scaffold a plug-in planner package (docs/planners.md)",
        description="Write DIR/NAME/: a pyproject with the entry point NAME (group "
                    "swarmfire.planners), the planner class, a test and a README. The package "
                    "passes its own test as generated; pip install -e DIR/NAME registers NAME.")
    p.add_argument("name", metavar="NAME", help="the planner's name (entry point; package NAME lowercased)")
    p.add_argument("--dir", default=".", help="where to create NAME/ (default: here)")
    p.set_defaults(func=main)
    return p


def main(args) -> int:
    try:
        root = scaffold(args.name, args.dir)
    except ValueError as exc:
        return fail("new-planner", exc)
    n = names_of(args.name)
    print(f"{root}: {n['module']}.planner:{n['cls']}, entry point {args.name!r}\n"
          f"  test it:     cd {root} && PYTHONPATH=. python -m pytest\n"
          f"  install it:  pip install -e {root}   then  swarmfire run --method {args.name}")
    return 0
