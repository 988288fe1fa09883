"""The topology task map and controllers as Drake systems (paper Sec. III-C)."""

import numpy as np
import pytest

pytest.importorskip("pydrake")

from topo_drake.control.controllers import (
    ControllerParams,
    DiffIKController,
    JacobianTransposeController,
    task_error,
)
from topo_drake.control.diagram import GraspDiagram, StopRule
from topo_drake.control.task_map import SegmentTarget, collision_potential, evaluate_task_map
from topo_drake.grasp import subdivide_loop
from topo_drake.invariants import projected_winding
from topo_drake.io import load_points
from topo_drake.objects import get_mesh
from topo_drake.planning import initial_configuration
from topo_drake.topology import find_loops, segment_frames

pytestmark = pytest.mark.xdist_group("drake_torus")


@pytest.fixture(scope="module")
def torus_setup():
    cloud = load_points("torus", seed=0)
    loops = find_loops(cloud.points)
    assert len(loops.loops) == 1
    frames = segment_frames(subdivide_loop(loops.loops[0].vertices))
    system = GraspDiagram(cloud.mesh)
    return cloud, loops, frames, system


def _perturbed(scene, q, dp):
    pose, u = scene.pose_u_from(q)
    pose2, u2 = scene.integrate(pose, u, dp, 1.0)
    return scene.q_from(pose2, u2)


def _gamma(system, target, q):
    system.set_q(q)
    return evaluate_task_map(system.scene, target, system.scene.plant_context, system.query_object())


def _near_contact(system, target, q0):
    """Advance the controller until some hand link is within the 1 cm collision band."""
    run = system.run(target, q0, StopRule(max_iterations=400))
    return run.q


@pytest.mark.parametrize("where", ["start", "near contact"])
def test_task_jacobian_equals_finite_differences(torus_setup, where):
    cloud, loops, frames, system = torus_setup
    target = SegmentTarget.from_frames(frames, 3)
    q, _ = initial_configuration(system, target)
    if where == "near contact":
        q = _near_contact(system, target, q)
    gamma, J, sd = _gamma(system, target, q)
    if where == "near contact":
        assert gamma[3] > 0, "the configuration should be inside the collision band"
    rng = np.random.default_rng(1)
    n = system.hand.n_tangent
    h = 1e-6
    # u must stay inside its limits for a two-sided difference (the open spread is at 0)
    _, u = system.scene.pose_u_from(q)
    hand = system.hand
    free = np.r_[np.ones(6), (u > hand.u_lower + 1e-4) & (u < hand.u_upper - 1e-4)]
    for _ in range(3):
        dp = rng.normal(size=n) * free
        dp /= np.linalg.norm(dp)
        gp = _gamma(system, target, _perturbed(system.scene, q, h * dp))[0]
        gm = _gamma(system, target, _perturbed(system.scene, q, -h * dp))[0]
        fd = (gp - gm) / (2 * h)
        np.testing.assert_allclose(J @ dp, fd, rtol=2e-4, atol=2e-6)


def test_windings_are_the_projected_winding_numbers(torus_setup):
    cloud, loops, frames, system = torus_setup
    target = SegmentTarget.from_frames(frames, 0)
    q, w0 = initial_configuration(system, target)
    system.set_q(q)
    curves = system.scene.control_curves()
    ref = [projected_winding(c, target.M, target.T) for c in curves]  # default basis: same value
    np.testing.assert_allclose(w0, ref, atol=1e-12)
    assert np.all(w0 > 0), "the start pose must give positive initial windings (paper Sec. IV)"


def test_collision_potential_is_c1_and_zero_beyond_1cm():
    rows = np.eye(2)
    c, g = collision_potential(np.array([0.02, 0.011]), rows)
    assert c == 0 and np.all(g == 0)
    # continuity of value and derivative at d0 = 1 cm
    eps = 1e-7
    c_in, g_in = collision_potential(np.array([0.01 - eps]), rows[:1])
    assert c_in < 1e-9 and abs(g_in[0]) <= 2.01 * eps / 0.01**2  # slope -> 0 at d0
    c0, _ = collision_potential(np.array([0.0]), rows[:1])
    assert c0 == pytest.approx(1.0)
    # rises monotonically as the distance goes to 0
    d = np.linspace(0.0099, 0.0, 20)
    vals = [collision_potential(np.array([x]), rows[:1])[0] for x in d]
    assert np.all(np.diff(vals) > 0)


def test_task_error_follows_eq5():
    e = task_error(np.array([0.3, 0.4, 0.02, 0.1, 0.005]), 2, 0.8)
    np.testing.assert_allclose(e, [0.8, 0.8, -0.02, -0.1, -0.005])


@pytest.mark.parametrize("controller", ["diffik", "jt"])
def test_controller_raises_the_windings_on_a_torus(torus_setup, controller):
    cloud, loops, frames, system = torus_setup
    sys_ = (
        system
        if controller == "diffik"
        else GraspDiagram(cloud.mesh, controller="jt", decomposition=system.scene.decomposition)
    )
    target = SegmentTarget.from_frames(frames, 5)
    q0, w0 = initial_configuration(sys_, target)
    run = sys_.run(target, q0)
    assert run.reason in ("converged", "stuck"), run.reason  # settled, not cut off by the cap
    w = run.windings[-1]
    assert np.all(w > w0 + 0.2), (w0, w, run.reason)
    sd = sys_.signed_distance(run.q, 0.05)
    assert sd.min_distance >= -0.002


