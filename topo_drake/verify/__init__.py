"""Verification of grasp hypotheses: an escape search (the definition of a cage) and a Drake
contact simulation (does the hand hold the object under gravity and shaking).

- ``escape``: OMPL SE(3) escape search of the object from the frozen hand.
- ``plant``, ``hold``: the SAP hold test; ``settings``: its physics in one place.
- ``summary``: verdict shares and the ROC AUC of the Gauss linking score.
- ``verifier``: per-process verifier and the worker pool.
"""

from topo_drake.verify.settings import PhysicsSettings, finger_targets, object_inertia  # noqa: F401
