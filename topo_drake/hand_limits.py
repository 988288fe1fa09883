"""The sizes of loops a hand can grasp: a minimum and a maximum inner diameter (metres).

A loop narrower than the minimum does not let the fingers through; a loop wider than the
maximum gives the closing fingers nothing within reach to close around (the object is
larger than the hand spans, as a mesh in centimetres read as metres is). A hand description
may carry ``min_loop_diameter`` and ``max_loop_diameter``; a field it lacks takes the
Barrett value below.
"""

from __future__ import annotations

from topo_drake.errors import TopoDrakeError

#: smallest inner diameter (m) the Barrett fingers pass through (topology.HAND_MIN_DIAMETER)
MIN_LOOP_DIAMETER = 0.03
#: largest inner diameter (m) the Barrett hand spans: its widest fingertip span (forward
#: kinematics of the open hand at full spread)
MAX_LOOP_DIAMETER = 0.35


def loop_diameter_limits(hand: str = "barrett") -> tuple[float, float]:
    """(min, max) graspable inner loop diameter in metres of the named hand."""
    try:
        from topo_drake.hands import get_hand

        h = get_hand(hand)
    except TopoDrakeError:  # an unknown hand is reported where it is used
        return MIN_LOOP_DIAMETER, MAX_LOOP_DIAMETER
    return (float(getattr(h, "min_loop_diameter", MIN_LOOP_DIAMETER)),
            float(getattr(h, "max_loop_diameter", MAX_LOOP_DIAMETER)))


def reject_wide_loops(loops, max_diameter: float) -> list:
    """Mark loops whose inner diameter exceeds ``max_diameter`` (m) as not graspable (with the
    reason); loops already rejected keep their reason."""
    for lp in loops:
        if lp.graspable and lp.min_inner_diameter > max_diameter:
            lp.graspable = False
            lp.reason = (f"inner diameter {lp.min_inner_diameter * 1000:.0f} mm > hand maximum "
                         f"{max_diameter * 1000:.0f} mm")
    return loops
