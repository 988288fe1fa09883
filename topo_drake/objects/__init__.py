"""The built-in test objects: procedural meshes of objects with holes, in metres, z up.

The paper (Sec. IV, Fig. 5 and 6) evaluates on a chair, scissors, a double torus, a toy and a
cup; ``shapes`` builds watertight stand-ins of those (plus a torus and the genus-0 controls
``sphere`` and ``box``) from ``primitives`` joined by manifold3d booleans, and ``library``
lists them with the two real YCB scans vendored in ``models/objects/ycb/``.

Each object documents its expected first Betti number ``expected_b1`` as a filled solid: the
number of tunnel loops a hand can close around (a watertight genus-g solid has b1 = g).
``topo_drake.holes`` gives a closed curve threaded through each of those holes.
``models/objects/README.md`` lists the measured stable edge-limit ranges.

Usage::

    from topo_drake.objects import get_mesh, OBJECTS, object_names, describe_objects
    mesh = get_mesh("cup", scale=0.6)    # trimesh.Trimesh, watertight, metres

Regenerate the committed meshes (``models/objects/<name>.obj``, exactly what
``get_mesh(name)`` returns)::

    python -m topo_drake.objects --write models/objects

Only trimesh, numpy and manifold3d (through ``trimesh.boolean``) are used here.
"""

from topo_drake.objects.library import (
    MODELS_DIR,
    OBJECTS,
    ObjectSpec,
    describe_objects,
    get_mesh,
    mesh_path,
    object_names,
    write_meshes,
)
from topo_drake.objects.shapes import CUP_SCALE_RANGE, check_scale

__all__ = [
    "CUP_SCALE_RANGE",
    "MODELS_DIR",
    "OBJECTS",
    "ObjectSpec",
    "check_scale",
    "describe_objects",
    "get_mesh",
    "mesh_path",
    "object_names",
    "write_meshes",
]
