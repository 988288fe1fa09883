"""Scenarios: the hand, the object's collision settings, the controller and the planner as
one typed dataclass tree, loaded from YAML with ``pydrake.common.yaml.yaml_load_typed``.

A scenario file has one top-level key, ``scenario``; under it, every key is a field of
``Scenario`` (nested mappings are the nested dataclasses). The file only overrides: every
default lives in the dataclasses below (``ControllerParams``, ``StopRule``, ``VhacdParams``,
``PlannerOptions``, ``SignedDistanceSettings``), so a file names what differs, usually the
hand and its Drake model directives::

    scenario:
      hand: barrett                  # topo_drake.hands registry name
      hand_model_instance: hand      # the model instance the directives add (its palm floats)
      directives:                    # pydrake.multibody.parsing.ModelDirective list
      - add_model:
          name: hand
          file: package://topo_drake_models/barrett_hand/barrett_hand.sdf
      stop_rule:
        window: 100                  # an override of StopRule.window

Built-in scenarios live in the package (``topo_drake/scenarios/*.yaml``, found with
``importlib.resources``) and are known by their file stem (``scenario_names()``);
``load_scenario`` takes such a name or a path. An unknown or mistyped key is an
``InputError`` naming the key and the file. ``Scenario.to_dict()`` gives the JSON-ready
tree a result records, and ``scenario_from_dict`` loads it back.
"""

import copy
import re
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.multibody.parsing import ModelDirective, ModelDirectives

from topo_drake.collision import VhacdParams
from topo_drake.constants import COLLISION_DISTANCE, PLANNING_CLEARANCE
from topo_drake.control.controllers import ControllerParams
from topo_drake.control.stop_rule import StopRule
from topo_drake.control.task_map import SAFETY_DISTANCE
from topo_drake.errors import InputError, ParameterError
from topo_drake.hands import get_hand
from topo_drake.planning import DEFAULT_TIME_BUDGET, PLANNERS

CHILD_NAME = "scenario"
#: Built-in scenarios whose name starts with this are robot cells (``topo-drake pick``,
#: ``topo_drake.cell.scenario``), not hand scenarios.
CELL_PREFIX = "cell"


def _reference_vhacd() -> VhacdParams:
    return VhacdParams(
        maxConvexHulls=REFERENCE_HULLS, minimumVolumePercentErrorAllowed=REFERENCE_VOLUME_ERROR
    )


#: V-HACD of the full mesh that grasps planned from a view are verified against: finer than
#: the planner's pieces. On the YCB mug the planner's 64 hulls (0.5 % volume error) stand out of
#: the scan by a median 2.6 mm (up to 6.0 mm) at real size and 2.5 times that at 2.5x, so final
#: hands that touch the scan without entering it start the escape search inside the pieces
#: (9 of the 27 rrt hypotheses at 2.5x, 2-8 mm); 256 hulls at 0.1 % stand out by a median
#: 0.9 mm (up to 4.9 mm) and every such start is free.
REFERENCE_HULLS = 256
REFERENCE_VOLUME_ERROR = 0.1


@dataclass
class ObjectCollision:
    """The object's collision geometry: V-HACD convex pieces (a Drake Mesh would act as its
    convex hull and fill the holes the hand grasps through).

    vhacd: the pieces the hand is planned and controlled against (and verified against when
    it was planned against the same mesh); reference_vhacd: the pieces of the object's full
    mesh that the escape search and hold tests use for grasps planned from a view of it
    (``topo_drake.verify.reference``)."""

    vhacd: VhacdParams = field(default_factory=VhacdParams)
    reference_vhacd: VhacdParams = field(default_factory=_reference_vhacd)


@dataclass
class SignedDistanceSettings:
    """Signed-distance support of the task map (metres).

    collision_distance: d0, the support of the collision potential c (paper Sec. III-C: 1 cm).
    safety_distance: hand-object pairs within this distance go to the controllers' safety filter.
    """

    collision_distance: float = COLLISION_DISTANCE
    safety_distance: float = SAFETY_DISTANCE


@dataclass
class PlannerOptions:
    """Options of the approach planner (``topo_drake.planning.rrt_approach``, approach "rrt").

    planner: one of ``topo_drake.planning.PLANNERS``; time_budget: seconds per query;
    clearance: metres between the open hand and the object along the path.
    """

    planner: str = PLANNERS.default
    time_budget: float = DEFAULT_TIME_BUDGET
    clearance: float = PLANNING_CLEARANCE

    def to_kwargs(self) -> dict:
        """Keyword arguments of ``rrt_approach``."""
        return {"planner": self.planner, "time_budget": self.time_budget, "clearance": self.clearance}


@dataclass
class Scenario:
    """A floating hand and one object welded to the world (``topo_drake.scene.HandScene``).

    Attributes:
        name: the scenario's name (default: the file stem).
        hand: ``topo_drake.hands`` registry name.
        hand_model_instance: the model instance of the hand the directives add.
        directives: Drake model directives that add the hand (and anything else in the world).
        object: the object's collision settings.
        signed_distance: the task map's signed-distance support.
        controller: gains and limits of the topology controllers.
        stop_rule: when a controller run stops.
        planner: the approach planner's options.
    """

    name: str = ""
    hand: str = ""
    hand_model_instance: str = "hand"
    directives: list[ModelDirective] = field(default_factory=list)
    object: ObjectCollision = field(default_factory=ObjectCollision)
    signed_distance: SignedDistanceSettings = field(default_factory=SignedDistanceSettings)
    controller: ControllerParams = field(default_factory=ControllerParams)
    stop_rule: StopRule = field(default_factory=StopRule)
    planner: PlannerOptions = field(default_factory=PlannerOptions)

    def model_directives(self) -> ModelDirectives:
        """The directives as one ``ModelDirectives`` (for ``ProcessModelDirectives``)."""
        return ModelDirectives(directives=list(self.directives))

    def to_yaml(self) -> str:
        """The whole tree (defaults included) as scenario YAML text (``scenario:`` at the top)."""
        return yaml_dump_typed(self, child_name=CHILD_NAME)

    def to_dict(self) -> dict:
        """The whole tree (defaults included) as a JSON-ready dict (``scenario_from_dict`` inverts it)."""
        return yaml.safe_load(yaml_dump_typed(self))

    def __reduce__(self):
        # pickled (e.g. to worker processes) through its dict: Drake's ModelDirective does not pickle
        return scenario_from_dict, (self.to_dict(),)

    def __deepcopy__(self, memo):
        return Scenario(**{f.name: copy.deepcopy(getattr(self, f.name), memo) for f in fields(self)})


