"""Escape search and hold test on constructed cases whose answers are known by construction
(``topo_drake.verify.cases``: a ring threaded through the closed hand's finger tunnel, a block
on the flat palm, a ball beside the open hand)."""

import math

import numpy as np
import pytest
import trimesh

pytest.importorskip("pydrake")
pytest.importorskip("ompl")
from pydrake.geometry import Box
from pydrake.math import RigidTransform

from topo_drake.errors import ParameterError
from topo_drake.hands import get_hand
from topo_drake.scene import HandScene
from topo_drake.verify.cases import (
    CLOSED,
    FLAT,
    RING,
    ball_beside_palm,
    block_on_palm,
    block_on_thumb,
    ring_mesh,
    ring_pieces,
)
from topo_drake.verify.checker import EscapeChecker, erode_piece, hand_shapes_at
from topo_drake.verify.escape import RESOLUTION, search_escape
from topo_drake.verify.hold import Phase, default_protocol, gravity_phases, run_hold
from topo_drake.verify.plant import build_hold_plant
from topo_drake.verify.settings import PhysicsSettings, finger_targets, object_inertia


@pytest.fixture(scope="module")
def hand_scene():
    return HandScene(None)


@pytest.fixture(scope="module")
def ring():
    return ring_mesh(), ring_pieces()


@pytest.fixture(scope="module")
def block():
    """A 4 cm cube resting on the flat palm (0.1 mm above it)."""
    return block_on_palm()


@pytest.fixture(scope="module")
def ball():
    """A 3 cm ball 1.5 cm beside the palm's rim."""
    return ball_beside_palm()


# ----------------------------------------------------------------------------- escape search
def test_ring_on_closed_hand_has_no_escape(hand_scene, ring):
    mesh, dec = ring
    shapes = hand_shapes_at(hand_scene, RigidTransform(), CLOSED)
    res = search_escape(shapes, dec.pieces, mesh.center_mass, budget=2.0, seed=1)
    assert res.start_penetration == 0.0 and res.shrunk_by == 0.0
    assert not res.found and res.status == "no escape found"
    assert res.checks > 200  # it searched
    assert res.cpu_seconds >= 1.9 and res.seconds >= res.cpu_seconds - 0.1


def test_ring_escapes_the_open_hand_within_a_second(hand_scene, ring):
    mesh, dec = ring
    shapes = hand_shapes_at(hand_scene, RigidTransform(), hand_scene.hand.open_u)
    res = search_escape(shapes, dec.pieces, mesh.center_mass, budget=10.0, seed=0)
    assert res.found and res.status == "escaped"
    assert res.cpu_seconds < 1.0
    end = np.array(res.path[-1][:3])
    assert np.linalg.norm(end - mesh.center_mass) >= 0.5
    assert res.path_length >= 0.5
    # every waypoint of the path is collision-free under a fresh checker
    checker = EscapeChecker(shapes, dec.pieces, mesh.center_mass)
    assert all(checker.valid(p[:3], p[3:]) for p in res.path)


def test_ball_beside_open_hand_escapes(hand_scene, ball):
    mesh, dec = ball
    shapes = hand_shapes_at(hand_scene, RigidTransform(), hand_scene.hand.open_u)
    for planner in ("rrtconnect", "bitstar"):
        res = search_escape(shapes, dec.pieces, mesh.center_mass, budget=10.0, planner=planner)
        assert res.found and res.cpu_seconds < 1.0, planner


def test_block_on_flat_palm_escapes(hand_scene, block):
    mesh, dec = block
    shapes = hand_shapes_at(hand_scene, RigidTransform(), FLAT)
    res = search_escape(shapes, dec.pieces, mesh.center_mass, budget=10.0)
    assert res.found and res.cpu_seconds < 1.0


def _closed_box_of_plates(inner=0.06, wall=0.003):
    """Six 3 mm plates enclosing a cube of side ``inner`` about the origin: [(Box, X)]."""
    h = inner / 2 + wall / 2
    out = []
    for axis in range(3):
        for sign in (-1, 1):
            size = [inner + 2 * wall] * 3
            size[axis] = wall
            p = np.zeros(3)
            p[axis] = sign * h
            out.append((Box(*size), RigidTransform(p)))
    return out


