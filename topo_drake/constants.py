"""Thresholds and tolerances shared by several modules, defined once (metres unless stated).

Gauss linking thresholds: a grasp whose control curve links the loop once has |GLI| = 1;
the paper (Fig. 7, 9) reports the shares of hypotheses at or above 0.75 and 1.0.
"""

from __future__ import annotations

#: max GLI of a hypothesis that nearly links the loop (the "GLI >= 0.75" columns and figure)
GLI_PARTIAL = 0.75
#: max GLI of a hypothesis whose curve links the loop once (the "GLI >= 1.0" columns)
GLI_LINKED = 1.0
#: the thresholds reported by every summary, in this order
GLI_THRESHOLDS = (GLI_PARTIAL, GLI_LINKED)

#: a hand-object (or hand-hand) signed distance below this is contact (auto-grasp)
CONTACT_DISTANCE = 0.001
#: the controller returns its last iterate within this penetration of the object (stop rule)
PENETRATION_TOLERANCE = 0.001
#: deepest a final hand planned from a view may reach into the object's full mesh (m)
PENETRATION_LIMIT = 0.002
#: every hand link's linearised distance to the object is kept above this by the controllers'
#: collision-safety filter
SAFETY_CLEARANCE = 0.0015
#: hand-object signed distance every pose of an approach path keeps (planner)
PLANNING_CLEARANCE = 0.005
#: smallest gap (m) a fitted pre-shape leaves between a finger and the bar it straddles or the
#: far side of the hole (``Hand.pre_shape``): the controllers' safety clearance and 0.5 mm
PRESHAPE_MIN_GAP = 0.002
#: support of the collision potential c of the task map (paper: 1 cm)
COLLISION_DISTANCE = 0.01
#: signed distances of a final grasp are looked up to this far (its min_distance is capped here)
REPORT_DISTANCE = 0.05
#: loop edges longer than this are split into equal parts for grasp targets, so that the hand
#: is tried every ~1.5 cm along a loop (a shortest loop in a complex with 3 cm edges has few,
#: long edges; the paper's cup gave 15-16 start poses)
MAX_SEGMENT_LENGTH = 0.015
