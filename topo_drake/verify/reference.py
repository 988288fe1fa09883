"""Grasps planned from a view, checked against the object the camera saw a part of.

A hypothesis planned from one camera view avoids what the planner was given: the seen
surface and the view's shadow (``topo_drake.shadow``). When the object's full mesh is known
(a built-in object, a mesh file, the YCB scan), each final hand is measured against it
(``topo_drake.penetration``: the deepest point of the hand's collision shapes inside the
mesh), and the escape search and hold tests run against that mesh, its own convex pieces and
its mass, since that is the object a robot would hold. Those pieces are finer than the
planner's (``Scenario.object.reference_vhacd``): a hand planned from a view ends touching the
object, and coarse pieces that stand out of the mesh by millimetres would put it inside them.
"""

from __future__ import annotations


def check_against_reference(
    hypotheses,
    reference_mesh,
    scenario,
    options=None,
    workers: int = 1,
    progress: bool = False,
    penetration: bool = True,
) -> list:
    """Measure every hypothesis against ``reference_mesh`` (trimesh, the grasps' world frame).

    Sets each hypothesis's ``reference_penetration`` (m; not with ``penetration`` False, for
    an open surface such as a view's) and, with ``options``
    (``VerifyOptions``), its ``verification`` against the mesh's convex pieces (V-HACD with the
    scenario's ``object.reference_vhacd``, finer than the planner's pieces) over ``workers``
    processes.

    Args:
        hypotheses: list of ``GraspHypothesis`` (accepted, with pose and u).
        scenario: the ``Scenario`` the grasps were made with (its hand, V-HACD, physics).
    Returns:
        the ``penetration.Penetration`` of each hypothesis, in order (empty without
        ``penetration``).
    """
    from topo_drake.penetration import hypotheses_penetration

    pen = hypotheses_penetration(hypotheses, reference_mesh, scenario.hand) if penetration else []
    for h, p in zip(hypotheses, pen):
        h.reference_penetration = float(p.depth)
    if options is not None and hypotheses:
        from topo_drake.collision import convex_decomposition
        from topo_drake.verify.verifier import verify_hypotheses

        pieces = convex_decomposition(reference_mesh, scenario.object.reference_vhacd)
        found = verify_hypotheses(hypotheses, reference_mesh, pieces, scenario, options, workers, progress)
        for h, v in zip(hypotheses, found):
            h.verification = v
    return pen
