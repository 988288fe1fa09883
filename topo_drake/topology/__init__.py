"""Topology of point clouds (paper Sec. III-A).

``complex``: the filtered Delaunay complex; ``homology``: Z/2 Betti numbers; ``persistence``:
H1 persistence pairs and the H1 annotation; ``edge_limit``: the automatic edge limit;
``basis``: a shortest H1 basis (the loops); ``frames``: per-segment frames and the hand-size
filter; ``loops``: the pipeline from points to loops; ``plot``: figures (matplotlib, lazy).
"""

from topo_drake.topology.basis import Loop, shortest_loops
from topo_drake.topology.complex import DelaunayFiltration, FilteredComplex, filtered_delaunay
from topo_drake.topology.edge_limit import ScaleChoice, auto_edge_limit
from topo_drake.topology.frames import (
    SegmentFrames,
    graspable_filter,
    min_inner_diameter,
    segment_frames,
)
from topo_drake.topology.homology import BettiCurve, betti_curve, betti_numbers
from topo_drake.topology.loops import PAPER_EPSILON, LoopsResult, find_loops
from topo_drake.topology.persistence import Annotation, Persistence, annotation, h1_persistence

__all__ = [
    "Annotation",
    "BettiCurve",
    "DelaunayFiltration",
    "FilteredComplex",
    "Loop",
    "LoopsResult",
    "PAPER_EPSILON",
    "Persistence",
    "ScaleChoice",
    "SegmentFrames",
    "annotation",
    "auto_edge_limit",
    "betti_curve",
    "betti_numbers",
    "filtered_delaunay",
    "find_loops",
    "graspable_filter",
    "h1_persistence",
    "min_inner_diameter",
    "segment_frames",
    "shortest_loops",
]
