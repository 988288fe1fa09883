"""Topological invariants of polylines: winding numbers and Gauss linking integrals.

Paper Sec. II-B (Eq. 1, Eq. 2, the Gauss linking integral) and Sec. III-C (winding of the
orthogonal projection pi_i(alpha) of a control curve onto the plane Pi_i around M_i).
Pure numpy; every hot path is vectorized (no Python loop over points or segment pairs).

* ``winding``: winding numbers of planar polylines (every control iteration);
* ``projected``: winding of the projection of 3-D curves onto a plane (the task map's w_j);
* ``linking`` (kernel: ``linking_kernel``): Gauss linking integrals (scoring);
* ``checks``: validation shared by all of them.

Points are float64 arrays, the last axis holding coordinates: 2-D (..., n, 2), 3-D (n, 3).
A polyline with points X_0..X_{n-1} has the segments X_k -> X_{k+1}; ``closed=True`` adds
the segment X_{n-1} -> X_0 (do not repeat the first point; if you do, the extra segment has
zero length and contributes 0). Degenerate geometry raises
:class:`topo_drake.errors.GeometryError` (never NaN); bad shapes or non-finite values raise
:class:`topo_drake.errors.ParameterError`.
"""

from topo_drake.invariants.checks import DEGENERATE_RTOL
from topo_drake.invariants.linking import gauss_linking, gauss_linking_gradient, gauss_linking_many
from topo_drake.invariants.projected import plane_basis, projected_winding
from topo_drake.invariants.winding import winding_number, winding_number_gradient

__all__ = [
    "DEGENERATE_RTOL",
    "gauss_linking",
    "gauss_linking_gradient",
    "gauss_linking_many",
    "plane_basis",
    "projected_winding",
    "winding_number",
    "winding_number_gradient",
]
