"""One-line status messages before long phases (a first V-HACD decomposition, a large cloud).

Library calls stay silent; the command line enables a sink (standard output, unless
``--quiet``) so a user sees what a long wait is for.
"""

from __future__ import annotations

_SINK = {"write": None}


def enable(write) -> None:
    """Send status lines to ``write(text)`` (None: silent)."""
    _SINK["write"] = write


def say(text: str) -> None:
    """Report ``text`` as ``... text`` if a sink is enabled."""
    if _SINK["write"] is not None:
        _SINK["write"](f"... {text}")
