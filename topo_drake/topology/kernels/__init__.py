"""Compiled inner loops of the topology pipeline (numba, cached on disk).

Each kernel is a sequential loop that numpy vectorization expresses badly or not at all:
the edges and triangles of the tetrahedralization (``mesh``), union-find for the spanning
forests and the walk down the dual tree for the outside levels (``forests``), the column
reduction of the persistence matrix and the pass over its pivot rows that gives the H1
annotation (``reduction``), and the candidate cycles of shortest-path trees (``paths``).
The kernels are compiled for fixed argument types when this package is first imported
(``cache=True``: numba keeps the machine code beside these files, or in its user cache
directory / ``NUMBA_CACHE_DIR`` when the package directory is read-only; with no writable
directory at all, each process compiles them again), so no timing of the pipeline includes
a compilation.

Conventions: ids are int64, -1 stands for "none"; rows of a column are kept sorted
ascending, so a column's pivot (its youngest row) is its last entry.
"""

from topo_drake.topology.kernels.forests import kruskal, root_path_minimum
from topo_drake.topology.kernels.mesh import tetrahedra_edges, tetrahedra_faces
from topo_drake.topology.kernels.paths import tree_candidates
from topo_drake.topology.kernels.reduction import annotate, reduce_columns

__all__ = [
    "annotate",
    "kruskal",
    "reduce_columns",
    "root_path_minimum",
    "tetrahedra_edges",
    "tetrahedra_faces",
    "tree_candidates",
]
