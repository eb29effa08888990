"""The planner beside a real-time link: its step runs in a worker thread while the mission
layer's loop goes on reading telemetry and re-sending the latest setpoints (docs/mission_layer.md,
"The planner beside a real-time link").

Why: PX4 counts its offboard-loss timeout (COM_OF_LOSS_T, 1 s) on its own clock, K times faster
than the wall clock at speed-up K, and the first planner step (loading the compiled planner)
blocked the loop for about 2.4 wall s.  The load also holds the interpreter lock in chunks of
100 ms and more, so it is paid before any vehicle depends on the stream: ``warm_up`` steps a deep
copy of the planner (its random streams copied: the mission's commands are unchanged) during the
set-up, and ``wait_warm`` before the OFFBOARD switch lets it finish.  Lockstep needs none of this
(the simulator waits for the tick): there the step runs inline.  Only the step's input and
result are shared between the threads.
"""
from __future__ import annotations

import copy
import time
from concurrent.futures import ThreadPoolExecutor

__all__ = ["PlannerWorker"]

SLICE_S = 0.002          # wall s between keep-alive calls while a step runs (a poll of the link)


class PlannerWorker:
    def __init__(self, planner, threaded: bool):
        self.planner = planner
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="swarmfire-planner") if threaded \
            else None
        self.longest_s = 0.0          # wall s of the longest step (reported in the link stats)
        self._warm = None
        self.warm_s: float | None = None         # wall s the warm-up took
        self.warm_error: str | None = None

    def step(self, obs, keep_alive):
        """``planner.step(obs)``; in threaded mode ``keep_alive()`` is called every
        ``SLICE_S`` wall seconds until the step is done (its exceptions are re-raised here)."""
        t0 = time.monotonic()
        if self._pool is None:
            out = self.planner.step(obs)
        else:
            out = _result(self._pool.submit(self.planner.step, obs), keep_alive)
        self.longest_s = max(self.longest_s, time.monotonic() - t0)
        return out

    def warm_up(self, obs) -> None:
        """Threaded mode: step a deep copy of the planner on ``obs`` in the worker (the compile
        and load costs paid there); a planner that cannot be copied or refuses ``obs`` is simply
        not warmed."""
        if self._pool is None or self._warm is not None:
            return

        def run():
            t0 = time.monotonic()
            try:
                copy.deepcopy(self.planner).step(obs)
            except Exception as exc:            # only a warm-up: the mission's step decides
                self.warm_error = f"{type(exc).__name__}: {exc}"
            self.warm_s = time.monotonic() - t0
        self._warm = self._pool.submit(run)

    def wait_warm(self, keep_alive) -> None:
        """Until the warm-up is done, calling ``keep_alive()`` every ``SLICE_S``."""
        if self._warm is not None:
            _result(self._warm, keep_alive)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None


def _result(fut, keep_alive):
    """``fut.result()``, calling ``keep_alive()`` every ``SLICE_S`` wall s until it is done."""
    while True:
        try:
            return fut.result(timeout=SLICE_S)
        except TimeoutError:
            keep_alive()
