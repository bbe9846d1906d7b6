"""Handing freed memory back to the operating system.

glibc's malloc keeps freed blocks for reuse, and once a large array has been freed it
serves the next large ones from its heap instead of fresh pages (its mmap threshold
rises), so the resident memory of a process stays at its highest even when most of it
is free: a 3-h simulated session's construction (a survey pass over the whole session)
left ~80 MB resident that nothing used, under the session's whole play and its report.
``malloc_trim(0)`` returns every free page of the heap. Elsewhere (no glibc) nothing
happens.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import functools


@functools.cache
def _trim():
    """glibc's ``malloc_trim``, or None where there is none."""
    name = ctypes.util.find_library("c")
    try:
        return ctypes.CDLL(name).malloc_trim if name else None
    except (OSError, AttributeError):
        return None


def release_free_memory() -> bool:
    """Return the heap's free pages to the system (after a large transient allocation has
    been freed); True when it could (glibc), False elsewhere. Costs ~ms; nothing else
    changes."""
    trim = _trim()
    if trim is None:
        return False
    trim(0)
    return True
