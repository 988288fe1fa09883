"""The robot cell's scenario: typed dataclasses read by Drake's ``yaml_load_typed``.

A cell scenario (``topo_drake/scenarios/cell.yaml``) names the models (Drake model
directives: the KUKA iiwa 14 from ``package://drake_models``, the Barrett hand welded to its
flange through an adapter frame, the table), the plant configuration
(``MultibodyPlantConfig``: discrete time step, SAP contact), the cameras (``CameraConfig``,
rendered by ``RenderEngineVtk``), and the settings of each stage: placement of the object,
perception, reachability, arm planning, time parametrisation and execution in physics.
Every field has a default, so a scenario file states only what it changes.
"""

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from pydrake.multibody.parsing import ModelDirective
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.sensors import CameraConfig

from topo_drake.errors import InputError
from topo_drake.scenario import CELL_PREFIX

SCENARIOS_DIR = Path(str(resources.files("topo_drake") / "scenarios"))
DEFAULT_CELL = "cell"


@dataclass
class Placement:
    """Where the object rests: a seeded stable pose on the table.

    region_lo, region_hi: (2,) x-y box (m, world) the object's centre of mass is drawn from;
    clearance: gap (m) left between the object's lowest point and the table top at the start.
    """

    region_lo: list[float] = field(default_factory=lambda: [0.55, -0.12])
    region_hi: list[float] = field(default_factory=lambda: [0.68, 0.12])
    clearance: float = 0.0005


@dataclass
class Perception:
    """Depth image -> object points (see ``topo_drake.cell.perception``).

    crop_lo, crop_hi: (3,) workspace box (m, world); plane_distance: RANSAC inlier distance of
    the table plane (m); plane_iterations: RANSAC iterations; above_plane: points closer than
    this to the fitted plane are dropped as well (m); outlier_neighbours, outlier_std: open3d
    statistical outlier removal; points: the cloud handed to the loops stage is a seeded
    random subset of this size (all points when fewer).
    """

    crop_lo: list[float] = field(default_factory=lambda: [0.4, -0.4, -0.01])
    crop_hi: list[float] = field(default_factory=lambda: [1.0, 0.4, 0.3])
    plane_distance: float = 0.003
    plane_iterations: int = 300
    above_plane: float = 0.004
    outlier_neighbours: int = 20
    outlier_std: float = 2.5
    points: int = 2100


@dataclass
class Reach:
    """Inverse kinematics to the pre-grasp and the grasp (``topo_drake.cell.reach``).

    standoff: the pre-grasp palm sits this far (m) back along the approach axis from the grasp;
    min_distance: the minimum-distance constraint (m) of the robot against the table and the
    perceived object (at the grasp: against the table, and the arm against the object);
    position_tolerance (m), orientation_tolerance (rad): of the palm pose; seeds: initial guesses
    per solve (the home configuration first, then seeded random ones); approach_steps: IK
    waypoints on the straight final approach and on the lift.
    """

    standoff: float = 0.1
    min_distance: float = 0.005
    position_tolerance: float = 0.001
    orientation_tolerance: float = 0.02
    seeds: int = 4
    approach_steps: int = 6


@dataclass
class ArmPlanner:
    """OMPL in the iiwa's 7-D joint space (``topo_drake.cell.motion``).

    planner: rrtconnect | rrt | prm; time_budget: s per query; clearance: m between the robot
    and the table/perceived object at every checked configuration; resolution: joint-space
    step (rad) between collision checks along a motion.
    """

    planner: str = "rrtconnect"
    time_budget: float = 3.0
    clearance: float = 0.005
    resolution: float = 0.02


@dataclass
class Timing:
    """Time parametrisation with Drake's Toppra: fractions of the iiwa's joint velocity limits
    (the URDF's) on the way to the pre-grasp, on the straight final approach and on the lift
    (slow, so the held object is not jerked), of its acceleration limits, and Toppra's grid
    points per path."""

    velocity_scale: float = 0.6
    acceleration_scale: float = 0.4
    approach_velocity_scale: float = 0.25
    lift_velocity_scale: float = 0.1
    gridpoints: int = 200


@dataclass
class Execution:
    """Closing, lifting and judging the pick in physics (``topo_drake.cell.execute``).

    close_seconds: the set-points ramp from the pre-shape to closed in this time, each finger
    pressing with the light close effort once it meets something (``CellPhysics.close_effort``;
    without it, to the auto-grasp configuration); 2.5 s keeps the Barrett's fingers within
    their joints' velocity limits (1 rad/s over the proximal joint's 2.44 rad, 0.35 rad/s
    over the distal's 0.81 rad); then the squeeze, whose effort grows to the actuator's limit
    over squeeze_seconds; lift (m) straight up; hold (s); success when
    the object ends success_height (m) above its start and touches the hand. A hypothesis
    whose palm pose lies within same_distance (m) and same_angle (rad) of one that was
    executed and failed is not executed (the hand would meet the object as it did there).
    """

    close_seconds: float = 2.5
    squeeze_seconds: float = 0.5
    lift: float = 0.2
    hold: float = 2.0
    success_height: float = 0.15
    same_distance: float = 0.03
    same_angle: float = 0.35


