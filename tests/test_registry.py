"""Registries (hands, controllers, approach modes, OMPL planners): one mechanism, clear errors."""

import json
import subprocess
import sys

import pytest

from topo_drake.errors import InputError, ParameterError
from topo_drake.registry import Registry


def test_register_order_default_and_lazy_reference():
    reg = Registry("widget")
    reg.register("b", "json:dumps")  # lazy: imported by get

    @reg.register("a")
    def make_a():
        return "a"

    assert reg.names() == ("b", "a") and reg.default == "b" and list(reg) == ["b", "a"]
    assert "a" in reg and "c" not in reg and len(reg) == 2
    assert reg.get("b") is json.dumps and reg.get("a") is make_a
    with pytest.raises(ParameterError) as err:
        reg.get("c")
    assert str(err.value) == "unknown widget 'c'; choose one of: b, a"
    with pytest.raises(ParameterError, match=r"^unknown widget 3; choose one of"):
        reg.check(3)


def test_the_package_registries():
    from topo_drake.approaches import APPROACHES
    from topo_drake.control import CONTROLLERS
    from topo_drake.hands import HANDS, get_hand
    from topo_drake.planning import PLANNERS

    assert APPROACHES.names() == ("rrt", "straight")
    assert CONTROLLERS.names() == ("diffik", "jt") and PLANNERS.default == "rrtconnect"
    assert set(PLANNERS) == {"rrtconnect", "rrt", "rrtstar"}
    assert HANDS.default == "barrett" and get_hand(HANDS.default).name == "barrett"
    with pytest.raises(InputError, match=r"^unknown hand 'shadow'; available: barrett"):
        get_hand("shadow")
    with pytest.raises(ParameterError, match=r"^unknown approach 'teleport'; choose one of: rrt, straight$"):
        APPROACHES.check("teleport")


def test_cli_choices_come_from_the_registries():
    """The command line's choices are the registries' names; an unknown hand is one line, exit 2."""
    proc = subprocess.run(
        [sys.executable, "-m", "topo_drake.cli", "grasp", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0
    assert "{rrt,straight}" in proc.stdout and "{diffik,jt}" in proc.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "topo_drake.cli", "loops", "torus", "--hand", "shadow"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert bad.returncode == 2
    assert bad.stderr.startswith("topo-drake: error: unknown hand 'shadow'; available: barrett")
    assert bad.stderr.count("\n") == 1