def test_every_system_has_named_ports(torus_setup):
    system = torus_setup[3]
    names = {"topology_task_map", "differential_ik_controller", "position_to_geometry_pose"}
    seen = set()
    for sub in system.diagram.GetSystems():
        seen.add(sub.get_name())
        for i in range(sub.num_input_ports()):
            assert not sub.get_input_port(i).get_name().startswith("u"), sub.get_name()
        for i in range(sub.num_output_ports()):
            assert not sub.get_output_port(i).get_name().startswith("y"), sub.get_name()
    assert names <= seen
    tm = system.task_map
    inputs = [tm.get_input_port(i).get_name() for i in range(tm.num_input_ports())]
    outputs = {tm.get_output_port(i).get_name() for i in range(tm.num_output_ports())}
    assert inputs == ["hand_positions", "query_object"]
    assert outputs >= {"task_coordinates", "task_jacobian"}
    ctrl = system.controller
    assert ctrl.GetOutputPort("hand_positions") is not None
    assert isinstance(ctrl, DiffIKController)
    assert issubclass(JacobianTransposeController, type(ctrl).__mro__[1])


def test_controller_parameters_are_checked():
    from topo_drake.errors import ParameterError

    with pytest.raises(ParameterError, match="delta"):
        ControllerParams(delta=0.0).check()
    with pytest.raises(ParameterError, match="stop_rule max_penetration"):
        StopRule(max_penetration=-1.0).check()


def test_scenario_sections_configure_the_diagram(tmp_path):
    """A scenario file's overrides reach the controller, the stop rule, the task map and the planner."""
    from importlib import resources

    from topo_drake.collision import convex_decomposition

    path = tmp_path / "mine.yaml"
    path.write_text(
        (resources.files("topo_drake") / "scenarios" / "barrett.yaml").read_text()
        + "  controller: {delta: 0.5}\n  stop_rule: {window: 50}\n  planner: {time_budget: 1.5}\n"
        "  signed_distance: {collision_distance: 0.008}\n"
    )
    mesh = get_mesh("torus")
    system = GraspDiagram(mesh, decomposition=convex_decomposition(mesh), scenario=path)
    params = system.controller.params
    assert params.delta == 0.5 and params.period == ControllerParams().period
    assert system.stop_rule.window == 50 and system.planner_options["time_budget"] == 1.5
    assert system.task_map._d0 == 0.008


def test_safety_filter_is_the_exact_projection():
    """safe_step equals the QP min |x - dp|^2 s.t. A x >= b solved by scipy's SLSQP."""
    from scipy.optimize import minimize

    ctrl = JacobianTransposeController.__new__(JacobianTransposeController)
    ctrl.params = ControllerParams()
    p = ctrl.params
    rng = np.random.default_rng(0)
    for _ in range(50):
        K = int(rng.integers(1, 8))
        A, d, dp = rng.normal(size=(K, 10)), rng.uniform(0.002, 0.02, K), rng.normal(size=10)
        b = -p.damping * (d - p.clearance) / p.period
        x = ctrl.safe_step(dp, d, A)
        ref = minimize(
            lambda z, dp=dp: 0.5 * np.sum((z - dp) ** 2),
            dp,
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": lambda z, A=A, b=b: A @ z - b}],
            options={"ftol": 1e-12, "maxiter": 500},
        ).x
        np.testing.assert_allclose(x, ref, atol=1e-6)
        assert np.all(A @ x >= b - 1e-7)
    free = rng.normal(size=10)
    np.testing.assert_array_equal(ctrl.safe_step(free, np.array([0.5]), np.zeros((1, 10))), free)


def test_diffik_is_not_stuck_by_a_coordinate_at_its_limit(torus_setup):
    """The paper's start lies symmetric about Pi_i, so the plane distance d moves only with
    the Barrett's spread; with the spread at its lower limit d cannot fall. Drake's DiffIK keeps
    the direction of the task velocity, so that one row used to stop the whole step (stuck);
    now its rate is held at 0 and the windings still rise, the spread staying at its limit.
    Off the limit the spread closes to lower d as before."""
    *_, system = torus_setup
    ctrl = DiffIKController(system.scene)
    gamma = np.array([0.083, 0.083, 0.016, 0.0, 0.0])  # w1, w2 (turns), d (m), c, r (m)
    J = np.zeros((5, 10))
    J[0, :7] = [-2.2e-3, 2.6e-3, -8.7e-3, -2.76e-2, 1.8e-3, -0.188, 0.0]  # the windings: palm
    J[1, :7] = [2.0e-4, -2.5e-3, 9.0e-3, -2.76e-2, 1.8e-3, -0.188, 0.0]
    J[0, 7], J[1, 8] = -3.1e-2, -3.1e-2
    J[2, 6] = 0.0453  # d: the spread only
    at_limit = np.array([0.0, 0.5, 0.5, 0.5])
    V = ctrl._gains * task_error(gamma, 2, ctrl.params.delta)
    held = ctrl.reachable_rates(V, J, at_limit)
    assert held[2] == 0.0 and np.array_equal(np.delete(held, 2), np.delete(V, 2))
    dp, ok = ctrl.step(gamma, J, at_limit)
    assert ok and abs(dp[6]) < 1e-9  # a usable step; the spread stays at 0
    assert (J[:2] @ dp > 0).all()  # both windings rise
    off = np.array([0.3, 0.5, 0.5, 0.5])
    assert np.array_equal(ctrl.reachable_rates(V, J, off), V)
    dp, ok = ctrl.step(gamma, J, off)
    assert ok and dp[6] < 0  # the spread closes towards the plane
