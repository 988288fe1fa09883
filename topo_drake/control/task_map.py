"""The topology task map Gamma(p) of paper Sec. III-C (Eq. 3) and its Jacobian, as a Drake system.

For a loop segment i with frame (M_i, T_i, V_i1, V_i2) and plane Pi_i (through M_i, normal
T_i), and a hand with control curves alpha_1..alpha_l:

    Gamma(p) = (w_1, ..., w_l, d, c, r)

- w_j: winding number of the projection pi_i(alpha_j) onto Pi_i around M_i (turns);
  positive is counter-clockwise about T_i (``topo_drake.invariants.projected_winding``).
- d: mean distance (m) between the control-curve vertices and their projections onto Pi_i,
  i.e. the mean of |T_i . (x - M_i)| over the distinct curve vertices (smoothed as
  sqrt(s^2 + eps^2) - eps with eps = 1 mm so that the Jacobian exists at the plane).
- c: collision potential, sum over hand-object pairs closer than ``d0`` = 1 cm of
  ((d0 - phi) / d0)^2, phi the signed distance from Drake's SceneGraph: 0 at phi >= d0,
  C1 there, rising smoothly as phi goes to 0 (and beyond, in penetration).
- r: distance (m) between the projection of the palm centre onto Pi_i and the line through
  M_i along V_i1, i.e. |V_i2 . (x_palm - M_i)| (smoothed like d); for a hand whose start
  axis is V_i2 (``Hand.start_axis``), the line along V_i2 and |V_i1 . (x_palm - M_i)|.

(The paper's sentence that swaps d and c is a typo; these are the definitions.)

The Jacobian J_Gamma (l+3, 6+nu) is taken with respect to the reduced coordinates
p = (palm pose, u) in the tangent ordering of ``topo_drake.scene``.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject
from pydrake.systems.framework import BasicVector, LeafSystem, NumericParameterIndex, ValueProducer

from topo_drake.constants import COLLISION_DISTANCE
from topo_drake.errors import GeometryError
from topo_drake.invariants import winding_number_gradient

SAFETY_DISTANCE = 0.02  # m, pairs reported to the controllers' safety filter
SMOOTH_ABS_EPS = 1e-3  # m


@dataclass(frozen=True)
class SegmentTarget:
    """The segment frame the hand wraps around (from ``topology.segment_frames``).

    Attributes: M, T, V1, V2: (3,) midpoint (m) and orthonormal frame T x V1 = V2;
    pre_shape: (nu,) the hand's open pre-shape for this target (``Hand.pre_shape``,
    ``planning.straight_line.fitted_target``), or None: the hand's ``open_u``. Not part of
    the task map's parameter (``to_vector``).
    """

    M: np.ndarray
    T: np.ndarray
    V1: np.ndarray
    V2: np.ndarray
    pre_shape: np.ndarray | None = None

    def to_vector(self) -> np.ndarray:
        """(12,) [M, T, V1, V2], the numeric parameter of TopologyTaskMap."""
        return np.concatenate([self.M, self.T, self.V1, self.V2]).astype(np.float64)

    @classmethod
    def from_vector(cls, x) -> SegmentTarget:
        x = np.asarray(x, dtype=np.float64)
        return cls(x[0:3].copy(), x[3:6].copy(), x[6:9].copy(), x[9:12].copy())

    @classmethod
    def from_frames(cls, frames, i: int) -> SegmentTarget:
        """Segment i of a ``SegmentFrames`` (arrays M, T, V1, V2 of shape (s, 3))."""
        return cls(
            np.asarray(frames.M[i], float),
            np.asarray(frames.T[i], float),
            np.asarray(frames.V1[i], float),
            np.asarray(frames.V2[i], float),
        )


def _smooth_abs(s: np.ndarray, eps: float = SMOOTH_ABS_EPS):
    """(|s|_eps, d|s|_eps/ds) with |s|_eps = sqrt(s^2 + eps^2) - eps."""
    root = np.sqrt(s * s + eps * eps)
    return root - eps, s / root


def collision_potential(distances: np.ndarray, jacobian: np.ndarray, d0: float = COLLISION_DISTANCE):
    """c = sum_k ((d0 - phi_k)/d0)^2 over pairs with phi_k < d0, and its gradient (6+nu,).

    Args:
        distances: (K,) signed distances (m).
        jacobian: (K, 6+nu) d phi_k / dp.
    """
    active = distances < d0
    gap = (d0 - distances[active]) / d0
    c = float(np.sum(gap * gap))
    grad = -(2.0 / d0) * gap @ jacobian[active] if active.any() else np.zeros(jacobian.shape[1])
    return c, grad


def evaluate_task_map(
    scene,
    target: SegmentTarget,
    plant_context,
    query_object,
    d0: float = COLLISION_DISTANCE,
    safety_distance: float = SAFETY_DISTANCE,
):
    """Gamma(p) (l+3,), J_Gamma(p) (l+3, 6+nu) and the signed distances at ``plant_context``.

    Args:
        scene: a ``topo_drake.scene.HandScene`` (kinematics and signed distances).
        target: the segment frame.
        plant_context: plant context holding q; query_object: SceneGraph QueryObject at the same q.
    """
    P, JP, J_palm, sd = scene.stacked_task_kinematics(plant_context, query_object, max(d0, safety_distance))
    lay = _layout(scene)
    l = lay.l
    gamma = np.empty(l + 3)
    J = np.empty((l + 3, lay.n_t))
    X_all = P[:-1]
    gamma[:l], J[:l] = _windings(X_all, JP, target, lay)
    # d: distinct vertices of all curves (shared ones, e.g. the thumb, counted once)
    X, JX = X_all[lay.keep], JP[lay.keep]
    s = (X - target.M) @ target.T
    a, da = _smooth_abs(s)
    gamma[l] = a.mean()
    J[l] = (da[:, None] * np.einsum("i,kij->kj", target.T, JX)).mean(axis=0)
    # c: collision potential from Drake signed distances
    gamma[l + 1], J[l + 1] = collision_potential(sd.distances, sd.jacobian, d0)
    # r: palm centre's distance to the approach line M_i + t V_i1 (V_i2 for a hand whose
    # start axis is V2) after projection onto Pi_i
    across = target.V1 if lay.across_v1 else target.V2
    r, dr = _smooth_abs(np.array([(P[-1] - target.M) @ across]))
    gamma[l + 2] = r[0]
    J[l + 2] = dr[0] * (across @ J_palm)
    return gamma, J, sd


@dataclass(frozen=True)
class _Layout:
    """How a scene's stacked control-curve vertices split into curves (fixed per hand).

    l: curves; n_t: tangent dimension 6+nu; bounds: (start, end) rows of each curve; equal:
    every curve has bounds[0]'s length (then they are wound as one batch); keep: rows of the
    distinct vertices (``distinct_vertices``); across_v1: r measures along V_i1 (a hand whose
    start axis is V2) rather than V_i2.
    """

    l: int
    n_t: int
    bounds: tuple
    equal: bool
    keep: np.ndarray
    across_v1: bool


_LAYOUTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _layout(scene) -> _Layout:
    lay = _LAYOUTS.get(scene)
    if lay is None:
        hand = scene.hand
        bounds = tuple(scene._curve_bounds)
        lay = _Layout(
            l=len(hand.control_curves),
            n_t=hand.n_tangent,
            bounds=bounds,
            equal=len({e - b for b, e in bounds}) == 1,
            keep=distinct_vertices(hand),
            across_v1=hand.start_axis == "V2",
        )
        _LAYOUTS[scene] = lay
    return lay


def _windings(X_all, JP, target: SegmentTarget, lay: _Layout):
    """w_j (l,) and their Jacobians (l, 6+nu): the curves projected onto Pi_i in the basis
    (V_i1, V_i2), winding around M_i (``invariants.winding_number_gradient``, batched).

    X_all (n,3): the stacked curve vertices (m); JP (n,3,6+nu): their Jacobians."""
    basis = np.stack([target.V1, target.V2])
    l = lay.l
    w = np.empty(l)
    J = np.empty((l, JP.shape[-1]))
    if lay.equal:
        n = lay.bounds[0][1] - lay.bounds[0][0]
        groups = [(list(range(l)), X_all.reshape(l, n, 3), JP.reshape(l, n, 3, JP.shape[-1]))]
    else:
        groups = [([j], X_all[b:e][None], JP[b:e][None]) for j, (b, e) in enumerate(lay.bounds)]
    for idx, X, JX in groups:
        uv = (X - target.M) @ basis.T  # (k, n, 2) coordinates in Pi_i
        try:
            wk, g = winding_number_gradient(uv, _what="projected control curve")
        except GeometryError:  # a curve through M_i: the value next to it
            wk, g = winding_number_gradient(uv + 1e-7, _what="projected control curve")
        g3 = g @ basis  # (k, n, 3)
        w[idx] = wk
        J[idx] = np.einsum("kni,knij->kj", g3, JX)
    return w, J


def distinct_vertices(hand) -> np.ndarray:
    """Indices into the concatenated control curves of their distinct vertices (by frame name)."""
    names = [n for curve in hand.control_curves for n in curve]
    _, first = np.unique(names, return_index=True)
    return np.sort(first)


@dataclass
class _Evaluation:
    """The task map's cache value, one per system context: a scratch plant context for the
    kinematics at q, and the last (Gamma, J_Gamma, SignedDistanceResult)."""

    plant_context: object
    result: tuple | None = None


class TopologyTaskMap(LeafSystem):
    """Drake system: hand positions q and SceneGraph's query object -> Gamma(p), J_Gamma(p).

    .. pydrake_system::

        name: topology_task_map
        input_ports:
        - hand_positions
        - query_object
        output_ports:
        - task_coordinates
        - task_jacobian
        - min_distance
        - collision_pairs

    Input ports:
        ``hand_positions``: plant positions q (nq,): quaternion wxyz and position (m) of the
            palm, then the joint angles (rad). SceneGraph's geometry poses must be those of the
            same q (``HandScene.get_positions_input_port``).
        ``query_object``: SceneGraph QueryObject (abstract), for the signed distances.
    Output ports:
        ``task_coordinates``: Gamma (l+3,) = (w_1..w_l (turns), d (m), c (1), r (m)).
        ``task_jacobian``: J_Gamma (l+3, 6+nu) numpy array (abstract), per reduced tangent
            coordinate (rad, m, rad).
        ``min_distance``: (1,) smallest hand-object signed distance (m; ``safety_distance`` if
            none is closer).
        ``collision_pairs``: (distances (K,) m, Jacobian rows (K, 6+nu)) of the hand-object pairs
            within ``safety_distance`` (abstract), for the controllers' collision-safety filter.
    Numeric parameter: the segment frame [M (m), T, V1, V2] (12,), set with ``set_target`` so
    that one diagram serves every segment.

    Every output comes from one cache entry whose prerequisites are the two inputs and the
    parameter, so each context (and each change of q, of the geometry, or of the target)
    gets its own fresh evaluation; the scratch plant context lives in that cache entry.

    Args:
        scene: the ``HandScene`` (its plant, hand and geometry index).
        target: the initial segment frame (default zeros: set one before evaluating).
        d0: support (m) of the collision potential c.
        safety_distance: pairs within this distance (m) go to ``collision_pairs``.
    """

    def __init__(
        self,
        scene,
        target: SegmentTarget | None = None,
        d0: float = COLLISION_DISTANCE,
        safety_distance: float = SAFETY_DISTANCE,
    ):
        super().__init__()
        self.set_name("topology_task_map")
        self._scene = scene
        self._d0 = float(d0)
        self._safety = float(safety_distance)
        self._l = len(scene.hand.control_curves)
        nq = scene.plant.num_positions()
        q_port = self.DeclareVectorInputPort("hand_positions", nq)
        qo_port = self.DeclareAbstractInputPort("query_object", AbstractValue.Make(QueryObject()))
        default = target.to_vector() if target is not None else np.zeros(12)
        self._target_index = self.DeclareNumericParameter(BasicVector(default))

        def allocate():  # one scratch plant context per context of this system
            return AbstractValue.Make(_Evaluation(scene.plant.CreateDefaultContext()))

        self._cache = self.DeclareCacheEntry(
            "topology task map evaluation",
            ValueProducer(allocate=allocate, calc=self._calc_evaluation),
            {
                self.input_port_ticket(q_port.get_index()),
                self.input_port_ticket(qo_port.get_index()),
                self.numeric_parameter_ticket(NumericParameterIndex(self._target_index)),
            },
        )
        n_t = scene.hand.n_tangent
        self.DeclareVectorOutputPort(
            "task_coordinates", self._l + 3, self._calc_gamma, {self._cache.ticket()}
        )
        self.DeclareAbstractOutputPort(
            "task_jacobian",
            lambda: AbstractValue.Make(np.zeros((self._l + 3, n_t))),
            self._calc_jacobian,
            {self._cache.ticket()},
        )
        self.DeclareVectorOutputPort("min_distance", 1, self._calc_min_distance, {self._cache.ticket()})
        self.DeclareAbstractOutputPort(
            "collision_pairs",
            lambda: AbstractValue.Make((np.zeros(0), np.zeros((0, n_t)))),
            self._calc_pairs,
            {self._cache.ticket()},
        )

    @property
    def num_windings(self) -> int:
        """l, the number of control curves (winding coordinates)."""
        return self._l

    def set_target(self, context, target: SegmentTarget) -> None:
        """Set the segment frame in this system's context (no rebuild)."""
        context.get_mutable_numeric_parameter(self._target_index).SetFromVector(target.to_vector())

    def _calc_evaluation(self, context, value) -> None:
        ev = value.get_mutable_value()
        q = self.get_input_port(0).Eval(context)
        self._scene.plant.SetPositions(ev.plant_context, q)
        target = SegmentTarget.from_vector(context.get_numeric_parameter(self._target_index).get_value())
        query_object = self.get_input_port(1).Eval(context)
        ev.result = evaluate_task_map(
            self._scene, target, ev.plant_context, query_object, self._d0, self._safety
        )

    def _evaluate(self, context):
        return self._cache.Eval(context).result

    def _calc_gamma(self, context, output):
        output.SetFromVector(self._evaluate(context)[0])

    def _calc_jacobian(self, context, output):
        output.set_value(self._evaluate(context)[1])

    def _calc_min_distance(self, context, output):
        output.SetFromVector([min(self._evaluate(context)[2].min_distance, self._safety)])

    def _calc_pairs(self, context, output):
        sd = self._evaluate(context)[2]
        output.set_value((sd.distances, sd.jacobian))
