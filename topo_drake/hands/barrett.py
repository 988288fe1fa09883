"""The BarrettHand BH8-280/282 (paper Sec. III-B, Fig. 3).

Kinematics: the BH8 user manual's D-H table (Craig's convention), see
models/barrett_hand/README.md. Actuated u = (spread, f1, f2, f3) in radians:
spread turns F1 and F2 symmetrically about their knuckle axes (F3, the thumb, has no
spread); each flexion u_k drives the proximal joint theta_k2 = u_k and, through the
TorqueSwitch gearing, the distal joint theta_k3 = u_k / 3 (free-running ratio
125/93.75 - 1 = 1/3; at the 140 deg proximal limit the distal joint is at 46.7 deg, inside
its 48 deg stop, so the clamp to 48 deg only binds for inputs outside the limits).

Closing: u[1:4] close the fingers; at spread 0 every finger curls in a plane x = const of
the palm frame (F1 at x = -25 mm, F2 at x = +25 mm, F3 at x = 0; proximal and distal joint
axes along the palm x axis), so closing_plane_normal_P = +x.

Control curves (ordered joint-frame origins, fingertip to fingertip):
  alpha_1: F1 tip, F1 distal, F1 proximal, F1 knuckle, F3 base (palm centre), F3 proximal, F3 distal, F3 tip
  alpha_2: the same with F2.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from topo_drake.hands.base import MODELS_DIR, Hand, register_hand

#: D-H constants (metres, radians) of the BH8-280/282, user manual Table "D-H Link Parameters for Fingers".
DH = {
    "Aw": 0.025,
    "A1": 0.050,
    "A2": 0.070,
    "A3": 0.050,
    "Dw": 0.084,
    "D3": 0.0095,
    "Phi2": 0.0,
    "Phi3": math.radians(42.0),
}
#: TorqueSwitch free-running ratio distal/proximal (gear ratios 125:1 proximal, 93.75:1 distal worm).
DISTAL_RATIO = 125.0 / 93.75 - 1.0  # = 1/3

#: The fingers are about 25 mm wide, so an opening must be wider than that, with a few mm of
#: clearance (m).
MIN_LOOP_DIAMETER = 0.03
#: Widest fingertip-to-fingertip span (m) of the hand: flat fingers (no flexion) at spread 90
#: degrees put the tips of F1 and F2 0.352 m apart (forward kinematics of the model), rounded.
MAX_LOOP_DIAMETER = 0.35
#: Pre-grasp stand-offs (m), palm centre to M_i, in preference order: the open hand reaches
#: ~8.5 cm past its palm centre, so its fingertips stop 1.5-11.5 cm short of M_i.
PREGRASP_STANDOFFS = (0.15, 0.12, 0.18, 0.20)

SPREAD_MAX = math.pi
PROXIMAL_MAX = math.radians(140.0)
DISTAL_MAX = math.radians(48.0)

JOINTS = (
    "f1_spread_joint",
    "f2_spread_joint",
    "f1_proximal_joint",
    "f1_distal_joint",
    "f2_proximal_joint",
    "f2_distal_joint",
    "f3_proximal_joint",
    "f3_distal_joint",
)


def _curve(k: int) -> tuple[str, ...]:
    return (
        f"f{k}_tip",
        f"f{k}_distal",
        f"f{k}_proximal",
        f"f{k}_knuckle",
        "f3_base",
        "f3_proximal",
        "f3_distal",
        "f3_tip",
    )


@register_hand("barrett")
@lru_cache(maxsize=1)
def barrett_hand() -> Hand:
    """The BH8-280 BarrettHand description (4 actuated coordinates, 8 plant joints)."""
    C = np.zeros((8, 4))
    C[0, 0] = C[1, 0] = 1.0  # both spread joints follow u[0]
    for row, k in ((2, 1), (4, 2), (6, 3)):
        C[row, k] = 1.0  # proximal = u_k
        C[row + 1, k] = DISTAL_RATIO  # distal = u_k / 3
    lower = np.zeros(8)
    upper = np.array(
        [SPREAD_MAX, SPREAD_MAX, PROXIMAL_MAX, DISTAL_MAX, PROXIMAL_MAX, DISTAL_MAX, PROXIMAL_MAX, DISTAL_MAX]
    )
    links = (
        "palm",
        "f1_knuckle",
        "f1_proximal",
        "f1_distal",
        "f2_knuckle",
        "f2_proximal",
        "f2_distal",
        "f3_proximal",
        "f3_distal",
    )
    adjacent = (
        ("palm", "f1_knuckle"),
        ("palm", "f2_knuckle"),
        ("f1_knuckle", "f2_knuckle"),
        ("f1_knuckle", "f1_proximal"),
        ("f2_knuckle", "f2_proximal"),
        ("f1_proximal", "f1_distal"),
        ("f2_proximal", "f2_distal"),
        ("palm", "f3_proximal"),
        ("f3_proximal", "f3_distal"),
        ("palm", "f1_proximal"),
        ("palm", "f2_proximal"),
    )
    return Hand(
        name="barrett",
        model_file=MODELS_DIR / "barrett_hand" / "barrett_hand.sdf",
        model_name="barrett_hand",
        palm_body="palm",
        actuated_names=("spread", "f1", "f2", "f3"),
        joint_names=JOINTS,
        coupling=C,
        joint_lower=lower,
        joint_upper=upper,
        u_lower=np.zeros(4),
        u_upper=np.array([SPREAD_MAX, PROXIMAL_MAX, PROXIMAL_MAX, PROXIMAL_MAX]),
        u_velocity_limit=np.array([1.0, 1.0, 1.0, 1.0]),
        open_u=np.array([0.0, 0.5, 0.5, 0.5]),
        approach_axis_P=np.array([0.0, 0.0, 1.0]),
        palm_centre_P=np.array([0.0, 0.0, DH["Dw"]]),
        control_curves=(_curve(1), _curve(2)),
        links=links,
        adjacent_links=adjacent,
        closing_u=(1, 2, 3),  # the flexions; u[0] (spread) does not close
        closing_plane_normal_P=np.array([1.0, 0.0, 0.0]),  # joint axes || palm x at spread 0
        min_loop_diameter=MIN_LOOP_DIAMETER,
        max_loop_diameter=MAX_LOOP_DIAMETER,
        start_distance=0.5,  # the paper's 50 cm
        pregrasp_standoffs=PREGRASP_STANDOFFS,
        closing_step=0.05,  # rad
    )