def test_resolution_never_jumps_a_3mm_wall():
    """A cube inside a closed box of 3 mm plates cannot get out; at a coarse resolution the
    planner jumps the walls (so the test can fail)."""
    cube = trimesh.creation.box([0.02, 0.02, 0.02])
    plates = _closed_box_of_plates()
    fine = search_escape(plates, [cube.vertices], np.zeros(3), budget=1.0, resolution=RESOLUTION)
    assert not fine.found
    coarse = search_escape(plates, [cube.vertices], np.zeros(3), budget=5.0, resolution=0.05)
    assert coarse.found


def test_sphere_broad_phase_agrees_with_drake(hand_scene, ring):
    """Every pose the spheres call free is free for Drake (the closed hand, the ring near
    and far, random orientations), and the spheres do decide some poses."""
    mesh, dec = ring
    shapes = hand_shapes_at(hand_scene, RigidTransform(), CLOSED)
    checker = EscapeChecker(shapes, dec.pieces, mesh.center_mass)
    rng = np.random.default_rng(0)
    decided = 0
    for scale in (0.005, 0.05, 0.2):
        for _ in range(150):
            x = mesh.center_mass + scale * rng.normal(size=3)
            q = rng.normal(size=4)
            q /= np.linalg.norm(q)
            drake_free = not checker._set(x, q).HasCollisions()
            if checker.apart(*map(float, x)):
                decided += 1
                assert drake_free
            assert checker.valid(x, q) == drake_free
    assert decided > 50


def test_start_penetration_moves_the_object_out():
    """A cube 0.5 mm into a plate starts 0.6 mm above it, its shape kept, and escapes."""
    cube = trimesh.creation.box([0.02, 0.02, 0.02])
    plate = [(Box(0.1, 0.1, 0.003), RigidTransform([0, 0, -0.0115 + 0.0005]))]  # 0.5 mm into the cube
    res = search_escape(plate, [cube.vertices], np.zeros(3), budget=5.0)
    assert res.start_penetration == pytest.approx(0.0005, abs=1e-5)
    assert res.shrunk_by == 0.0 and res.start_shift == pytest.approx(0.0006, abs=1e-5)
    assert res.found
    assert np.allclose(res.path[0][:3], [0, 0, 0.0006], atol=1e-5)  # the search began there


def test_start_pinched_from_both_sides_shrinks_the_pieces():
    """Between two plates each 0.5 mm into it no translation frees the cube: it is eroded."""
    cube = trimesh.creation.box([0.02, 0.02, 0.02])
    plates = [(Box(0.1, 0.1, 0.003), RigidTransform([0, 0, s * (0.0115 - 0.0005)])) for s in (-1, 1)]
    res = search_escape(plates, [cube.vertices], np.zeros(3), budget=0.5)
    assert res.start_penetration == pytest.approx(0.0005, abs=1e-5)
    assert res.start_shift == 0.0 and res.shrunk_by == pytest.approx(0.0006, abs=1e-5)
    assert res.status in ("escaped", "no escape found") and res.checks > 1  # it searched


def window_box(inner: float, window: float, wall: float = 0.003) -> list:
    """[(Box, pose)] of a closed box of inner side ``inner`` (m) about the origin whose top
    wall has a square window of side ``window`` in its middle."""
    h, t = inner / 2, wall
    walls = [
        (Box(inner + 2 * t, inner + 2 * t, t), [0, 0, -h - t / 2]),  # bottom
        (Box(t, inner + 2 * t, inner), [-h - t / 2, 0, 0]),
        (Box(t, inner + 2 * t, inner), [h + t / 2, 0, 0]),
        (Box(inner, t, inner), [0, -h - t / 2, 0]),
        (Box(inner, t, inner), [0, h + t / 2, 0]),
    ]
    side = (inner + 2 * t - window) / 2  # the top wall: four bars round the window
    off = window / 2 + side / 2
    walls += [
        (Box(side, inner + 2 * t, t), [-off, 0, h + t / 2]),
        (Box(side, inner + 2 * t, t), [off, 0, h + t / 2]),
        (Box(window, side, t), [0, -off, h + t / 2]),
        (Box(window, side, t), [0, off, h + t / 2]),
    ]
    return [(shape, RigidTransform(np.array(p, dtype=float))) for shape, p in walls]


