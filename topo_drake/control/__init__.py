"""Control in topology coordinates as Drake systems (paper Sec. III-C, IV).

- ``task_map``: the TopologyTaskMap LeafSystem, Gamma(p) = (w_1..w_l, d, c, r) and J_Gamma(p).
- ``controllers``: differential-IK (default) and Jacobian-transpose controllers.
- ``diagram``: the composed diagram (controller -> MultibodyPositionToGeometryPose ->
  SceneGraph -> task map -> controller), built once and run by a Drake Simulator.

Importing a submodule loads pydrake; this package itself only names the controllers
(``CONTROLLERS``, resolved on first use), so that the command line lists them cheaply.
"""

from topo_drake.registry import Registry

#: Controller classes ``cls(scene, params)`` by name (the first is the default).
CONTROLLERS = Registry("controller")
CONTROLLERS.register("diffik", "topo_drake.control.controllers:DiffIKController")
CONTROLLERS.register("jt", "topo_drake.control.controllers:JacobianTransposeController")
