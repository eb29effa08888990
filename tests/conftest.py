import os
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")

# Hypothesis checks properties, not speed: its per-example deadline is a timed test, and on this
# 2-core machine a first example that triggers a numba compile or meets a busy core exceeds it
# (test_wind failed so once on main).  Speed lives in the benchmarks (docs/performance.md).
# Two profiles, chosen by HYPOTHESIS_PROFILE: "dev" (the default) draws new examples every run
# and remembers failures in .hypothesis/, so development keeps exploring; "ci" (.ci/run) is
# derandomised (the examples are a function of each test alone) with no example database, so a
# submission passes or fails on its code, never on a newly drawn example.  A failure found in
# development is pinned with @example (tests/test_geometry.py).
from hypothesis import settings  # noqa: E402

settings.register_profile("dev", deadline=None, print_blob=True)
settings.register_profile("ci", deadline=None, print_blob=True, derandomize=True, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def paper():
    from vehicle_sim.scenario import load_scenario
    return load_scenario()


@pytest.fixture(scope="session")
def small():
    from vehicle_sim.scenario import load_scenario
    return load_scenario(DATA / "small.toml")


def _mission(path: Path | None, method: str, engine: str):
    def run():
        from mission.link.runner import run_mission
        from vehicle_sim.scenario import load_scenario
        run_mission(load_scenario(path), method, None, 1, time_cap_s=3.0, engine=engine)
    return run


def _batch_env_step():
    """The batched env's kernel (mission/env/batch.py, ~9 CPU s cold): compiled by the second
    worker while the first is still on MSCIDC's tick, which the second would otherwise wait for."""
    try:
        from mission.env import BatchFireEnv
    except ImportError:                  # the env extra is not installed: its tests skip too
        return
    import numpy as np
    from vehicle_sim.scenario import load_scenario
    env = BatchFireEnv(2, load_scenario(), time_cap_s=3.0)
    fleet, _ = env.reset(seed=[1, 2])
    env.step({"p_ref": fleet["p"].copy(), "v_ff": np.zeros_like(fleet["p"]),
              "spray": np.zeros(fleet["p"].shape[:2], dtype=int)})
    env.close()


def _warm_up_order(worker: str | None) -> list:
    """What compiles the world's step and the built-in planners (and the batched env), in this
    worker's order: odd workers take the missions backwards, so two workers compile different
    kernels at once (tests/shared_compile.py makes the other one load them)."""
    runs = [_mission(path, method, engine)
            for path in (None, DATA / "resources_small.toml")
            for method in ("MSCIDC", "OMS-DFC")
            for engine in ("compiled", "python")]   # the compiled loop; planner.step + World.step
    index = int(worker[2:]) if worker and worker[2:].isdigit() else 0
    if index % 2:
        runs = runs[::-1]
        return runs[:2] + [_batch_env_step] + runs[2:]
    return runs + [_batch_env_step]


def pytest_sessionstart(session):
    """Compile (or load from numba's cache) the world's step and the built-in planners once per
    test process, before any test starts a wall clock.  The real-time tests start `swarmfire sim`,
    `sense` and `mission` processes that load the same cache; on a cold cache (a first run, CI)
    each would otherwise compile for tens of CPU seconds inside its test's wall-time limit (the
    companion recipe once ran out of its 60 s so).  Warm, this costs about a second.

    A session hook, not a fixture: a fixture's set-up counts in its test's --timeout (300 s), and
    a cold compile at a fifth of a core (a loaded machine) once ran past it and errored every
    test of both workers.  The xdist controller runs no test, so it compiles nothing."""
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    config = session.config
    if worker is None and (getattr(config.option, "numprocesses", None) or config.option.collectonly):
        return
    import shared_compile
    shared_compile.install()
    for warm_up in _warm_up_order(worker):
        warm_up()