def test_ball_pressed_into_a_box_floor_stays_caged():
    """A 24 mm ball in a closed box whose only opening is a 23 mm window: caged by
    construction. The ball starts 1.9 mm into the floor; moved out, it keeps its size and finds
    no way out."""
    box = window_box(0.06, 0.023)
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.012)
    c = np.array([0.0, 0.0, -0.03 + 0.012 - 0.0019])
    res = search_escape(box, [ball.vertices + c], c, budget=3.0, seed=2)
    assert res.start_penetration == pytest.approx(0.0019, abs=2e-5)
    assert res.shrunk_by == 0.0 and res.start_shift == pytest.approx(0.002, abs=3e-5)
    assert not res.found and res.status == "no escape found"


def test_the_eroded_ball_would_escape_the_box():
    """The control: the same ball eroded by that depth (20 mm) gets out through the window, the
    false escape that eroding a pressed object instead of moving it out would report."""
    box = window_box(0.06, 0.023)
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.012)
    small = erode_piece(ball.vertices, 0.002)
    c = np.array([0.0, 0.0, -0.03 + 0.0101])
    res = search_escape(box, [small + c], c, budget=20.0, seed=2)
    assert res.start_penetration == 0.0 and res.found
    assert max(p[2] for p in res.path) > 0.03  # through the top wall's window


def test_erode_piece_is_exact_on_a_cube():
    cube = trimesh.creation.box([0.02, 0.02, 0.02]).vertices
    out = erode_piece(cube, 0.001)
    assert np.allclose(np.sort(np.abs(out), axis=0).max(axis=0), 0.009)
    assert np.allclose(np.abs(out), 0.009)
    assert erode_piece(cube, 0.011) is None


def test_escape_parameters_checked():
    with pytest.raises(ParameterError):
        search_escape([], [np.eye(3)], np.zeros(3), planner="prm")
    with pytest.raises(ParameterError):
        search_escape([], [np.eye(3)], np.zeros(3), budget=0.0)


# ----------------------------------------------------------------------------- hold test
def test_ring_on_closed_hand_held_at_cage_friction(ring):
    mesh, dec = ring
    hold = build_hold_plant(mesh, dec.pieces)
    res = run_hold(hold, RigidTransform(), CLOSED, 0.05)
    assert res.held and res.simulated == pytest.approx(8.5)
    assert res.left_in == ""


def test_heavy_thin_ring_stays_caged_without_sinking_into_the_fingers(ring):
    """The 1 cm tube of the caged ring, made as heavy as the chair (2.7 kg: 80 times the
    density), levers its weight into the fingers under every gravity direction: at the cage
    friction the closed hand keeps it (linked by construction), and no contact sinks a quarter
    of the tube's thickness in (a convex piece pushed past half of it comes out the far side)."""
    mesh, dec = ring
    s = PhysicsSettings(density=80_000.0)
    hold = build_hold_plant(mesh, dec.pieces, settings=s)
    assert hold.mass.mass == pytest.approx(2.7, abs=0.05)
    res = run_hold(hold, RigidTransform(), CLOSED, s.cage_friction)
    assert res.held and res.left_in == "" and res.simulated == pytest.approx(8.5)
    assert 0.0 < res.penetration < 0.25 * 2 * RING["minor"]


def test_ball_beside_open_hand_falls(ball):
    mesh, dec = ball
    hold = build_hold_plant(mesh, dec.pieces)
    res = run_hold(hold, RigidTransform(), get_hand("barrett").open_u, 0.5)
    assert not res.held and not res.firm
    assert res.left_in.startswith("gravity")


def test_block_on_flat_palm_held_under_minus_z_only(block):
    mesh, dec = block
    hold = build_hold_plant(mesh, dec.pieces)
    down = run_hold(
        hold, RigidTransform(), FLAT, 0.5, protocol=[Phase("settle", 0.5)] + gravity_phases(["-z"])
    )
    assert down.held and down.firm and down.max_displacement < 0.002
    full = run_hold(hold, RigidTransform(), FLAT, 0.5)
    assert not full.held and full.left_in == "gravity +x"  # the first direction along the palm


