"""Loops wider than a hand spans: the upper end of the hand-size filter.

A loop narrower than ``Hand.min_loop_diameter`` does not let the fingers through (the topology
layer's filter); a loop wider than ``Hand.max_loop_diameter`` gives the closing fingers
nothing within reach to close around (the object is larger than the hand spans, as a mesh in
centimetres read as metres is).
"""

from __future__ import annotations


def reject_wide_loops(loops, max_diameter: float) -> list:
    """Mark loops whose inner diameter exceeds ``max_diameter`` (m) as not graspable (with the
    reason); loops already rejected keep their reason."""
    for lp in loops:
        if lp.graspable and lp.min_inner_diameter > max_diameter:
            lp.graspable = False
            lp.reason = (
                f"inner diameter {lp.min_inner_diameter * 1000:.0f} mm > hand maximum "
                f"{max_diameter * 1000:.0f} mm"
            )
    return loops
