"""Shared timing helper of the benchmark scripts (run them as ``python scripts/bench_*.py``)."""

from __future__ import annotations

import time
from collections.abc import Callable


def best_of(function: Callable[[], object], repeats: int) -> float:
    """Fastest of ``repeats`` wall-clock runs of ``function`` (seconds)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def simd_level() -> str:
    """The widest x86 SIMD extension the CPU reports (``/proc/cpuinfo`` flags): avx512f, avx2,
    avx, sse4_2, or the machine name elsewhere."""
    import platform

    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as cpuinfo:
            flags = next((line.split(":", 1)[1].split() for line in cpuinfo
                          if line.startswith("flags")), [])
    except OSError:
        flags = []
    for level in ("avx512f", "avx2", "avx", "sse4_2"):
        if level in flags:
            return level
    return platform.machine()


def machine_line() -> str:
    """CPU count, SIMD level and the 1 / 5 / 15 min load averages, for a benchmark's header."""
    import os

    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    return f"{os.cpu_count()} cores, SIMD up to {simd_level()}, load average {load} (1/5/15 min)"
