"""Planning-aware grasps in a robot cell: a depth camera, a table, a KUKA iiwa with the
Barrett hand, executed in physics (``topo-drake pick``).

Modules, in the order data flows: ``scenario`` (the typed cell scenario), ``station`` (the
models on a MultibodyPlant, the object's stable pose, cameras, PD actuators),
``perception`` (depth -> world points -> table removal), ``reach`` (planning model and IK),
``motion`` (OMPL joint paths, straight segments, Toppra), ``execute`` (the pick in physics),
``grasps`` (pre-grasp poses, pre-shapes and the table for the hand), ``results``
(what a pick did), ``pick`` (the pipeline), ``command`` (the CLI).
"""
