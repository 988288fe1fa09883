"""The Schunk WSG 50 parallel gripper, from Drake's own model package.

Model: ``package://drake_models/wsg_50_description/sdf/schunk_wsg_50_with_tip.sdf`` (the
fingers with their tip pads). The palm frame P is the SDF's ``body`` link: its collision box
(146 x 72.5 x 50 mm) is centred at P, so the palm face the fingers stand on is the plane
y = +36.25 mm. The fingers slide along P's x axis on two prismatic joints whose frames sit
11.5 mm either side of the centre line, 77.133 mm in front of P:

- ``right_finger_sliding_joint``: q_R in [0, 55] mm moves the right finger along +x;
- ``left_finger_sliding_joint``: q_L in [-55, 0] mm moves the left finger along -x (its
  joint axis is -x in the left finger's frame, which the SDF turns by 180 degrees about y).

Actuated coordinate: u = q_R - q_L, the finger opening in metres (0 closed, 0.11 open), with
the two fingers coupled symmetrically as the real gripper's belt drive does:
q_R = u / 2, q_L = -u / 2 (coupling [[-1/2], [1/2]]). Closing the gripper DECREASES u.
Each finger's collision box is 12 mm (along x) by 82 mm (along y) by 20 mm (along z), centred
on the finger frame; its tip pads (1 mm spheres 8 mm inward of the centre) add 3 mm on the
inner side, so the fingers leave a gap of u + 5 mm between their pads.

Control curve (one, fingertip to fingertip through the palm): the left fingertip, the left
finger's root on the palm face, the palm centre, the right finger's root, the right
fingertip, each a frame on the centre line of its finger box (the SDF has none there, so the
description declares them as fixed frames that ``HandScene`` adds to the plant). The curve
lies in P's plane z = 0, and the fingers close along x in that plane: the closing plane
normal is +z. The curve is scored closed (``closed_curves``): the segment across the
fingertips is the gap the fingers close, so its Gauss linking with a loop is the integer
linking number (1 when the bar passes between the fingers and nothing else of the loop does).
The windings the controller follows use the open curve.

How it grasps: it approaches along the loop plane's normal V_i2 (``start_axis``), the fingers
spread along V_i1, so that one finger passes through the hole beside the bar and the other
outside it; the grasp target is moved from the bar's inner face to its middle
(``centre_on_bar``), and the opening keeps its pre-shape while the palm moves (the scenario's
zero finger speed) until auto-grasp closes it onto the bar by the "parallel" rule
(``closing_rule``): both fingers close until one is blocked by the bar, then the palm follows
that finger while the other closes, so the bar ends pinched between both pads.

The pre-shape is fitted to each grasp target (``fitted_pre_shape``, ``Hand.pre_shape``): the
opening that puts the finger meant for the hole in its middle, from the bar's thickness and
the hole's width measured across the bar (``planning.straight_line.bar_section``), at most
40 mm (``OPEN_PRE_SHAPE``, also the opening where they are not measured). A real mug's handle
(an 8.5 mm bar beside a 20 mm hole) gets about 8 mm, so the finger in the hole keeps clear of
the mug's body; the built-in cup's handle (a 10 mm bar beside a 55 mm hole) keeps 40 mm.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from topo_drake.hands.base import Hand, register_hand

MODEL_URL = "package://drake_models/wsg_50_description/sdf/schunk_wsg_50_with_tip.sdf"

#: Geometry of the SDF (metres), in the palm frame P unless said otherwise.
FINGER_JOINT_X = 0.0115  # |x| of each finger frame at zero joint travel
FINGER_JOINT_Y = 0.028 + 0.049133  # y of the finger frames (finger pose y minus the body pose y)
FINGER_HALF_LENGTH = 0.041  # half of the finger box's 82 mm along y (finger frame)
FINGER_THICKNESS = 0.012  # finger box along x
PAD_INSET = 0.008 + 0.001  # tip pads' inner surface from the finger centre line (x)
PALM_FACE_Y = 0.0725 / 2  # the body box's front face
TRAVEL = 0.055  # each finger's joint range (m)

OPENING_MAX = 2 * TRAVEL
#: The gripper's top speed: 420 mm/s of opening (Schunk's data sheet for the WSG 50).
OPENING_SPEED = 0.42
#: A loop must leave room for one finger beside the bar: the finger is 15 mm thick in the
#: closing direction with its tip pads. No clearance is added: a loop's inner diameter is
#: measured from its vertex centroid on a loop that runs on the hole's surface, a lower bound
#: of the hole's free width (the real YCB mug's handle gives 15-20 mm, its hole is 22 mm).
MIN_LOOP_DIAMETER = FINGER_THICKNESS / 2 + PAD_INSET
#: A finger's width along the closing direction, its tip pads included (m).
FINGER_WIDTH = FINGER_THICKNESS / 2 + PAD_INSET
#: The gap between the two fingers' pads at zero opening (m): u + 5 mm at opening u.
CLOSED_GAP = 2 * (FINGER_JOINT_X - PAD_INSET)
#: The widest pre-shape (m): the opening for a target whose bar or hole is not measured, and the
#: most a fitted pre-shape opens beside a wide hole (fully open, 110 mm, the fingers meet the
#: cup's body).
OPEN_PRE_SHAPE = 0.04

#: Pre-grasp stand-offs (m), palm face to M_i, in preference order: the fingers reach 82 mm
#: past the palm face, so their tips stop 4-12 cm short of M_i.
PREGRASP_STANDOFFS = (0.15, 0.12, 0.18, 0.20)
#: Auto-grasp's coarse step of the opening (m).
CLOSING_STEP = 0.002

JOINTS = ("left_finger_sliding_joint", "right_finger_sliding_joint")

#: The control-curve vertices: (frame name, parent frame in the model, position in it (m)).
FRAMES = (
    ("left_tip", "left_finger", (0.0, FINGER_HALF_LENGTH, 0.0)),
    ("left_root", "left_finger", (0.0, -FINGER_HALF_LENGTH, 0.0)),
    ("palm_centre", "body", (0.0, PALM_FACE_Y, 0.0)),
    ("right_root", "right_finger", (0.0, -FINGER_HALF_LENGTH, 0.0)),
    ("right_tip", "right_finger", (0.0, FINGER_HALF_LENGTH, 0.0)),
)


@register_hand("wsg")
@lru_cache(maxsize=1)
def wsg_hand() -> Hand:
    """The Schunk WSG 50 description (1 actuated coordinate, 2 plant joints)."""
    return Hand(
        name="wsg",
        model_file=MODEL_URL,
        model_name="Schunk_Gripper",
        palm_body="body",
        actuated_names=("opening",),
        joint_names=JOINTS,
        coupling=np.array([[-0.5], [0.5]]),
        joint_lower=np.array([-TRAVEL, 0.0]),
        joint_upper=np.array([0.0, TRAVEL]),
        u_lower=np.zeros(1),
        u_upper=np.array([OPENING_MAX]),
        u_velocity_limit=np.array([OPENING_SPEED]),
        open_u=np.array([OPEN_PRE_SHAPE]),
        approach_axis_P=np.array([0.0, 1.0, 0.0]),
        palm_centre_P=np.array([0.0, PALM_FACE_Y, 0.0]),
        control_curves=(tuple(name for name, _, _ in FRAMES),),
        links=("body", "left_finger", "right_finger"),
        adjacent_links=(("body", "left_finger"), ("body", "right_finger")),
        closing_u=(0,),
        closing_plane_normal_P=np.array([0.0, 0.0, 1.0]),
        closing_signs=(-1.0,),
        u_units=("m",),
        fixed_frames=FRAMES,
        scenario="wsg",
        min_loop_diameter=MIN_LOOP_DIAMETER,
        approach_open=np.array([OPEN_PRE_SHAPE]),
        closed_curves=True,
        centre_on_bar=True,
        start_axis="V2",
        closing_rule="parallel",
        pregrasp_standoffs=PREGRASP_STANDOFFS,
        closing_step=CLOSING_STEP,
        fitted_pre_shape=True,
        finger_width=FINGER_WIDTH,
        closed_gap=CLOSED_GAP,
    )
