"""Freed memory handed back to the system (tracking.io.memory): measured on this process's
resident size, where glibc is."""
import pytest

from tracking.io.memory import _trim, release_free_memory


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) / 1024 for line in f if line.startswith("VmRSS"))


@pytest.mark.skipif(_trim() is None, reason="no glibc malloc_trim here")
def test_freed_heap_blocks_are_given_back():
    blocks = [bytearray(b"x" * 16384) for _ in range(6000)]  # ~100 MB from the heap (below mmap's threshold)
    top = bytearray(b"y" * 16384)  # keeps the heap's top in use: malloc's own trim cannot give back below it
    before = _rss_mb()
    del blocks
    freed = _rss_mb()
    assert release_free_memory()
    after = _rss_mb()
    assert before - freed < 50  # freed, still resident
    assert freed - after > 60  # given back
    assert top[0] == ord("y")
