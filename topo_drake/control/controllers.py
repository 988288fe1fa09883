"""Controllers in topology coordinates (paper Sec. III-C, IV): Drake systems with one interface.

Both controllers read the task map's ``task_coordinates`` Gamma(p) and ``task_jacobian``
J_Gamma(p), keep the hand configuration as discrete state and output the plant positions q
(``hand_positions``), so the output depends on the state only (no algebraic loop).

The goal follows paper Eq. 5: g_t = Gamma(p_t) + (delta, ..., delta, 0, 0, 0) for the
windings, and 0 for d, c and r, so the task error is e = (delta, ..., delta, -d, -c, -r).

- ``DiffIKController`` (default): the tangent step is Drake's
  ``DoDifferentialInverseKinematics(q, v, V, J, params)`` with J = J_Gamma and V = K e, within
  the joint position and velocity limits (the pose part of p is expressed in a local chart
  at the current pose, so its "positions" are 0 and only u has position limits).
- ``JacobianTransposeController``: the paper's Eq. 4, dp = alpha J^T (K e), clamped per step.

Both pass their step through the same collision-safety filter: for every hand link closer
than 2 cm to the object (the task map's ``collision_pairs``: distance phi_k and its Jacobian row a_k) the
step keeps the linearised distance above ``clearance``:
phi_k + a_k . dp dt >= clearance + (1 - damping) (phi_k - clearance) (a velocity damper),
enforced by projecting dp onto those half-spaces.

One update is one control iteration of ``period`` seconds of simulated time.
"""

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsParameters,
    DifferentialInverseKinematicsStatus,
    DoDifferentialInverseKinematics,
)
from pydrake.systems.framework import LeafSystem
from scipy.optimize import nnls

from topo_drake.constants import SAFETY_CLEARANCE
from topo_drake.control import CONTROLLERS
from topo_drake.errors import ParameterError

#: A Jacobian entry below this moves nothing (the task coordinates are O(1) per unit motion).
_TINY = 1e-9


