"""The grasp-control diagram of DESIGN.md, built once and reused for every loop segment.

```
 controller --q--> MultibodyPositionToGeometryPose --poses--> SceneGraph --query--+
     ^                                                                            |
     +---- Gamma, J_Gamma ---- TopologyTaskMap <------------------- q ------------+
```

``GraspDiagram.run(target, q0)`` resets the controller state to q0 and the task map's
segment parameter to ``target``, then advances a Drake Simulator until the windings stop
improving (the paper's rule: the gain over the last ``window`` = 200 iterations is below
``min_gain``), the controller is stuck, or ``max_iterations``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.rendering import MultibodyPositionToGeometryPose
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus

from topo_drake.control.controllers import ControllerParams, make_controller
from topo_drake.control.task_map import TopologyTaskMap
from topo_drake.scene import HandScene


@dataclass(frozen=True)
class StopRule:
    """When the controller stops (paper Sec. IV).

    window: iterations over which the winding gain is measured (paper: 200).
    min_gain: a gain (max over the curves, turns) below this is insignificant.
    max_iterations: iteration cap. stuck_iterations: consecutive stuck steps that stop it.
    max_penetration: the run returns the last iterate whose hand-object signed distance is
        above -max_penetration (m): a linearised safety filter can overshoot by a millimetre
        or two where the closest features of two convex pieces switch.
    """

    window: int = 200
    min_gain: float = 0.01
    max_iterations: int = 1500
    stuck_iterations: int = 25
    max_penetration: float = 0.001

    @classmethod
    def from_dict(cls, data: dict | None) -> "StopRule":
        """A stop rule from a scenario's ``controller.stop_rule`` mapping (missing keys: defaults)."""
        from topo_drake.control.controllers import _known_keys

        return cls(**_known_keys(cls, data or {}, "stop_rule keys"))


@dataclass
class ControlRun:
    """Result of one controller run: final q (nq,) (the last iterate within the penetration
    tolerance), iterations, stop reason, windings (n, l) up to that iterate, seconds."""

    q: np.ndarray
    iterations: int
    reason: str
    windings: np.ndarray
    seconds: float