@dataclass
class CellScenario:
    """A robot cell: models, plant, cameras and stage settings.

    directives: Drake model directives of the cell (robot, table); hand_mount: those of the
    hand on the robot's flange (an adapter frame, the hand's model, the weld of its palm body);
    robot, hand_instance, table: their model instance names; hand: the topo_drake.hands
    registry name of the mounted hand; palm_frame: the hand frame the grasp poses refer
    to; home: (7,) iiwa joint positions (rad) where every pick starts; hand_scenario: the
    hand-only scenario of the hypotheses (``topo_drake.scene``).
    """

    name: str = DEFAULT_CELL
    directives: list[ModelDirective] = field(default_factory=list)
    hand_mount: list[ModelDirective] = field(default_factory=list)
    robot: str = "iiwa"
    hand_instance: str = "hand"
    hand: str = "barrett"
    table: str = "table"
    table_top_frame: str = "table::table_top"
    hand_scenario: str = "barrett"
    home: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, -2.0, 0.0, 1.2, 0.0])
    plant_config: MultibodyPlantConfig = field(default_factory=MultibodyPlantConfig)
    cameras: list[CameraConfig] = field(default_factory=list)
    placement: Placement = field(default_factory=Placement)
    perception: Perception = field(default_factory=Perception)
    reach: Reach = field(default_factory=Reach)
    planner: ArmPlanner = field(default_factory=ArmPlanner)
    timing: Timing = field(default_factory=Timing)
    execution: Execution = field(default_factory=Execution)
    path: str = ""


def cell_scenario_names() -> list[str]:
    """Cell scenarios shipped with the package (file stems starting with ``CELL_PREFIX``)."""
    return sorted(p.stem for p in SCENARIOS_DIR.glob(f"{CELL_PREFIX}*.yaml"))


def load_cell_scenario(source: str | Path | CellScenario = DEFAULT_CELL) -> CellScenario:
    """A cell scenario from a shipped name ("cell") or a YAML file (key ``scenario``). A file
    other than the default cell's is read over the default cell: it states what it changes
    (a list, such as ``hand_mount`` or ``cameras``, is replaced as a whole).

    Raises InputError for an unknown name, a missing file or a file the schema rejects.
    """
    from pydrake.common.yaml import yaml_load_typed

    if isinstance(source, CellScenario):
        return source
    path = Path(source)
    if not path.suffix:
        path = SCENARIOS_DIR / f"{source}.yaml"
    if not path.is_file():
        raise InputError(
            f"unknown cell scenario {str(source)!r}; available: {', '.join(cell_scenario_names())}"
        )
    default = SCENARIOS_DIR / f"{DEFAULT_CELL}.yaml"
    base = CellScenario() if path.resolve() == default.resolve() else load_cell_scenario(DEFAULT_CELL)
    try:
        scenario = yaml_load_typed(
            schema=CellScenario, filename=str(path), child_name="scenario", defaults=base
        )
    except (RuntimeError, ValueError, TypeError, KeyError, AssertionError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"cell scenario {path} is malformed ({first})") from None
    if len(scenario.home) != 7:
        raise InputError(
            f"cell scenario {path}: home must list 7 iiwa joint positions, got {len(scenario.home)}"
        )
    if not scenario.cameras:
        raise InputError(f"cell scenario {path} has no camera")
    scenario.path = str(path)
    return scenario


def cell_scenario_for(hand: str | None, scenario: str | Path | None) -> str | Path:
    """The cell scenario of a pick: ``scenario`` when given (its hand must be ``hand`` when
    that is given too), else the shipped cell scenario that mounts ``hand`` (the default
    cell for no hand). InputError when no shipped cell mounts the hand, or the two disagree."""
    if scenario is not None:
        if hand is not None and load_cell_scenario(scenario).hand != hand:
            mounted = load_cell_scenario(scenario).hand
            raise InputError(
                f"cell scenario {scenario} mounts the {mounted} hand, not {hand}; "
                f"give one of --hand and --scenario"
            )
        return scenario
    if hand is None:
        return DEFAULT_CELL
    mounts = {load_cell_scenario(name).hand: name for name in reversed(cell_scenario_names())}
    if hand not in mounts:
        raise InputError(
            f"no shipped cell scenario mounts the hand {hand!r}; cells exist for: "
            f"{', '.join(sorted(mounts))} (or give your own with --scenario)"
        )
    return mounts[hand]