def test_a_heavy_load_presses_a_finger_onto_its_stop_not_past_it():
    """A 9 kg box (150 000 kg/m^3) laid on the flat thumb under -z gravity presses its
    proximal link down with 2.9 N m, past what the squeeze (0.05 rad at 20 N m/rad: 1 N m)
    pushes back: the joint comes to rest on its stop at 0, as the hand's mechanical stop
    holds it, and the box stays on the finger."""
    mesh, dec = block_on_thumb()
    hold = build_hold_plant(mesh, dec.pieces, settings=PhysicsSettings(density=150_000.0))
    assert hold.mass.mass == pytest.approx(9.0)
    res = run_hold(
        hold, RigidTransform(), FLAT, 0.5, protocol=[Phase("settle", 0.5)] + gravity_phases(["-z"])
    )
    assert res.held and res.final_displacement < 0.01
    q = dict(zip(hold.hand.joint_names, hold.plant.GetPositions(hold.plant_context)[hold.joint_q]))
    assert q["f3_proximal_joint"] == pytest.approx(0.0, abs=0.002)


@pytest.fixture(scope="module")
def block_plant(block):
    mesh, dec = block
    return build_hold_plant(mesh, dec.pieces)


@pytest.mark.parametrize("tan_angle, mu, sticks", [(0.3, 0.5, True), (0.7, 0.5, False), (0.3, 0.05, False)])
def test_block_on_tilted_palm_follows_the_friction_cone(block_plant, tan_angle, mu, sticks):
    """Gravity tilted from -z by atan(tan_angle): the block sticks iff tan_angle < mu (the
    friction set in the context, the plant built once)."""
    c = 9.81 / math.hypot(1.0, tan_angle)
    tilt = Phase("tilted", 0.5, (c * tan_angle, 0.0, -c))
    res = run_hold(block_plant, RigidTransform(), FLAT, mu, protocol=[Phase("settle", 0.2), tilt])
    slid = res.final_displacement
    if sticks:
        assert slid < 0.002
    else:  # sliding: (g sin - mu g cos) t^2 / 2 = 0.2 m (0.7, 0.5) or 0.29 m (0.3, 0.05) in 0.5 s
        assert slid > 0.05


def test_hand_model_has_valid_dynamics(block_plant):
    """Every hand body of the model has a physically valid inertia and every finger joint an
    effort-limited actuator (the model's SDF drives the PD control)."""
    plant = block_plant.plant
    for b in plant.GetBodyIndices(block_plant.hand_instance):
        body = plant.get_body(b)
        M = body.CalcSpatialInertiaInBodyFrame(block_plant.plant_context)
        assert M.IsPhysicallyValid() and body.default_mass() > 0, body.name()
    assert plant.num_actuated_dofs(block_plant.hand_instance) == len(block_plant.hand.joint_names)


def test_protocol_is_the_documented_one():
    phases = default_protocol(seed=3)
    assert [p.name for p in phases[:7]] == [
        "settle",
        "gravity +x",
        "gravity -x",
        "gravity +y",
        "gravity -y",
        "gravity +z",
        "gravity -z",
    ]
    assert sum(p.duration for p in phases) == pytest.approx(8.5)
    shakes = phases[7:]
    assert len(shakes) == 3 and all(np.linalg.norm(p.shake) == pytest.approx(1.0) for p in shakes)
    assert shakes[0].acceleration(0.125) == pytest.approx(
        np.array(shakes[0].accel) + 9.81 * np.array(shakes[0].shake)
    )
    assert default_protocol(seed=3) == phases and default_protocol(seed=4) != phases


# ----------------------------------------------------------------------------- settings
def test_mass_rule():
    cube = trimesh.creation.box([0.1, 0.1, 0.1])
    m = object_inertia(cube)
    assert m.watertight and m.mass == pytest.approx(1.0)
    assert np.allclose(m.inertia, np.eye(3) * 1.0 * (0.01 + 0.01) / 12)
    open_cube = trimesh.Trimesh(cube.vertices, cube.faces[:-2])  # two faces missing
    m = object_inertia(open_cube, [cube.vertices])
    assert not m.watertight and m.mass == pytest.approx(0.3)
    assert np.allclose(m.inertia, np.eye(3) * 0.3 * 0.02 / 12)


