"""One compile of each numba kernel per test session, shared by the pytest-xdist workers.

numba's on-disk cache (``cache=True``, keyed by vehicle_sim/world/_jit_cache.py) is shared by
every process, but numba does not lock it: two workers that meet the same uncached function both
compile it (the core's cold compile is ~115 CPU s, and every worker used to pay it in full on a
fresh clone).  ``install()`` wraps numba's ``Dispatcher.compile`` in an exclusive file lock beside
that function's cache index: the first worker compiles and saves, the other waits on the lock and
then loads what was saved.  Two workers warming up in different orders (``warm_up``) so compile
different kernels at the same time.

Why no deadlock: a process holds the locks of the functions on its current compile chain only
(a function's compile compiles its callees inside it), so a wait goes from a caller to a callee;
numba's call graphs are acyclic.  Inside one process numba's own global compiler lock is taken
first, so its threads never wait on each other's file locks; a nested compile of a function whose
lock this process already holds (another signature, a recursion) does not take it again.
"""
from __future__ import annotations

import fcntl

_HELD: set[str] = set()


def install() -> None:
    """Wrap ``Dispatcher.compile`` once per process (idempotent)."""
    from numba.core import caching, dispatcher
    from numba.core.compiler_lock import global_compiler_lock

    original = dispatcher.Dispatcher.compile
    if getattr(original, "_swarmfire_shared", False):
        return

    def compile(self, sig):
        with global_compiler_lock:
            cache = self._cache
            index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
            if not isinstance(cache, caching.Cache) or index is None or index + ".lock" in _HELD:
                return original(self, sig)       # no disk cache (cache=False), or ours already
            path = index + ".lock"
            try:
                f = open(path, "a")
            except OSError:                      # read-only cache: numba falls back itself
                return original(self, sig)
            with f:
                fcntl.flock(f, fcntl.LOCK_EX)    # waits while another process compiles it
                _HELD.add(path)
                try:
                    return original(self, sig)   # loads from the cache if the other saved it
                finally:
                    _HELD.discard(path)          # closing the file releases the lock

    compile._swarmfire_shared = True
    dispatcher.Dispatcher.compile = compile
