"""Hand descriptions: actuated coordinates, coupling, limits, palm frame, control curves.

`get_hand("barrett")` returns the BH8-280 description, `get_hand("wsg")` the Schunk WSG 50;
`hand_names()` lists the registry.
No Drake import here: the plant is built by `topo_drake.scene`.
"""

from topo_drake.hands import (
    barrett,  # noqa: F401,E402  (registers "barrett")
    wsg,  # noqa: F401,E402  (registers "wsg")
)
from topo_drake.hands.base import HANDS, Hand, get_hand, hand_names, register_hand  # noqa: F401