@dataclass
class ControllerParams:
    """Gains and limits of the topology controllers.

    Attributes:
        delta: winding goal increment of Eq. 5 (turns; paper 0.8).
        period: seconds of simulated time per control iteration.
        gain_winding, gain_plane, gain_collision, gain_approach: K for w, d, c, r (1/s).
        max_speed: palm translational speed limit (m/s).
        max_angular_speed: palm angular speed limit (rad/s).
        max_finger_speed: |u_dot| limit (rad/s, or m/s for a prismatic u); None takes the
            hand's own limits; 0 holds u at its start value (the safety filter then moves only
            the palm).
        alpha: Jacobian-transpose step size (Eq. 4).
        lever: length (m) that makes rotations and joint angles commensurate with
            translations in the Jacobian-transpose step: dp = alpha W J^T K e with
            W = diag(1/lever^2 (rotation), 1 (translation), 1/lever^2 (revolute u; 1 for a
            prismatic u, already a length)), the inverse of the metric in which a radian moves
            a point ``lever`` metres away (a hand's size).
        clearance: distance (m) the safety filter keeps between hand and object.
        damping: fraction of the gap above ``clearance`` one step may close.
    """

    delta: float = 0.8
    period: float = 0.01
    gain_winding: float = 2.0
    gain_plane: float = 4.0
    gain_collision: float = 4.0
    gain_approach: float = 4.0
    max_speed: float = 1.0
    max_angular_speed: float = 3.0
    max_finger_speed: float | None = 2.0
    alpha: float = 0.003
    lever: float = 0.05
    clearance: float = SAFETY_CLEARANCE
    damping: float = 0.5

    def finger_speed(self, hand) -> np.ndarray:
        """(nu,) |u_dot| limits (rad/s)."""
        if self.max_finger_speed is None:
            return np.asarray(hand.u_velocity_limit, dtype=np.float64)
        return np.full(hand.nu, float(self.max_finger_speed))

    def gains(self, l: int) -> np.ndarray:
        """K (l+3,) for (w_1..w_l, d, c, r)."""
        return np.array([self.gain_winding] * l + [self.gain_plane, self.gain_collision, self.gain_approach])

    def check(self) -> "ControllerParams":
        """This, after checking that the step sizes and speed limits are positive (ParameterError)."""
        for name in ("delta", "period", "max_speed", "max_angular_speed", "alpha"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ParameterError(f"controller parameter {name} must be positive, got {value}")
        return self


def task_error(gamma: np.ndarray, l: int, delta: float) -> np.ndarray:
    """e = g_t - Gamma (l+3,): (delta,...,delta, -d, -c, -r) (paper Eq. 5)."""
    e = -np.asarray(gamma, dtype=np.float64).copy()
    e[:l] = delta
    return e


class TopologyController(LeafSystem):
    """Base of the topology controllers: the hand configuration is discrete state, updated
    every ``params.period`` seconds (one control iteration) by the tangent step dp (6+nu) a
    subclass computes (``step``), filtered by ``safe_step``.

    .. pydrake_system::

        name: differential_ik_controller | jacobian_transpose_controller
        input_ports:
        - task_coordinates
        - task_jacobian
        - collision_pairs
        output_ports:
        - hand_positions

    Input ports:
        ``task_coordinates``: Gamma (l+3,) = (w_1..w_l (turns), d (m), c (1), r (m)).
        ``task_jacobian``: J_Gamma (l+3, 6+nu), abstract numpy array, per reduced tangent
            coordinate (w (rad/s), v (m/s), u_dot).
        ``collision_pairs``: abstract (distances (K,) m, Jacobian rows (K, 6+nu)) of the
            hand-object pairs the safety filter keeps apart.
    Output port:
        ``hand_positions``: plant positions q (nq,): palm quaternion wxyz and position (m),
            joint angles (rad, m for a prismatic joint); the state, so no direct feedthrough.
    State: discrete group 0 = q (nq,); group 1 = (iterations, last step usable: 1, stuck: 0).
    """

    def __init__(self, scene, params: ControllerParams | None = None, name: str = "controller"):
        super().__init__()
        self.set_name(name)
        self.scene = scene
        self.params = (params or ControllerParams()).check()
        self.l = len(scene.hand.control_curves)
        self.n_t = scene.hand.n_tangent
        nq = scene.plant.num_positions()
        self.DeclareVectorInputPort("task_coordinates", self.l + 3)
        self.DeclareAbstractInputPort("task_jacobian", AbstractValue.Make(np.zeros((self.l + 3, self.n_t))))
        self.DeclareAbstractInputPort(
            "collision_pairs", AbstractValue.Make((np.zeros(0), np.zeros((0, self.n_t))))
        )
        self._q_index = self.DeclareDiscreteState(nq)
        self._info_index = self.DeclareDiscreteState(2)
        self.DeclareStateOutputPort("hand_positions", self._q_index)
        self.DeclarePeriodicDiscreteUpdateEvent(self.params.period, 0.0, self._update)
        # coordinates of u whose speed limit is 0 stay where they are (a gripper that keeps
        # its pre-shape opening while the palm moves; auto-grasp closes it afterwards)
        self._moving = np.r_[np.ones(6), (self.params.finger_speed(scene.hand) > 0).astype(float)]
        # per-step constants: K of the task error, |u_dot| limits (inf where unlimited)
        self._gains = self.params.gains(self.l)
        limit = self.params.finger_speed(scene.hand)
        self._finger_divisor = np.where(limit > 0, limit, np.inf)

    def set_state(self, context, q) -> None:
        """Set the configuration q (nq,) and reset the iteration counter."""
        context.get_mutable_discrete_state(self._q_index).SetFromVector(np.asarray(q, dtype=np.float64))
        context.get_mutable_discrete_state(self._info_index).SetFromVector([0.0, 1.0])

    def iterations(self, context) -> int:
        """Control iterations (periodic updates) since ``set_state``."""
        return int(context.get_discrete_state(self._info_index).get_value()[0])

    def last_step_ok(self, context) -> bool:
        """Whether the last update's step was usable (False: the controller is stuck)."""
        return bool(context.get_discrete_state(self._info_index).get_value()[1] > 0.5)

    def _update(self, context, discrete_state):
        q = context.get_discrete_state(self._q_index).get_value()
        gamma = self.get_input_port(0).Eval(context)
        J = self.get_input_port(1).Eval(context)
        u = self.scene._split_q(q)[2]
        dp, ok = self.step(gamma, J, u)
        distances, rows = self.get_input_port(2).Eval(context)
        dp = self.safe_step(dp * self._moving, distances, rows * self._moving)
        discrete_state.get_mutable_vector(self._q_index).SetFromVector(
            self.scene.integrate_q(q, dp, self.params.period)
        )
        n = context.get_discrete_state(self._info_index).get_value()[0]
        discrete_state.get_mutable_vector(self._info_index).SetFromVector([n + 1.0, 1.0 if ok else 0.0])

    def step(self, gamma, J, u) -> tuple[np.ndarray, bool]:
        """Tangent velocity dp (6+nu,) and whether the step is usable; see subclasses."""
        raise NotImplementedError

    def safe_step(self, dp: np.ndarray, distances: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The step closest to dp with a_k . dp >= b_k for the close pairs (see module doc).

        The projection min |x - dp|^2 s.t. A x >= b is solved through its dual, a
        non-negative least-squares problem min_{lam >= 0} |A^T lam - y|, A y = b - A dp (scipy's
        NNLS), x = dp + A^T lam. If rows conflict so that no step satisfies all of them, the
        step is shortened until no pair above the clearance closes faster than allowed and no
        pair below it gets closer.
        """
        if len(distances) == 0:
            return dp
        p = self.params
        b = -p.damping * (distances - p.clearance) / p.period  # required rate of each distance
        gap = b - rows @ dp
        if gap.max() <= 1e-12:  # the usual case: no pair closes too fast
            return dp
        y = np.linalg.lstsq(rows, gap, rcond=None)[0]
        lam, _ = nnls(np.ascontiguousarray(rows.T), y)
        dp = dp + rows.T @ lam
        rate = rows @ dp
        floor = np.minimum(b, 0.0)  # below the clearance: at least do not get closer
        bad = rate < floor - 1e-9
        if bad.any():
            scale = np.where(floor[bad] < 0, floor[bad] / rate[bad], 0.0).min()
            dp = dp * max(0.0, float(scale))
        return dp

    def _clamp(self, dp: np.ndarray) -> np.ndarray:
        """Scale dp so the palm and finger speeds stay within their limits."""
        p = self.params
        scale = 1.0
        dw, dv = dp[:3], dp[3:6]
        w, v = math.sqrt(dw.dot(dw)), math.sqrt(dv.dot(dv))  # np.linalg.norm's arithmetic
        if w > p.max_angular_speed:
            scale = min(scale, p.max_angular_speed / w)
        if v > p.max_speed:
            scale = min(scale, p.max_speed / v)
        ratio = np.abs(dp[6:]) / self._finger_divisor
        if ratio.max(initial=0.0) > 1.0:
            scale = min(scale, 1.0 / ratio.max())
        return dp * scale


class JacobianTransposeController(TopologyController):
    """Paper Eq. 4 with the moving goal of Eq. 5: dp = alpha W J^T (K e), clamped per step."""

    def __init__(self, scene, params: ControllerParams | None = None):
        super().__init__(scene, params, name="jacobian_transpose_controller")
        w = 1.0 / self.params.lever**2
        u_w = [1.0 if unit == "m" else w for unit in scene.hand.u_units]  # a length needs no lever
        self._metric = np.concatenate([np.full(3, w), np.ones(3), u_w])

    def step(self, gamma, J, u):
        e = self._gains * task_error(gamma, self.l, self.params.delta)
        dp = self._clamp(self.params.alpha / self.params.period * self._metric * (J.T @ e))
        return dp, bool(np.linalg.norm(dp) > 1e-9)


class DiffIKController(TopologyController):
    """Drake's DoDifferentialInverseKinematics on the task Jacobian J_Gamma, V = K e."""

    def __init__(self, scene, params: ControllerParams | None = None):
        super().__init__(scene, params, name="differential_ik_controller")
        hand, p = scene.hand, self.params
        self._dik = DifferentialInverseKinematicsParameters(self.n_t, self.n_t)
        self._dik.set_time_step(p.period)
        big = np.full(6, 1e6)
        self._lower = np.concatenate([-big, hand.u_lower])
        self._upper = np.concatenate([big, hand.u_upper])
        self._dik.set_joint_position_limits((self._lower, self._upper))
        vmax = np.concatenate(
            [np.full(3, p.max_angular_speed), np.full(3, p.max_speed), p.finger_speed(hand)]
        )
        self._dik.set_joint_velocity_limits((-vmax, vmax))
        self._dik.set_nominal_joint_position(np.zeros(self.n_t))
        self._dik.set_joint_centering_gain(np.zeros((self.n_t, self.n_t)))
        # Far from the loop the windings can only rise slowly; a small velocity scaling alpha is
        # a valid (slow) step there, so only a vanishing one counts as stuck.
        self._dik.set_maximum_scaling_to_report_stuck(1e-6)
        self._q_local = np.zeros(self.n_t)
        self._v0 = np.zeros(self.n_t)

    def step(self, gamma, J, u):
        V = self._gains * task_error(gamma, self.l, self.params.delta)
        self._q_local[6:] = np.clip(u, self.scene.hand.u_lower, self.scene.hand.u_upper)
        J = np.ascontiguousarray(J)
        result = DoDifferentialInverseKinematics(self._q_local, self._v0, V, J, self._dik)
        if result.status != DifferentialInverseKinematicsStatus.kSolutionFound:
            held = self.reachable_rates(V, J, self._q_local[6:])
            if not np.array_equal(held, V):  # a coordinate no motion can serve vetoed the step
                result = DoDifferentialInverseKinematics(self._q_local, self._v0, held, J, self._dik)
        no_solution = result.status == DifferentialInverseKinematicsStatus.kNoSolutionFound
        if no_solution or result.joint_velocities is None:
            return np.zeros(self.n_t), False
        dp = self._clamp(np.asarray(result.joint_velocities))
        return dp, result.status == DifferentialInverseKinematicsStatus.kSolutionFound

    def reachable_rates(self, V: np.ndarray, J: np.ndarray, u: np.ndarray) -> np.ndarray:
        """V (l+3,) with the rate of every task coordinate that no admissible motion can move
        its way set to 0: Drake's DiffIK keeps the direction of V (J v = alpha V), so one such
        row forces alpha = 0 and the controller would be stuck.

        A coordinate moves its way through any palm velocity its Jacobian row touches, or
        through a finger coordinate that may move (a speed limit above 0) and is not at the
        limit that way. Example: at the paper's start the fingers lie symmetric about Pi_i, so
        the plane distance d has no palm gradient and only the Barrett's spread lowers it; with
        the spread at its lower limit (fingers side by side) d cannot fall, and its rate -K d
        would stop every other coordinate too. ``step`` solves again with these rates when the
        first solve cannot move along V, so every other step is the plain DiffIK step.
        J: (l+3, 6+nu); u: (nu,) within its limits."""
        hand = self.scene.hand
        rise = J * np.sign(V)[:, None]  # > 0 where the coordinate's positive motion helps
        lower, upper = np.isclose(u, hand.u_lower), np.isclose(u, hand.u_upper)
        moving = self._moving[6:] > 0
        fingers = rise[:, 6:]
        up = (fingers > _TINY) & ~upper & moving
        down = (fingers < -_TINY) & ~lower & moving
        reachable = (np.abs(rise[:, :6]) > _TINY).any(axis=1) | up.any(axis=1) | down.any(axis=1)
        return np.where(reachable | (V == 0), V, 0.0)


def make_controller(name: str, scene, params: ControllerParams | None = None) -> TopologyController:
    """The controller registered under ``name`` in ``topo_drake.control.CONTROLLERS``."""
    return CONTROLLERS.get(name)(scene, params)
