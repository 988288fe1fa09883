"""Memory guard: refuse work that would need more memory than the machine has, before allocating.

Estimates are per point and were measured with ``benchmarks/large_clouds.py`` (peak resident
set size over the point count): the topology stage (scipy's Delaunay, the filtration, the
persistence and the shortest-loop search) peaked at 5.4-5.5 GB for the 10^6-point torus, cup
and double torus with ``--no-downsample`` (torus: 0.6 GB at 10^5, 2.3 GB at 4 x 10^5, linear
in the point count), about 5.5 kB per point; the guard allows 6.5 kB. Loading (sampling a
mesh in chunks, noise, voxel grid) takes about 100 bytes per point beyond the (N, 3) float64
array itself.
"""

from __future__ import annotations

import os

from topo_drake.errors import ParameterError

TOPOLOGY_BYTES_PER_POINT = 6_500
LOAD_BYTES_PER_POINT = 24 + 100


def available_bytes() -> int:
    """Memory this process may still use: MemAvailable, capped by a cgroup limit if one is set."""
    avail = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    if avail is None:
        avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    try:
        with open("/sys/fs/cgroup/memory.max") as f:
            limit = f.read().strip()
        with open("/sys/fs/cgroup/memory.current") as f:
            used = int(f.read().strip())
        if limit != "max":
            avail = min(avail, int(limit) - used)
    except (OSError, ValueError):
        pass
    return int(avail)


def _size(n: float) -> str:
    for unit, step in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= step:
            return f"{n / step:.1f} {unit}"
    return f"{n / 1e3:.0f} kB"


def require(n_bytes: float, what: str) -> None:
    """Raise ParameterError when ``n_bytes`` exceed the memory available now."""
    avail = available_bytes()
    if n_bytes > avail:
        raise ParameterError(
            f"{what} would need about {_size(n_bytes)} of memory; {_size(avail)} are available"
        )