class GraspDiagram:
    """The scene (hand + object) and the control loop as one Drake diagram.

    Args:
        object_mesh: trimesh.Trimesh of the object (world coordinates, metres).
        hand: hand registry name. controller: "diffik" or "jt".
        params: ControllerParams (default: the scenario's ``controller.params``).
        decomposition: precomputed convex decomposition.
        scenario: systems/ scenario name or path (default: the hand's); its ``controller``
            section gives the default
            gains and stop rule, its ``planner`` section the approach planner's options.
        meshcat: add a Meshcat visualizer.
    """

    def __init__(self, object_mesh, hand: str = "barrett", controller: str = "diffik",
                 params: ControllerParams | None = None, decomposition=None,
                 scenario: str | None = None, meshcat: bool = False):
        builder = DiagramBuilder()
        self.scene = HandScene(object_mesh, scenario, hand=hand, decomposition=decomposition,
                               builder=builder, connect_plant_poses=False, meshcat=meshcat)
        config = self.scene.scenario.controller or {}
        if params is None:
            params = ControllerParams.from_dict(config.get("params"))
        self.stop_rule = StopRule.from_dict(config.get("stop_rule"))
        self.planner_options = dict(self.scene.scenario.planner or {})
        plant, sg = self.scene.plant, self.scene.scene_graph
        to_pose = builder.AddSystem(MultibodyPositionToGeometryPose(plant))
        to_pose.set_name("position_to_geometry_pose")
        builder.Connect(to_pose.get_output_port(), sg.get_source_pose_port(plant.get_source_id()))
        self.task_map = builder.AddSystem(TopologyTaskMap(self.scene))
        self.controller = builder.AddSystem(make_controller(controller, self.scene, params))
        q_out = self.controller.GetOutputPort("hand_positions")
        builder.Connect(q_out, to_pose.get_input_port())
        builder.Connect(q_out, self.task_map.GetInputPort("hand_positions"))
        builder.Connect(sg.get_query_output_port(), self.task_map.GetInputPort("query_object"))
        builder.Connect(self.task_map.GetOutputPort("task_coordinates"),
                        self.controller.GetInputPort("task_coordinates"))
        builder.Connect(self.task_map.GetOutputPort("task_jacobian"),
                        self.controller.GetInputPort("task_jacobian"))
        builder.Connect(self.task_map.GetOutputPort("collision_pairs"),
                        self.controller.GetInputPort("collision_pairs"))
        self.diagram = builder.Build()
        self.diagram.set_name("topology_grasp_diagram")
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self.controller_context = self.controller.GetMyMutableContextFromRoot(self.context)
        self.task_map_context = self.task_map.GetMyMutableContextFromRoot(self.context)
        self.sg_context = sg.GetMyContextFromRoot(self.context)
        self.hand = self.scene.hand

    # ------------------------------------------------------------------ configuration
    def set_q(self, q) -> None:
        """Put the hand at plant positions q (nq,) in the diagram and the scene's plant context."""
        self.controller.set_state(self.controller_context, q)
        self.scene.set_positions(q)

    def query_object(self):
        """SceneGraph QueryObject at the diagram's current q."""
        return self.scene.scene_graph.get_query_output_port().Eval(self.sg_context)

    def signed_distance(self, q, max_distance: float, include_self: bool = False):
        """Scene signed distances (``SignedDistanceResult``) at q (nq,)."""
        self.set_q(q)
        return self.scene.signed_distance(max_distance, query_object=self.query_object(),
                                          include_self=include_self)

    def task_coordinates(self, q, target) -> np.ndarray:
        """Gamma(q) (l+3,) for the segment ``target``."""
        self.set_q(q)
        self.task_map.set_target(self.task_map_context, target)
        return self.task_map.GetOutputPort("task_coordinates").Eval(self.task_map_context).copy()

    def show(self, hypothesis) -> None:
        """Publish a hypothesis' final configuration to Meshcat (no-op when headless)."""
        if self.scene.meshcat is None or not getattr(hypothesis, "accepted", False):
            return
        self.set_q(self.scene.q_from(hypothesis.pose, np.asarray(hypothesis.u)))
        self.diagram.ForcedPublish(self.context)

    # ------------------------------------------------------------------ control
    def run(self, target, q0, rule: StopRule | None = None) -> ControlRun:
        """Drive the hand from q0 towards the topology goal around ``target``; see module doc.
        ``rule`` defaults to the scenario's stop rule."""
        rule = self.stop_rule if rule is None else rule
        t0 = time.perf_counter()
        self.context.SetTime(0.0)
        self.set_q(q0)
        self.task_map.set_target(self.task_map_context, target)
        l = self.task_map.num_windings
        gamma_port = self.task_map.GetOutputPort("task_coordinates")
        distance_port = self.task_map.GetOutputPort("min_distance")
        history: list[np.ndarray] = []
        state = {"reason": "iteration cap", "stuck": 0, "safe": np.asarray(q0, dtype=np.float64).copy(),
                 "safe_index": 0}

        def monitor(root_context):
            history.append(gamma_port.Eval(self.task_map_context)[:l].copy())
            if distance_port.Eval(self.task_map_context)[0] >= -rule.max_penetration:
                state["safe"] = self.controller.get_q(self.controller_context)
                state["safe_index"] = len(history) - 1
            n = self.controller.iterations(self.controller_context)
            if n == 0:
                return EventStatus.Succeeded()
            state["stuck"] = 0 if self.controller.last_step_ok(self.controller_context) else state["stuck"] + 1
            if state["stuck"] >= rule.stuck_iterations:
                state["reason"] = "stuck"
                return EventStatus.ReachedTermination(self.controller, "stuck")
            if len(history) > rule.window and np.max(history[-1] - history[-1 - rule.window]) < rule.min_gain:
                state["reason"] = "converged"
                return EventStatus.ReachedTermination(self.controller, "converged")
            return EventStatus.Succeeded()

        self.simulator.set_monitor(monitor)
        try:
            self.simulator.Initialize()
            self.simulator.AdvanceTo(rule.max_iterations * self.controller.params.period)
        finally:
            self.simulator.clear_monitor()
        return ControlRun(q=state["safe"], iterations=self.controller.iterations(self.controller_context),
                          reason=state["reason"], windings=np.array(history[: state["safe_index"] + 1]),
                          seconds=time.perf_counter() - t0)
