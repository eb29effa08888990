"""argparse value types and options shared by every subcommand (sim, mission, gcs, sitl)."""
from __future__ import annotations

import argparse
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


def host_port(text: str, default_host: str = "127.0.0.1") -> tuple[str, int]:
    """``HOST:PORT`` (or a bare ``PORT`` on 127.0.0.1; port 0 = any free one) -> (host, port),
    with a clear error naming the bad value."""
    host, sep, port = text.rpartition(":")
    if not sep:
        host = default_host
    try:
        p = int(port)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}") from None
    if not 0 <= p < 65536:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host or default_host, p


# argparse puts the option in front of these messages ("argument --seed: expected ..."), so
# every bad value ends in a usage line naming the option, exit status 2, and no traceback.

def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        return float("nan")
    return v


def _integer(text: str, what: str) -> int:
    try:
        return int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None


def positive(text: str) -> float:
    """A finite number > 0 (NaN, infinity and words refused)."""
    v = _number(text)
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def non_negative(text: str) -> float:
    """A finite number >= 0."""
    v = _number(text)
    if not (v >= 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return v


def probability(text: str) -> float:
    """A probability in [0, 1]."""
    v = _number(text)
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a probability in [0, 1], got {text!r}")
    return v


def seed(text: str) -> int:
    """A mission seed: an integer in 0..2**32-1 (``numpy.random.SeedSequence`` refuses negative
    ones with a traceback)."""
    v = _integer(text, f"an integer seed in 0..{SEED_MAX}")
    if not 0 <= v <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"expected an integer seed in 0..{SEED_MAX}, got {text!r}")
    return v


def port(text: str) -> int:
    """A UDP port, 1..65535."""
    v = _integer(text, "a UDP port in 1..65535")
    if not 1 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"expected a UDP port in 1..65535, got {text!r}")
    return v


def count(text: str) -> int:
    """A count >= 1 (runs, vehicles, tries, copies ...)."""
    v = _integer(text, "an integer >= 1")
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return v


def non_negative_int(text: str) -> int:
    """An integer >= 0 (0 meaning "none" or "automatic" where the option says so)."""
    v = _integer(text, "an integer >= 0")
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return v


def bounded_count(high: int):
    """An integer in 1..high (e.g. --tick-copies 1..10)."""
    def parse(text: str) -> int:
        v = _integer(text, f"an integer in 1..{high}")
        if not 1 <= v <= high:
            raise argparse.ArgumentTypeError(f"expected an integer in 1..{high}, got {text!r}")
        return v
    parse.__name__ = f"count_1_to_{high}"
    return parse


def failure(text: str) -> tuple[int, float]:
    """``I@T``: vehicle instance I >= 0 stops answering at sim time T >= 0 s (``@T`` optional: 0)."""
    i, sep, t = text.partition("@")
    try:
        inst, at = int(i, 10), float(t) if sep else 0.0
    except ValueError:
        inst, at = -1, math.nan
    if inst < 0 or not (at >= 0 and math.isfinite(at)):
        raise argparse.ArgumentTypeError(f"expected INSTANCE@SIM_S (instance >= 0, time >= 0 s), "
                                         f"got {text!r}")
    return inst, at


def instances(text: str) -> list[int]:
    """``I,J,...``: vehicle instances, each an integer >= 0."""
    try:
        out = [int(x, 10) for x in text.split(",") if x.strip()]
    except ValueError:
        out = []
    if not out or any(i < 0 for i in out):
        raise argparse.ArgumentTypeError(f"expected vehicle instances like 0,3,5 (each >= 0), "
                                         f"got {text!r}")
    return out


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
            unknown = set(e) - {"x_east_m", "y_north_m", "autopilot"}
            if unknown or "x_east_m" not in e or "y_north_m" not in e:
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
