"""A robot hand as the topological controller sees it (no Drake state here).

A `Hand` names its model file, its actuated coordinates u (R^nu), the linear coupling map
u -> plant joint positions (q_joints = coupling @ u, clipped to the joint limits), the limits,
the open pre-shape (fixed, or fitted to each grasp target's bar: ``Hand.pre_shape``), the
palm frame with its approach axis and palm centre, and the control curves alpha_j of the
paper (Sec. III-B, Fig. 3): ordered lists of frames whose ORIGINS are the curve's vertices
(joint-frame origins and fingertip frames).

Reduced coordinates p = (palm pose in SE(3), u); tangent ordering
[w_palm_world (3), v_palm_world (3), u_dot (nu)] (Drake's floating-body ordering).
A second hand (e.g. a parallel gripper) is a new module that builds another `Hand`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from topo_drake.constants import PRESHAPE_MIN_GAP
from topo_drake.errors import InputError, ParameterError
from topo_drake.registry import Registry

MODELS_DIR = Path(str(resources.files("topo_drake") / "models"))


@dataclass(frozen=True)
class Hand:
    """Kinematic description of a hand.

    Attributes:
        name: registry name ("barrett").
        model_file: SDFormat/URDF file of the hand, or its package:// URL (floating; the palm
            body is not welded).
        model_name: the model name inside the file.
        palm_body: name of the palm body (the floating base); its frame is the palm frame P.
        actuated_names: (nu,) names of the actuated coordinates u.
        joint_names: (nj,) plant joint names driven by u (one position each).
        coupling: (nj, nu) matrix C with q_joints = C @ u (radians).
        joint_lower, joint_upper: (nj,) joint limits of the model (radians).
        u_lower, u_upper: (nu,) limits of u (radians).
        u_velocity_limit: (nu,) |u_dot| limits (rad/s).
        open_u: (nu,) the open pre-shape.
        approach_axis_P: (3,) unit palm normal in P, pointing out of the palm towards the fingers.
        palm_centre_P: (3,) palm centre in P (metres).
        control_curves: for each curve alpha_j, the ordered frame names whose origins are its vertices.
        links: hand body names with collision geometry.
        adjacent_links: pairs of bodies whose mutual collisions are filtered.
        closing_u: indices into u of the coordinates that close the fingers (default: all of
            u). Barrett: (1, 2, 3), the three flexions (u[0], the spread, does not close).
        closing_plane_normal_P: (3,) unit normal, in the palm frame P, of the planes in which
            the fingers close (default +x: describe a hand so its fingers close in planes
            x = const). Barrett: +x -- every finger's proximal and distal joint axes are
            parallel to the palm x axis at spread 0 (F1 and F2 curl in the planes x = -25 mm and
            x = +25 mm, F3 in x = 0); a spread s turns the planes of F1/F2 about the palm z axis
            by -s/+s (F3 stays), so the normal holds as stated for the open pre-shape.
        closing_signs: one per entry of closing_u: +1 where closing the hand increases that
            coordinate (the Barrett's flexions), -1 where it decreases it (a gripper's
            opening); default all +1.
        u_units: (nu,) "rad" (revolute) or "m" (prismatic) per coordinate of u; default "rad".
        fixed_frames: frames the scene adds to the hand model before use, for control-curve
            vertices the model file does not provide: (name, parent frame name in the hand
            model, (3,) position in it (m)) each.
        scenario: the scenario that loads this hand's model when none is given (default: the
            hand's name).
        approach_open: (nu,) or None: how far the closing coordinates open for a straight
            approach to a grasp (the robot cell's final approach; a coordinate already more
            open in the grasp keeps its value) when the hypothesis has no fitted pre-shape
            (``pre_shape``); default None, fully open (``open_limit``). Barrett: None, the
            fingers straight so the bar passes between them; WSG: its 40 mm pre-shape (fully
            open, 110 mm, its fingers meet the cup's body).
        min_loop_diameter: the smallest inner diameter (m) of a loop the hand can close around
            (``topology.find_loops``' hand filter); default 0 (no filter).
        closed_curves: score each control curve as a closed curve (its last vertex joined to its
            first, across the fingertips): a parallel gripper's curve finger-palm-finger is
            closed by the gap its fingers close, so its linking with the loop is the integer
            linking number. The task map's windings always use the open curve (a closed
            curve's winding is an integer, with no gradient to follow). Default False.
        centre_on_bar: move each grasp target M_i from the bar's inner face (where the shortest
            loop runs) to the bar's middle before the start pose (a parallel gripper
            straddles the bar, so it must be centred on it); default False.
        start_axis: the segment-frame axis the approach axis takes at the start pose: "V1"
            (default, the paper's: from outside the loop towards its centre, the fingers
            spread across the loop's plane) or "V2" (along the loop plane's normal, the fingers
            spread along V1: one finger passes through the hole beside the bar).
        start_distance: palm centre to M_i (m) at the start pose, and the radius of the sphere
            of other starts of the approach planner (default 0.5, the paper's).
        pregrasp_standoffs: palm centre to M_i (m) along the approach axis of the approach
            planner's pre-grasp poses, in preference order (keyword-only, no default).
        closing_rule: how auto-grasp closes the hand (``topo_drake.autograsp``): "each"
            (default, the paper's: each closing coordinate in turn until one of its links
            touches) or "parallel" (a parallel gripper: the fingers close together until one
            is blocked by a contact the closing drives closer, then the palm follows that
            finger while the other closes until it is blocked too: the bar pinched between
            them).
        closing_step: auto-grasp's coarse step of a closing coordinate, in that coordinate's
            unit (rad or m; keyword-only, no default); bisection refines it.
        grasp_travel: auto-grasp's farthest move along the approach axis to contact (m,
            default 0.1).
        max_loop_diameter: the largest inner diameter (m) of a loop at the hand's scale (its
            widest span); larger loops are not holes this hand grasps (default inf).
        fitted_pre_shape: the pre-shape of each grasp target is fitted to the bar the fingers
            straddle and the hole beside it (``pre_shape``); default False: ``open_u`` for
            every target. Needs one closing coordinate, a length (a parallel gripper's opening).
        finger_width: a closing finger's width along its closing direction, pads included (m;
            with ``fitted_pre_shape``).
        closed_gap: the gap between the two fingers' inner surfaces at u = 0 (m; with
            ``fitted_pre_shape``).

    Raises ParameterError for closing_u indices outside [0, nu) or a zero/non-finite normal
    (which is otherwise normalised).
    """

    name: str
    model_file: Path | str
    model_name: str
    palm_body: str
    actuated_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    coupling: np.ndarray
    joint_lower: np.ndarray
    joint_upper: np.ndarray
    u_lower: np.ndarray
    u_upper: np.ndarray
    u_velocity_limit: np.ndarray
    open_u: np.ndarray
    approach_axis_P: np.ndarray
    palm_centre_P: np.ndarray
    control_curves: tuple[tuple[str, ...], ...]
    links: tuple[str, ...]
    adjacent_links: tuple[tuple[str, str], ...] = field(default_factory=tuple)
    closing_u: tuple[int, ...] | None = None
    closing_plane_normal_P: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    closing_signs: tuple[float, ...] | None = None
    u_units: tuple[str, ...] | None = None
    fixed_frames: tuple[tuple[str, str, tuple[float, float, float]], ...] = ()
    scenario: str | None = None
    min_loop_diameter: float = 0.0
    approach_open: np.ndarray | None = None
    closed_curves: bool = False
    centre_on_bar: bool = False
    start_axis: str = "V1"
    closing_rule: str = "each"
    start_distance: float = 0.5
    pregrasp_standoffs: tuple[float, ...] = field(kw_only=True)
    closing_step: float = field(kw_only=True)
    grasp_travel: float = 0.1
    max_loop_diameter: float = math.inf
    fitted_pre_shape: bool = False
    finger_width: float = 0.0
    closed_gap: float = 0.0

    def __post_init__(self):
        nu = len(self.actuated_names)
        closing = tuple(range(nu)) if self.closing_u is None else tuple(int(k) for k in self.closing_u)
        if not closing or any(k < 0 or k >= nu for k in closing) or len(set(closing)) != len(closing):
            raise ParameterError(
                f"hand '{self.name}': closing_u must be distinct indices into u "
                f"(0..{nu - 1}), got {self.closing_u}"
            )
        n = np.asarray(self.closing_plane_normal_P, dtype=np.float64).reshape(-1)
        norm = float(np.linalg.norm(n)) if n.shape == (3,) else 0.0
        if not (math.isfinite(norm) and norm > 1e-9):
            raise ParameterError(
                f"hand '{self.name}': closing_plane_normal_P must be a non-zero finite (3,) vector"
            )
        signs = (1.0,) * len(closing) if self.closing_signs is None else tuple(map(float, self.closing_signs))
        if len(signs) != len(closing) or any(x not in (1.0, -1.0) for x in signs):
            raise ParameterError(
                f"hand '{self.name}': closing_signs must hold +1 or -1 for each of the "
                f"{len(closing)} closing coordinates, got {self.closing_signs}"
            )
        units = ("rad",) * nu if self.u_units is None else tuple(self.u_units)
        if len(units) != nu or any(x not in ("rad", "m") for x in units):
            raise ParameterError(
                f"hand '{self.name}': u_units must be 'rad' or 'm' for each of the {nu} "
                f"coordinates of u, got {self.u_units}"
            )
        if not (math.isfinite(self.min_loop_diameter) and self.min_loop_diameter >= 0):
            raise ParameterError(
                f"hand '{self.name}': min_loop_diameter must be >= 0 metres, got {self.min_loop_diameter}"
            )
        for key in ("start_distance", "closing_step", "grasp_travel"):
            value = float(getattr(self, key))
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(f"hand '{self.name}': {key} must be a positive number, got {value}")
        if not self.max_loop_diameter > self.min_loop_diameter:
            raise ParameterError(
                f"hand '{self.name}': max_loop_diameter must exceed min_loop_diameter, "
                f"got {self.max_loop_diameter}"
            )
        if not self.pregrasp_standoffs or not all(
            math.isfinite(d) and d > 0 for d in self.pregrasp_standoffs
        ):
            raise ParameterError(
                f"hand '{self.name}': pregrasp_standoffs must be positive distances, "
                f"got {self.pregrasp_standoffs}"
            )
        if self.closing_rule not in ("each", "parallel"):
            raise ParameterError(
                f"hand '{self.name}': closing_rule must be 'each' or 'parallel', got {self.closing_rule!r}"
            )
        if self.start_axis not in ("V1", "V2"):
            raise ParameterError(
                f"hand '{self.name}': start_axis must be 'V1' or 'V2', got {self.start_axis!r}"
            )
        if self.fitted_pre_shape and not (
            len(closing) == 1
            and units[closing[0]] == "m"
            and all(math.isfinite(x) and x >= 0 for x in (self.finger_width, self.closed_gap))
        ):
            raise ParameterError(
                f"hand '{self.name}': fitted_pre_shape needs one closing coordinate that is a "
                "length and finger_width, closed_gap >= 0 metres"
            )
        object.__setattr__(self, "closing_u", closing)  # frozen: fill in the defaults once
        object.__setattr__(self, "closing_plane_normal_P", n / norm)
        object.__setattr__(self, "closing_signs", signs)
        object.__setattr__(self, "u_units", units)
        if self.approach_open is not None:
            a = np.asarray(self.approach_open, dtype=float)
            if a.shape != (nu,) or not np.all((a >= self.u_lower) & (a <= self.u_upper)):
                raise ParameterError(
                    f"hand '{self.name}': approach_open must be ({nu},) within the limits of u, "
                    f"got {self.approach_open}"
                )
            object.__setattr__(self, "approach_open", a)
        object.__setattr__(self, "scenario", self.name if self.scenario is None else str(self.scenario))

    def closed_limit(self, k: int) -> float:
        """The limit of u[k] towards which closing coordinate k closes the hand (u_upper[k] for a
        ``closing_signs`` entry +1, u_lower[k] for -1)."""
        sign = self.closing_signs[self.closing_u.index(k)]
        return float(self.u_upper[k] if sign > 0 else self.u_lower[k])

    def open_limit(self, k: int) -> float:
        """The limit of u[k] at which closing coordinate k is fully open (the other end from
        ``closed_limit``)."""
        sign = self.closing_signs[self.closing_u.index(k)]
        return float(self.u_lower[k] if sign > 0 else self.u_upper[k])

    def pre_shape(self, bar_thickness: float | None = None, hole_width: float | None = None) -> np.ndarray:
        """The open pre-shape (nu,) for a grasp target whose bar is ``bar_thickness`` thick
        with ``hole_width`` of free space beside it (m, measured across the bar along the
        direction the fingers close in; None: not known).

        Without ``fitted_pre_shape``, or with the bar's thickness unknown: ``open_u``. Fitted
        (a parallel gripper straddling the bar, centred on it): the inner finger stands in the
        middle of the hole, a gap g = (hole_width - finger_width) / 2 from the bar and from the
        hole's far side, at least ``PRESHAPE_MIN_GAP`` and at most the gap ``open_u`` leaves
        (the widest pre-shape, also where the hole's width is unknown); the opening is then
        bar_thickness + 2 g - closed_gap, within the limits of u.
        """
        u = np.array(self.open_u, dtype=float)
        if not self.fitted_pre_shape or bar_thickness is None or not math.isfinite(bar_thickness):
            return u
        k = self.closing_u[0]
        t = max(float(bar_thickness), 0.0)
        widest = 0.5 * (float(self.open_u[k]) + self.closed_gap - t)  # the gap open_u leaves
        gap = widest
        if hole_width is not None and math.isfinite(hole_width):
            gap = min(widest, 0.5 * (float(hole_width) - self.finger_width))
        gap = max(gap, PRESHAPE_MIN_GAP)
        u[k] = float(np.clip(t + 2.0 * gap - self.closed_gap, self.u_lower[k], self.u_upper[k]))
        return u

    def straddle_offsets(self, u) -> tuple[float, ...]:
        """Where the fingers of a hand that straddles the bar (``fitted_pre_shape``) pass it at
        pre-shape u (nu,): the offsets (m) of their centre lines from the bar's middle along the
        direction they close in, +-(opening + closed_gap + finger_width) / 2; () for a hand
        whose fingers do not straddle the bar."""
        if not self.fitted_pre_shape:
            return ()
        half = 0.5 * (float(self.check_u(u)[self.closing_u[0]]) + self.closed_gap + self.finger_width)
        return (half, -half)

    def add_fixed_frames(self, plant, instance) -> None:
        """Add ``fixed_frames`` (the control-curve vertices the model lacks) to the hand model
        ``instance`` of ``plant`` (before Finalize)."""
        from pydrake.math import RigidTransform
        from pydrake.multibody.tree import FixedOffsetFrame

        for name, parent, p_PF in self.fixed_frames:
            frame = plant.GetFrameByName(parent, instance)
            plant.AddFrame(FixedOffsetFrame(name, frame, RigidTransform(np.asarray(p_PF, dtype=float))))

    def squeezed(self, u, angle: float, length: float, clip: bool = True) -> np.ndarray:
        """u (nu,) with every closing coordinate moved further towards closed by ``angle``
        (rad, a "rad" coordinate) or ``length`` (m, an "m" coordinate), clipped to the limits
        of u unless ``clip`` is False: the set-point that presses the fingers on what they
        closed around."""
        out = self.check_u(u).copy()
        for k, sign in zip(self.closing_u, self.closing_signs):
            out[k] += sign * (length if self.u_units[k] == "m" else angle)
        return np.clip(out, self.u_lower, self.u_upper) if clip else out

    @property
    def nu(self) -> int:
        """Number of actuated coordinates."""
        return len(self.actuated_names)

    @property
    def n_tangent(self) -> int:
        """Dimension of the reduced tangent space, 6 + nu."""
        return 6 + self.nu

    def check_u(self, u) -> np.ndarray:
        """Return u as a float64 (nu,) array; ParameterError for a wrong shape or non-finite values."""
        a = np.asarray(u, dtype=np.float64)
        if a.shape != (self.nu,):
            raise ParameterError(f"hand '{self.name}' expects u of shape ({self.nu},), got {a.shape}")
        if not math.isfinite(float(a.sum())):  # a sum is finite iff every entry is (barring overflow)
            raise ParameterError(f"hand '{self.name}': u contains non-finite values")
        return a

    def clamp_u(self, u) -> np.ndarray:
        """u (nu,) clipped to [u_lower, u_upper]."""
        return np.clip(self.check_u(u), self.u_lower, self.u_upper)

    def joint_positions(self, u) -> np.ndarray:
        """Plant joint positions (nj,) = clip(coupling @ u, joint limits) for u (nu,) in radians."""
        return np.clip(self.coupling @ self.check_u(u), self.joint_lower, self.joint_upper)

    def to_dict(self) -> dict:
        """JSON-ready summary of the description."""
        return {
            "name": self.name,
            "model_file": str(self.model_file),
            "palm_body": self.palm_body,
            "actuated": list(self.actuated_names),
            "joints": list(self.joint_names),
            "coupling": self.coupling.tolist(),
            "u_lower": self.u_lower.tolist(),
            "u_upper": self.u_upper.tolist(),
            "open_u": self.open_u.tolist(),
            "approach_axis_P": self.approach_axis_P.tolist(),
            "palm_centre_P": self.palm_centre_P.tolist(),
            "control_curves": [list(c) for c in self.control_curves],
            "closing_u": list(self.closing_u),
            "closing_plane_normal_P": self.closing_plane_normal_P.tolist(),
            "closing_signs": list(self.closing_signs),
            "u_units": list(self.u_units),
            "scenario": self.scenario,
            "min_loop_diameter": float(self.min_loop_diameter),
            "closed_curves": self.closed_curves,
            "centre_on_bar": self.centre_on_bar,
            "start_axis": self.start_axis,
            "closing_rule": self.closing_rule,
            "start_distance": self.start_distance,
            "pregrasp_standoffs": list(self.pregrasp_standoffs),
            "max_loop_diameter": self.max_loop_diameter,
            "fitted_pre_shape": self.fitted_pre_shape,
            "finger_width": self.finger_width,
            "closed_gap": self.closed_gap,
        }


#: Hand factories (zero-argument callables returning a `Hand`) by name.
HANDS = Registry("hand", InputError, "available")


def register_hand(name: str):
    """Decorator registering a zero-argument factory returning a `Hand` under `name`."""
    return HANDS.register(name)


def hand_names() -> list[str]:
    """Names of the registered hands, in registration order."""
    return list(HANDS.names())


def get_hand(name: str | Hand) -> Hand:
    """The `Hand` registered under `name` (a `Hand` is returned unchanged); InputError if unknown."""
    if isinstance(name, Hand):
        return name
    return HANDS.get(name)()
