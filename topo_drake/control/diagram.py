"""The grasp-control diagram, built once and reused for every loop segment.

```
 controller --q--> MultibodyPositionToGeometryPose --poses--> SceneGraph --query--+
     ^        |                                                                   |
     |        +--q--> VectorLogSink (one sample per control iteration)            |
     +---- Gamma, J_Gamma ---- TopologyTaskMap <------------------- q ------------+
```

``GraspDiagram.run(target, q0)`` resets the controller state to q0 and the task map's
segment parameter to ``target``, then advances a Drake Simulator until the stop rule
(``topo_drake.control.stop_rule``) ends the run: the grasp has settled (default: windings,
plane distance and collision term within small bands over the last iterations; the paper's
rule: the winding gain over the last 200 control iterations is below ``min_gain``), the
controller is stuck, or ``max_iterations``. The q of every control iteration (the
controller's own periodic update) is logged by a ``VectorLogSink`` sampled at the
controller's period (``control_iterates``), and the rule takes one record per logged
sample, however many simulator steps a visualizer's publish events add between them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import LogVectorOutput

from topo_drake.control.controllers import ControllerParams, make_controller
from topo_drake.control.stop_rule import Handover, StopMonitor, StopRule
from topo_drake.control.task_map import TopologyTaskMap
from topo_drake.scenario import load_scenario, scenario_for
from topo_drake.scene import HandScene

__all__ = ["ControlRun", "GraspDiagram", "StopRule"]


@dataclass
class ControlRun:
    """Result of one controller run: final q (nq,) (the last iterate within the penetration
    tolerance), its control iteration ``index``, iterations run, stop reason, windings (index+1, l)
    (turns) up to that iterate, seconds."""

    q: np.ndarray
    iterations: int
    reason: str
    windings: np.ndarray
    seconds: float
    index: int = 0


class GraspDiagram:
    """The scene (hand + object) and the control loop as one Drake diagram.

    Args:
        object_mesh: trimesh.Trimesh of the object (world coordinates, metres).
        hand: hand registry name (default: the scenario's). controller: "diffik" or "jt".
        params: ControllerParams (default: the scenario's ``controller``).
        decomposition: precomputed convex decomposition.
        scenario: a Scenario, a built-in scenario name or a YAML path (default: the hand's); it
            gives the default gains, the stop rule, the task map's signed-distance support and
            the planner options.
        meshcat: add a Meshcat visualizer (True starts a server, or pass a Meshcat).
        meshcat_params: that visualizer's MeshcatVisualizerParams (publish period etc.).
    """

    def __init__(
        self,
        object_mesh,
        hand: str | None = None,
        controller: str = "diffik",
        params: ControllerParams | None = None,
        decomposition=None,
        scenario=None,
        meshcat=False,
        meshcat_params=None,
    ):
        builder = DiagramBuilder()
        scenario = load_scenario(scenario_for(hand, scenario))
        self.scene = HandScene(
            object_mesh,
            scenario,
            hand=hand,
            decomposition=decomposition,
            builder=builder,
            meshcat=meshcat,
            meshcat_params=meshcat_params,
        )
        self.scenario = scenario
        params = (params if params is not None else scenario.controller).check()
        self.stop_rule = scenario.stop_rule
        self.planner_options = scenario.planner.to_kwargs()
        sg = self.scene.scene_graph
        support = scenario.signed_distance
        self.task_map = builder.AddSystem(
            TopologyTaskMap(
                self.scene, d0=support.collision_distance, safety_distance=support.safety_distance
            )
        )
        self.controller = builder.AddSystem(make_controller(controller, self.scene, params))
        q_out = self.controller.GetOutputPort("hand_positions")
        builder.Connect(q_out, self.scene.get_positions_input_port())
        builder.Connect(q_out, self.task_map.GetInputPort("hand_positions"))
        builder.Connect(sg.get_query_output_port(), self.task_map.GetInputPort("query_object"))
        for name in ("task_coordinates", "task_jacobian", "collision_pairs"):
            builder.Connect(self.task_map.GetOutputPort(name), self.controller.GetInputPort(name))
        self.q_logger = LogVectorOutput(q_out, builder, params.period)
        self.q_logger.set_name("control_iterates")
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
        return self.scene.signed_distance(
            max_distance, query_object=self.query_object(), include_self=include_self
        )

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
    def run(self, target, q0, rule: StopRule | None = None, handover: Handover | None = None) -> ControlRun:
        """Drive the hand from q0 towards the topology goal around ``target``; see module doc.
        ``rule`` defaults to the scenario's stop rule; ``handover``: stop a stalled run early
        (``stop_rule.Handover``, for a run a retry follows)."""
        rule = self.stop_rule if rule is None else rule
        t0 = time.perf_counter()
        self.context.SetTime(0.0)
        self.set_q(q0)
        self.task_map.set_target(self.task_map_context, target)
        log = self.q_logger.FindMutableLog(self.context)
        log.Clear()
        gamma_port = self.task_map.GetOutputPort("task_coordinates")
        distance_port = self.task_map.GetOutputPort("min_distance")
        stop = StopMonitor(rule, handover)
        controller, ctx, tm_ctx = self.controller, self.controller_context, self.task_map_context

        def monitor(root_context):
            # Record k is taken when the log holds the q of control iteration k (sampled at the
            # controller's period); other simulator steps (e.g. a visualizer's publish) add none.
            if log.num_samples() <= stop.count:
                return EventStatus.Succeeded()
            record = gamma_port.Eval(tm_ctx), distance_port.Eval(tm_ctx)[0], controller.last_step_ok(ctx)
            if stop.add(*record):
                return EventStatus.ReachedTermination(controller, stop.reason)
            return EventStatus.Succeeded()

        self.simulator.set_monitor(monitor)
        try:
            self.simulator.Initialize()
            self.simulator.AdvanceTo(rule.max_iterations * self.controller.params.period)
        finally:
            self.simulator.clear_monitor()
        windings = stop.windings
        return ControlRun(
            q=self.control_iterates()[stop.safe_index].copy(),
            iterations=controller.iterations(ctx),
            reason=stop.reason,
            windings=windings[: stop.safe_index + 1],
            seconds=time.perf_counter() - t0,
            index=stop.safe_index,
        )

    def control_iterates(self) -> np.ndarray:
        """(n, nq) plant positions of the last run's control iterations (row k: after update k)."""
        return self.q_logger.FindLog(self.context).data().T
