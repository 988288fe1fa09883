"""Named registries: hands, controllers, approach modes and OMPL planners, one mechanism.

A ``Registry`` maps names to objects (a hand factory, a controller class, an approach
function, an OMPL planner class), in registration order; the first name is the default. An
entry may be a lazy reference "module:attribute", imported by ``get``, so that the names are
known (for the command line's choices and error messages) without importing pydrake or OMPL.

    HANDS.register("barrett")(barrett_hand)                  # decorator form
    CONTROLLERS.register("diffik", "topo_drake.control.controllers:DiffIKController")
"""

from __future__ import annotations

import importlib

from topo_drake.errors import ParameterError


class Registry:
    """Names -> objects of one kind.

    Args:
        kind: what is registered ("hand", "controller", ...), used in the error message.
        error: exception class raised for an unknown name.
        listing: words before the list of names in that message.
    """

    def __init__(self, kind: str, error: type[Exception] = ParameterError, listing: str = "choose one of"):
        self.kind, self.error, self.listing = kind, error, listing
        self._entries: dict[str, object] = {}

    def register(self, name: str, obj=None):
        """Register ``obj`` (or a "module:attribute" reference) under ``name``; without ``obj``,
        a decorator that registers what it decorates and returns it unchanged."""
        if obj is not None:
            self._entries[name] = obj
            return obj

        def deco(target):
            self._entries[name] = target
            return target

        return deco

    def names(self) -> tuple[str, ...]:
        """The registered names, in registration order."""
        return tuple(self._entries)

    @property
    def default(self) -> str:
        """The first registered name."""
        return next(iter(self._entries))

    def check(self, name) -> str:
        """``name`` if registered, else the registry's error naming the registered ones."""
        if not isinstance(name, str) or name not in self._entries:
            raise self.error(f"unknown {self.kind} {name!r}; {self.listing}: {', '.join(self._entries)}")
        return name

    def get(self, name):
        """The object registered under ``name`` (a lazy reference is imported here)."""
        obj = self._entries[self.check(name)]
        if isinstance(obj, str):
            module, _, attr = obj.partition(":")
            obj = getattr(importlib.import_module(module), attr)
            self._entries[name] = obj
        return obj

    def __contains__(self, name) -> bool:
        return name in self._entries

    def __iter__(self):
        return iter(self.names())

    def __getitem__(self, index: int) -> str:
        """The name registered ``index``-th (the registry reads as a sequence of names)."""
        return self.names()[index]

    def __len__(self) -> int:
        return len(self._entries)
