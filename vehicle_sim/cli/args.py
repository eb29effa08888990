"""argparse value types and options shared by every subcommand (sim, mission, gcs, sitl)."""
from __future__ import annotations

import argparse
import functools
import math
import signal
import sys
import threading

__all__ = ["host_port", "positive", "non_negative", "seed", "port", "count", "non_negative_int",
           "probability", "bounded_count", "failure", "instances", "add_signing_options",
           "signing_key_of", "SEED_MAX", "parse_start_positions", "fleet_autopilots",
           "catch_stop_signals", "fail"]

# The largest seed accepted: numpy.random.SeedSequence takes any non-negative integer, but the
# seed also travels to the child processes of ``swarmfire sitl`` and into result files, and
# 0..2**32-1 is what every other seeded tool (and a MAVLink uint32) can carry.
SEED_MAX = 2 ** 32 - 1


# argparse puts the option in front of these messages ("argument --seed: expected ..."), so
# every bad value ends in a usage line naming the option, exit status 2, and no traceback.
def _checked(convert, what: str, ok):
    """An option type: ``convert(text)`` where ``ok`` of it, else "expected WHAT, got TEXT"."""
    def parse(text: str):
        try:
            v = convert(text)
        except ValueError:
            v = None
        if v is None or not ok(v):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return v
    return parse


_decimal = functools.partial(int, base=10)
# finite numbers (NaN, infinity and words refused)
positive = _checked(float, "a positive number", lambda v: 0 < v < math.inf)
non_negative = _checked(float, "a number >= 0", lambda v: 0 <= v < math.inf)
probability = _checked(float, "a probability in [0, 1]", lambda v: 0 <= v <= 1)
# a mission seed (``numpy.random.SeedSequence`` refuses negative ones with a traceback)
seed = _checked(_decimal, f"an integer seed in 0..{SEED_MAX}", lambda v: 0 <= v <= SEED_MAX)
port = _checked(_decimal, "a UDP port in 1..65535", lambda v: 1 <= v <= 65535)
count = _checked(_decimal, "an integer >= 1", lambda v: v >= 1)     # runs, vehicles, tries ...
# 0 meaning "none" or "automatic" where the option says so
non_negative_int = _checked(_decimal, "an integer >= 0", lambda v: v >= 0)


def bounded_count(high: int):
    """An integer in 1..high (e.g. --tick-copies 1..10)."""
    return _checked(_decimal, f"an integer in 1..{high}", lambda v: 1 <= v <= high)


def _host_port(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host or "127.0.0.1", int(port)


def _failure(text: str) -> tuple[int, float]:
    i, sep, t = text.partition("@")
    return int(i, 10), float(t) if sep else 0.0


def _instances(text: str) -> list[int]:
    return [int(x, 10) for x in text.split(",") if x.strip()]


# ``HOST:PORT`` (or a bare ``PORT`` on 127.0.0.1; port 0 = any free one) -> (host, port)
host_port = _checked(_host_port, "HOST:PORT", lambda hp: 0 <= hp[1] < 65536)
# ``I@T``: vehicle instance I >= 0 stops answering at sim time T >= 0 s (``@T`` optional: 0)
failure = _checked(_failure, "INSTANCE@SIM_S (instance >= 0, time >= 0 s)",
                   lambda it: it[0] >= 0 and 0 <= it[1] < math.inf)
# ``I,J,...``: vehicle instances, each an integer >= 0
instances = _checked(_instances, "vehicle instances like 0,3,5 (each >= 0)",
                     lambda out: bool(out) and min(out) >= 0)


def add_signing_options(p) -> None:
    """``--signing-key HEX`` / ``--signing-key-file FILE``: the same options on sim, mission,
    gcs and sitl (docs/reliability.md)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--signing-key", default=None, metavar="HEX",
                   help="MAVLink 2 signing: 64 hex digits (32-byte key); sign every frame sent and "
                        "accept only frames signed with this key and a fresh timestamp")
    g.add_argument("--signing-key-file", default=None, metavar="FILE",
                   help="the same key read from a file (64 hex digits)")


def signing_key_of(args) -> bytes | None:
    from vehicle_sim.protocol.intake import load_signing_key
    return load_signing_key(getattr(args, "signing_key", None), getattr(args, "signing_key_file", None))


def parse_start_positions(data) -> tuple[list, list]:
    """``--start-positions`` JSON -> ([[x_east_m, y_north_m], ...], [autopilot or None, ...]).

    Each entry is ``[x, y]`` or ``{"x_east_m": x, "y_north_m": y, "autopilot": "ardupilot"}``
    (the autopilot field is optional: a mixed fleet in one file)."""
    if not isinstance(data, list):
        raise ValueError("--start-positions: expected a JSON list, one entry per vehicle")
    xy, ap = [], []
    for i, e in enumerate(data):
        if isinstance(e, dict):
            if not {"x_east_m", "y_north_m"} <= set(e) <= {"x_east_m", "y_north_m", "autopilot"}:
                raise ValueError(f"--start-positions entry {i}: expected x_east_m, y_north_m and "
                                 f"optionally autopilot, got {sorted(e)}")
            x, y, a = e["x_east_m"], e["y_north_m"], e.get("autopilot")
        elif isinstance(e, (list, tuple)) and len(e) == 2:
            (x, y), a = e, None
        else:
            raise ValueError(f"--start-positions entry {i}: expected [x, y] or an object, got {e!r}")
        if not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in (x, y)):
            raise ValueError(f"--start-positions entry {i}: coordinates must be numbers")
        if a is not None and not isinstance(a, str):
            raise ValueError(f"--start-positions entry {i}: autopilot must be a name")
        xy.append([float(x), float(y)])
        ap.append(a)
    return xy, ap


def fleet_autopilots(option: str | None, per_vehicle: list | None, n: int) -> list[str]:
    """One autopilot per vehicle: ``--autopilot`` (one name, or a comma list of n), overridden
    per vehicle by a ``--start-positions`` entry's ``autopilot`` field."""
    from vehicle_sim.sitl.flavour import autopilots_for
    names = autopilots_for(option or "px4", n)
    for i, a in enumerate(per_vehicle or []):
        if a is not None and i < n:
            names[i] = autopilots_for(a, 1)[0]
    return names


def catch_stop_signals(handler):
    """SIGINT and SIGTERM call ``handler()`` from now on (set from the main thread only: Python
    sets signal handlers nowhere else); returns the function that puts the old handlers back."""
    old = {}
    if threading.current_thread() is threading.main_thread():
        for s in (signal.SIGINT, signal.SIGTERM):
            old[s] = signal.signal(s, lambda signum, frame: handler())

    def restore() -> None:
        for s, h in old.items():
            signal.signal(s, h)
    return restore


def fail(command: str, problem, status: int = 2) -> int:
    """Say ``swarmfire COMMAND: PROBLEM`` on stderr; the exit status (2: bad arguments)."""
    print(f"swarmfire {command}: {problem}", file=sys.stderr)
    return status
