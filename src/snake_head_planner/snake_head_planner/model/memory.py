"""Process memory: glibc's malloc keeps freed arrays for reuse instead of giving them back.

Two users: the studies' chunks (speed) and the planner node (a flat footprint). A plan
allocates and frees arrays of 0.1-30 MB (frames, dense checks, fits); by default glibc hands
them back to the system (mmap, or a heap trimmed on free) and faults every page in and zeroes
it again on the next use. Measured:

* study chunk: 450,000 page faults for 40,000 curves, a third of the CPU time;
* planner, 120 goals from rest on its worker thread: RSS swung 95-121 MB from goal to goal
  (a soak read it as 135-177 MB "up and down"); with the thresholds below it climbs to its
  working peak in ~40 goals and stays there (157.6-159.8 MB for the next 80), 3 % less CPU.
"""

from __future__ import annotations

import ctypes
from functools import lru_cache

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc mallopt parameters
_MMAP_THRESHOLD = 32 << 20  # bytes: arrays below this come from the heap (glibc's largest default)
_TRIM_THRESHOLD = 1 << 30  # bytes of free heap kept instead of given back to the system


@lru_cache(maxsize=1)
def keep_freed_memory() -> bool:
    """Set glibc's mmap and trim thresholds (once per process) so freed arrays below 32 MB stay
    in the heap for reuse; False where there is no glibc ``mallopt`` (nothing changes)."""
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD)) and bool(mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD))