def test_finger_targets_add_the_squeeze_through_the_coupling():
    hand = get_hand("barrett")
    s = PhysicsSettings()
    u = np.array([0.1, 1.0, 1.2, 0.8])
    t = finger_targets(hand, u, s)
    base = hand.coupling @ u
    delta = t - base
    assert delta[:2] == pytest.approx([0, 0])  # spread untouched
    assert delta[2::2] == pytest.approx([s.squeeze] * 3)  # proximal
    assert delta[3::2] == pytest.approx([s.squeeze / 3] * 3)  # distal, through the 1/3 gearing
    assert finger_targets(hand, CLOSED, s)[2] == pytest.approx(math.radians(140))  # clipped at the limit
    with pytest.raises(ParameterError):
        PhysicsSettings(time_step=0.002)


# ----------------------------------------------------------------------------- summary
def test_roc_auc_is_the_pairwise_ordering_probability():
    from topo_drake.verify.summary import roc_auc, roc_curve

    rng = np.random.default_rng(0)
    s = np.round(rng.normal(size=60), 1)  # with ties
    y = rng.random(60) < 0.4
    pos, neg = s[y], s[~y]
    brute = np.mean([(p > n) + 0.5 * (p == n) for p in pos for n in neg])
    assert roc_auc(s, y) == pytest.approx(brute)
    fpr, tpr = roc_curve(s, y)
    assert np.trapezoid(tpr, fpr) == pytest.approx(brute)  # the area under the curve it draws
    assert roc_auc([0.1, 0.2, 0.9, 1.2], [False, False, True, True]) == 1.0
    assert roc_auc([0.1, 0.2, 0.9, 1.2], [True, True, False, False]) == 0.0
    assert math.isnan(roc_auc([0.1, 0.2], [True, True]))


def test_verification_summary_shares():
    from topo_drake.verify.summary import verification_summary

    def hyp(g, caged, held, cage):
        return {
            "max_gauss_linking": g,
            "verification": {
                "escape": {"status": "no escape found" if caged else "escaped"},
                "hold": {"held": held},
                "cage_hold": {"held": cage},
            },
        }

    hs = [
        hyp(1.2, True, True, True),
        hyp(0.9, True, True, False),
        hyp(0.1, False, True, False),
        hyp(0.0, False, False, False),
        {"max_gauss_linking": 2.0},
    ]  # the last one not verified
    s = verification_summary(hs)
    assert s["verified"] == 4
    assert s["caged"] == 0.5 and s["held"] == 0.75 and s["cage_held"] == 0.25
    assert s["auc_caged"] == 1.0 and s["auc_cage_held"] == 1.0 and s["auc_held"] == 1.0


def test_gli_verdict_figure_reports_each_verdicts_auc():
    from topo_drake.verify.figures import plot_gli_verdicts

    rng = np.random.default_rng(1)
    hs = []
    for g in np.round(rng.uniform(0, 1.5, 30), 2):
        caged, held, cage = bool(g > 0.7), bool(rng.random() < g / 1.5), bool(g > 1.0 and rng.random() < 0.7)
        hs.append(
            {
                "max_gauss_linking": float(g),
                "verification": {
                    "escape": {"status": "no escape found" if caged else "escaped"},
                    "hold": {"held": held},
                    "cage_hold": {"held": cage},
                },
            }
        )
    fig = plot_gli_verdicts(hs)
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    g = np.array([h["max_gauss_linking"] for h in hs])
    for label, key in (("caged", "escape"), ("held", "hold"), ("cage-held", "cage_hold")):
        if key == "escape":
            y = np.array([h["verification"]["escape"]["status"] == "no escape found" for h in hs])
        else:
            y = np.array([h["verification"][key]["held"] for h in hs])
        pos, neg = g[y], g[~y]
        brute = np.mean([(p > n) + 0.5 * (p == n) for p in pos for n in neg])  # pairwise ordering
        (text,) = [t for t in legend if t.startswith(label + " ")]
        assert text.endswith(f"AUC {brute:.2f}")
    ticks = [t.get_text() for t in fig.axes[1].get_xticklabels()]
    assert ticks[:2] == [f"yes ({int(sum(g > 0.7))})", f"no ({int(sum(g <= 0.7))})"]