# ----------------------------------------------------------------------------- loading
def _scenarios_dir():
    return resources.files("topo_drake") / "scenarios"


def scenario_names() -> list[str]:
    """Names of the built-in hand scenarios (the stems of topo_drake/scenarios/*.yaml, the
    robot cells' excluded)."""
    stems = (p.name[:-5] for p in _scenarios_dir().iterdir() if p.name.endswith(".yaml"))
    return sorted(s for s in stems if not s.startswith(CELL_PREFIX))


def _key_path(node, key: str, path: tuple = ()) -> str | None:
    """Dotted path of the first mapping key ``key`` in a parsed YAML tree (None if absent)."""
    if isinstance(node, dict):
        if key in node:
            return ".".join(map(str, (*path, key)))
        items = node.items()
    elif isinstance(node, list):
        items = enumerate(node)
    else:
        return None
    for k, child in items:
        found = _key_path(child, key, (*path, k))
        if found:
            return found
    return None


def _parse(text: str, where: str, default_name: str) -> Scenario:
    """A Scenario from scenario YAML text; ``where`` names the source in error messages."""
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"scenario file {where} is not valid YAML ({first})") from None
    if not isinstance(raw, dict) or CHILD_NAME not in raw:
        raise InputError(f"scenario file {where} has no top-level '{CHILD_NAME}' key")
    if not isinstance(raw[CHILD_NAME], dict):
        raise InputError(f"scenario file {where}: '{CHILD_NAME}' must be a mapping")
    extra = sorted(set(raw) - {CHILD_NAME})
    if extra:
        raise InputError(f"scenario file {where}: unknown top-level key {extra[0]!r} (only '{CHILD_NAME}')")
    try:
        sc = yaml_load_typed(schema=Scenario, data=text, child_name=CHILD_NAME, defaults=Scenario())
    except RuntimeError as exc:
        m = re.search(r"fields \['([^']+)'", str(exc))
        if m:
            path = _key_path(raw[CHILD_NAME], m.group(1)) or m.group(1)
            raise InputError(f"scenario file {where}: unknown key {CHILD_NAME}.{path}") from None
        raise InputError(f"scenario file {where}: {str(exc).splitlines()[0]}") from None
    except (ValueError, TypeError, AssertionError) as exc:
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"scenario file {where}: a value has the wrong type ({detail})") from None
    if sc.planner.planner not in PLANNERS:
        raise InputError(
            f"scenario file {where}: planner.planner must be one of {', '.join(PLANNERS)}, "
            f"got {sc.planner.planner!r}"
        )
    try:
        sc.controller.check()
        sc.stop_rule.check()
    except ParameterError as exc:
        raise InputError(f"scenario file {where}: {exc}") from None
    if not sc.name:
        sc.name = default_name
    if not sc.hand:
        raise InputError(f"scenario file {where}: missing key {CHILD_NAME}.hand")
    if not sc.directives:
        raise InputError(f"scenario file {where}: missing key {CHILD_NAME}.directives")
    return sc


def load_scenario(source: str | Path | Scenario = "barrett") -> Scenario:
    """A Scenario from a built-in name ("barrett"), a path to a YAML file, or a Scenario."""
    if isinstance(source, Scenario):
        return source
    text = str(source)
    builtin = _scenarios_dir() / f"{text}.yaml"
    if "/" not in text and not text.endswith((".yaml", ".yml")) and builtin.is_file():
        if text.startswith(CELL_PREFIX):
            raise InputError(
                f"{text!r} is a robot-cell scenario: run it with 'topo-drake pick OBJECT --scenario {text}' "
                f"(hand scenarios: {', '.join(scenario_names())} or a scenario YAML file)"
            )
        return _parse(builtin.read_text(), f"{text}.yaml (built-in)", text)
    path = Path(text)
    if not path.is_file():
        raise InputError(
            f"unknown scenario {text!r}; available: {', '.join(scenario_names())} or a scenario YAML file"
        )
    try:
        content = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read scenario file {path} ({type(exc).__name__})") from None
    return _parse(content, str(path), path.stem)


def scenario_for(hand=None, scenario=None):
    """The scenario to load: ``scenario`` when given, else the hand's own (``Hand.scenario``),
    else "barrett"."""
    if scenario is not None:
        return scenario
    return get_hand(hand).scenario if hand is not None else "barrett"


def scenario_from_dict(data: dict) -> Scenario:
    """The Scenario of ``Scenario.to_dict()`` (for example the one a grasps.json records)."""
    if not isinstance(data, dict):
        raise InputError("the recorded scenario is not a mapping")
    return _parse(yaml.safe_dump({CHILD_NAME: data}), "(recorded scenario)", str(data.get("name", "")))


def scenario_from_yaml(text: str, name: str = "") -> Scenario:
    """A Scenario from scenario YAML text (``scenario:`` at the top)."""
    return _parse(text, "(YAML text)", name)
