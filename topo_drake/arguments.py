"""Argument types of the command line, shared by every sub-command.

Each takes the option's text and returns its value, or raises
``argparse.ArgumentTypeError`` with the sentence argparse prints after
``topo-drake: error: argument --x:`` (one line, exit status 2).
"""

from __future__ import annotations

import argparse

INF = float("inf")


def _convert(text: str, kind, expected: str):
    """``kind(text)``, or the error "expected <expected>, got '<text>'"."""
    try:
        return kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got '{text}'") from None


def whole(text: str) -> int:
    """Any whole number."""
    return _convert(text, int, "a whole number")


def positive_int(text: str) -> int:
    """A whole number >= 1 (counts: points, workers, seeds, cores)."""
    value = whole(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {value}")
    return value


def seed(text: str) -> int:
    """A seed: a whole number from 0 to 2^63 - 1."""
    value = whole(text)
    if not 0 <= value < 2**63:
        raise argparse.ArgumentTypeError(f"the seed must be a whole number from 0 to 2^63 - 1, got {value}")
    return value


def number(text: str) -> float:
    """Any number (float)."""
    return _convert(text, float, "a number")


def positive_number(text: str) -> float:
    """A finite number > 0."""
    value = number(text)
    if not 0 < value < INF:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return value


def escape_budget(text: str) -> float:
    """The escape search's budget: a positive, finite number of seconds."""
    value = _convert(text, float, "a number of seconds")
    if not 0 < value < INF:
        raise argparse.ArgumentTypeError(
            f"the escape budget must be a positive number of seconds, got {text}"
        )
    return value


def epsilon(text: str) -> float | str:
    """The edge limit: ``auto`` or a positive, finite length in metres."""
    if text == "auto":
        return "auto"
    value = _convert(text, float, "'auto' or an edge limit in metres")
    if not 0 < value < INF:
        raise argparse.ArgumentTypeError(f"the edge limit must be a positive length in metres, got {text}")
    return value
