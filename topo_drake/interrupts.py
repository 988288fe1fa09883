"""SIGINT and SIGTERM: stop the run, discard its staged outputs, exit 130 / 143.

``install()`` replaces both handlers with one that records the signal and raises
:class:`Interrupted` (a ``KeyboardInterrupt``). Some C extensions call back into Python and
swallow the exception (rtree's spatial-index callbacks do, and trimesh's import wraps optional
imports in ``except BaseException``); the recorded signal is checked again by :func:`check`
after each phase (reading, loops), before outputs are committed and when the command returns,
so a swallowed interrupt still ends the run with its status. Forked worker processes ignore SIGINT
(Ctrl-C reaches the whole process group; the parent ends the pool) and die on SIGTERM, which
is how ``multiprocessing.Pool.terminate`` stops them. Python runs a signal handler between
bytecodes, so a signal that arrives inside one long library call (qhull's Delaunay of a large
cloud) takes effect when that call returns.
"""

from __future__ import annotations

import contextlib
import os
import signal

_STATE = {"signum": None, "installed": False}


class Interrupted(KeyboardInterrupt):
    """The run was stopped by a signal (``signum``)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _handler(signum, frame):
    _STATE["signum"] = signum
    if not _STATE.get("deferred"):
        raise Interrupted(signum)


@contextlib.contextmanager
def deferred():
    """A block in which a signal is only recorded, then raised as Interrupted when the block
    ends: for imports of native extensions (trimesh's import loads manifold3d, a nanobind
    module, and an exception raised inside its initialisation aborts the process)."""
    outer = _STATE.get("deferred", False)
    _STATE["deferred"] = True
    try:
        yield
    finally:
        _STATE["deferred"] = outer
    if not outer:
        check()


def _in_child() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def install() -> None:
    """Handle SIGINT and SIGTERM in this process (the main thread) and reset them in forks."""
    _STATE["signum"] = None
    signal.signal(signal.SIGINT, _handler)
    signal.signal(signal.SIGTERM, _handler)
    if not _STATE["installed"]:
        os.register_at_fork(after_in_child=_in_child)
        _STATE["installed"] = True


def received() -> int | None:
    """The signal number received since ``install()``, or None."""
    return _STATE["signum"]


def check() -> None:
    """Raise Interrupted when a signal arrived (even if its exception was swallowed)."""
    if _STATE["signum"] is not None:
        raise Interrupted(_STATE["signum"])


def exit_status(signum: int) -> int:
    """128 + the signal number: 130 for SIGINT, 143 for SIGTERM."""
    return 128 + int(signum)


def signal_name(signum: int) -> str:
    return signal.Signals(signum).name
