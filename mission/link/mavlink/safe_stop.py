"""The end of every mission, whatever ended it (docs/mission_layer.md, "The end of every
mission"): to each vehicle that still answers (when the set-up fails or is interrupted, to every
vehicle that has answered), in this order:

1. hold where it is: the setpoint stream (PX4 stays in OFFBOARD until step 3) is frozen at each
   vehicle's latest position with zero velocity;
2. sprayer off: COMMAND_LONG MAV_CMD_DO_SET_ACTUATOR (187), p1 = 0 (actuator 1, the sprayer),
   p2-p6 NaN (unchanged), p7 = 0 (set 0): the command both flavours and the sensing companion
   obey, the one the mission layer switches it on with.  Retried as every command (3 x 0.5 s)
   until its COMMAND_ACK; **confirmed** = ACK ACCEPTED (no telemetry reports the sprayer's
   state).  A vehicle that does not confirm is named in the log and the result;
3. Hold: DO_SET_MODE into the flavour's hold mode (``MavlinkMission._hold_all``).

Why: a mission stopped mid-quench left the pumps running under loitering vehicles (issue 19).
The result's ``link.safe_stop`` says why the mission ended, the ACK result per vehicle, which
were confirmed, and the wall time it took.
"""
from __future__ import annotations

import contextlib
import math
import sys
import time

import numpy as np

from mission.link.mavlink.config import (
    ANY_RESULT, MAV_CMD_DO_SET_ACTUATOR, MAV_RESULT_ACCEPTED, log,
)

__all__ = ["safe_stop", "on_stop_signal", "shielded", "signals_stop_safely", "raise_if_interrupted"]

NAN = math.nan
SPRAYER_OFF = (0.0, NAN, NAN, NAN, NAN, NAN, 0.0)     # actuator 1 of set 0 to 0, the rest unchanged


# The signal state of ``swarmfire mission`` (main thread only: Python runs signal handlers there).
# ``interrupted``: a SIGINT/SIGTERM has asked for the stop; ``shield``: > 0 while a safe stop, or
# the result's assembly and writing after the mission ended, must run to its end.
_signal_state = {"interrupted": False, "shield": 0}


def on_stop_signal() -> None:
    """SIGINT / SIGTERM handler of ``swarmfire mission``: the first one raises KeyboardInterrupt
    (the mission loop ends, keeping its result, and stops safely).  Every later one, and one that
    comes while a safe stop or the writing of the result runs, is only noted: the pumps must be
    switched off and the result written (SIGKILL still ends the process)."""
    if _signal_state["interrupted"] or _signal_state["shield"]:
        print("swarmfire mission: stopping: sprayers off and Hold first, then the result "
              "(a few seconds)", file=sys.stderr, flush=True)
        return
    _signal_state["interrupted"] = True
    raise KeyboardInterrupt


def raise_if_interrupted() -> None:
    """KeyboardInterrupt if a stop was asked: the mission loop calls it every iteration, because
    the handler's own KeyboardInterrupt can be lost.  Python swallows an exception raised inside
    a ctypes callback ("Exception ignored on calling ctypes callback function"), and numba
    compiling a function through llvmlite's object-cache callback is one: a SIGTERM that landed
    there was consumed, and the mission flew on until its orchestrator killed it, no result
    written (CI, tests/test_mission_stops.py)."""
    if _signal_state["interrupted"] and not _signal_state["shield"]:
        raise KeyboardInterrupt


@contextlib.contextmanager
def shielded():
    """A block no signal interrupts (the safe stop; the result once the mission has ended)."""
    _signal_state["shield"] += 1
    try:
        yield
    finally:
        _signal_state["shield"] -= 1


@contextlib.contextmanager
def signals_stop_safely():
    """SIGINT and SIGTERM stop the mission safely (``on_stop_signal``) for the whole life of the
    command, from before its set-up to after its result is written: installed first, restored
    last, so no signal ever meets the default action (death, no result) while anything runs."""
    from vehicle_sim.cli.args import catch_stop_signals
    _signal_state.update(interrupted=False, shield=0)
    restore = catch_stop_signals(on_stop_signal)
    try:
        yield
    finally:
        restore()
        # a mission flown later in this process (the in-process API, a test) starts unasked
        _signal_state.update(interrupted=False, shield=0)


def _freeze(m) -> None:
    """Step 1: the stream holds each vehicle where it is (zero velocity)."""
    if m._stream is None:
        return
    hold = np.array(m._stream[0], dtype=float, copy=True)
    for link in m.fleet:
        if link.ned is not None:
            hold[link.instance] = (link.ned[1], link.ned[0])    # scenario x = east, y = north
    m._stream = (hold, np.zeros_like(hold))
    m._resend(force=True)


def sprayers_off(m, links) -> dict[int, int | None]:
    """Step 2: DO_SET_ACTUATOR off to every link, each retried until its ACK; the result per
    vehicle (None: no ACK)."""
    m.spray[:] = False
    m._spray_pending.clear()
    try:
        m._commands(links, MAV_CMD_DO_SET_ACTUATOR, *SPRAYER_OFF, what="sprayer off",
                    ok=ANY_RESULT)
    except RuntimeError:                     # mission.LinkError: no ACK from some, reported below
        pass
    return {l.instance: l.acks.get(MAV_CMD_DO_SET_ACTUATOR) for l in links}


def safe_stop(m, why: str) -> dict:
    """Steps 1-3 on every vehicle of mission ``m`` still answering, shielded; the report."""
    with shielded():
        wall0 = time.monotonic()
        links = [l for l in m._alive() if l.last_heartbeat_wall is not None]   # ever answered
        _freeze(m)
        acks = sprayers_off(m, links)
        confirmed = sorted(k for k, r in acks.items() if r == MAV_RESULT_ACCEPTED)
        unconfirmed = {k: r for k, r in sorted(acks.items()) if r != MAV_RESULT_ACCEPTED}
        if unconfirmed:
            log(m.cfg, f"WARNING: sprayer off NOT confirmed on vehicle(s) {unconfirmed} "
                       "(vehicle: MAV_RESULT, None = no ACK): check those pumps")
        elif links:
            log(m.cfg, f"sprayers off, confirmed by every vehicle ({len(confirmed)})")
        m._hold_all()
        return {"why": why, "sprayer_off_ack": {str(k): r for k, r in sorted(acks.items())},
                "confirmed": confirmed, "unconfirmed": {str(k): r for k, r in unconfirmed.items()},
                "wall_s": round(time.monotonic() - wall0, 3)}
