"""tests/shared_compile.py: a process that meets a numba function another process is compiling
waits for it and loads the saved result instead of compiling it again (the xdist workers' shared
warm-up, tests/conftest.py).  Deterministic: this test holds the function's lock, waits until the
child is seen blocked on it (/proc/locks), then compiles and saves the function itself."""
from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import shared_compile

KERNEL = '''
from vehicle_sim.world import _jit_cache  # noqa: F401  (the project's cache directory)
from numba import njit


@njit(cache=True)
def twice(x):
    return 2 * x
'''

CHILD = '''
import sys
sys.path[:0] = [{tests!r}, {kdir!r}]
import shared_compile
shared_compile.install()
import kernel
assert kernel.twice(21) == 42
print(sum(kernel.twice.stats.cache_hits.values()), sum(kernel.twice.stats.cache_misses.values()))
'''


def _blocked_on(inode: int) -> bool:
    """A FLOCK waiter ("->" line) on the file with this inode, per /proc/locks."""
    for line in Path("/proc/locks").read_text().splitlines():
        f = line.split()
        if "->" in f and "FLOCK" in f and f[-3].endswith(f":{inode}"):
            return True
    return False


@pytest.mark.skipif(not Path("/proc/locks").exists(), reason="needs Linux's /proc/locks")
def test_a_waiting_process_loads_what_the_first_compiled(tmp_path, monkeypatch):
    kdir = tmp_path / "k"
    kdir.mkdir()
    (kdir / "kernel.py").write_text(KERNEL)
    monkeypatch.syspath_prepend(str(kdir))
    import kernel
    lock = kernel.twice._cache._cache_file._index_path + ".lock"
    child_src = CHILD.format(tests=str(Path(__file__).parent), kdir=str(kdir))
    with open(lock, "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX)             # "another worker is compiling it"
        child = subprocess.Popen([sys.executable, "-c", child_src], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True, env=os.environ.copy())
        try:
            inode = os.fstat(held.fileno()).st_ino
            deadline = time.monotonic() + 60
            while not _blocked_on(inode):
                assert child.poll() is None, child.communicate()
                assert time.monotonic() < deadline, "the child never waited on the lock"
                time.sleep(0.05)
            shared_compile._HELD.add(lock)           # ours: this process compiles without it
            try:
                assert kernel.twice(1) == 2          # compiled here and saved to the cache
            finally:
                shared_compile._HELD.discard(lock)
            assert sum(kernel.twice.stats.cache_misses.values()) == 1
        finally:
            fcntl.flock(held, fcntl.LOCK_UN)
        out, err = child.communicate(timeout=120)
    assert child.returncode == 0, err
    hits, misses = map(int, out.split())
    assert (hits, misses) == (1, 0)                  # loaded, not compiled again
