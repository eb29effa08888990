"""Where numba keeps the compiled kernels, keyed by the source of every compiled module.

numba's on-disk cache (``cache=True``) is invalidated only when the file of the cached function
itself changes.  Our compiled loop (mission/link/engine.py) inlines kernels from other files
(every module of vehicle_sim/world, mission/planner/compiled.py), so after an edit of one of those
the cache would silently serve machine code built from the old source.  Keying the cache directory
by a hash of all of them makes an edit anywhere a fresh compile.  Import this module before any
``@njit(cache=True)`` decorator runs (each compiled module does, first).
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

__all__ = ["CACHE_DIR"]

_ROOT = Path(__file__).resolve().parents[2]
# every module a compiled function may inline, as glob patterns (a new module is covered without
# a list to keep); ellipse.py: _kernels compiles its FLAT_RATIO, NORMAL_MIN, S_MAX and
# BISECTIONS in as constants; objective.py: the batched env (mission/env/batch.py) inlines its
# reward
_SOURCES = ("vehicle_sim/world/*.py", "mission/planner/*.py", "mission/link/engine.py",
            "mission/env/objective.py", "mission/env/batch.py")


def _digest() -> str:
    h = hashlib.sha256(numba.__version__.encode())
    for pattern in _SOURCES:
        for path in sorted(_ROOT.glob(pattern)):
            h.update(path.relative_to(_ROOT).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _cache_dir() -> Path:
    """$SWARMFIRE_NUMBA_CACHE, else $XDG_CACHE_HOME (~/.cache)/swarmfire/numba, then the digest."""
    root = os.environ.get("SWARMFIRE_NUMBA_CACHE")
    if not root:
        root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "swarmfire/numba"
    return Path(root) / _digest()


CACHE_DIR = _cache_dir()
try:
    CACHE_DIR.mkdir(parents=True, exist_ok=True)
    numba.config.CACHE_DIR = str(CACHE_DIR)
except OSError:          # read-only home: numba falls back to its own locations
    pass
