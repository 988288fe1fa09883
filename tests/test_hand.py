"""The Barrett hand model and kinematics against an independent D-H implementation (BH8 manual)."""

import logging
import math

import numpy as np
import pytest

from topo_drake.errors import InputError, ParameterError
from topo_drake.hands import get_hand, hand_names

pydrake = pytest.importorskip("pydrake")
from pydrake.common.eigen_geometry import Quaternion  # noqa: E402
from pydrake.math import RigidTransform, RotationMatrix  # noqa: E402
from pydrake.multibody.parsing import Parser  # noqa: E402
from pydrake.multibody.plant import MultibodyPlant  # noqa: E402

from topo_drake.poses import as_pose, pose_to_list  # noqa: E402
from topo_drake.scene import HandScene  # noqa: E402

# D-H table of the BH8-280/282 user manual (numbers typed in from the manual, not imported from the package).
AW, A1, A2, A3, DW, D3 = 0.025, 0.05, 0.07, 0.05, 0.084, 0.0095
PHI2, PHI3 = 0.0, math.radians(42.0)
R_, J_ = {1: -1, 2: 1, 3: 0}, {1: 1, 2: 1, 3: -1}


def craig(a, alpha, d, theta):
    """Craig's (modified) D-H transform from {i-1} to {i}."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def finger_origins(k, spread, flex):
    """Origins of frames 1..4 (knuckle, proximal, distal, tip) of finger k in the wrist frame, (4,3)."""
    theta2, theta3 = flex, flex / 3.0
    Ts = [
        craig(R_[k] * AW, 0.0, DW, R_[k] * spread - math.pi / 2 * J_[k]),
        craig(A1, math.pi / 2, 0.0, theta2 + PHI2),
        craig(A2, 0.0, 0.0, theta3 + PHI3),
        craig(A3, -math.pi / 2, D3, 0.0),
    ]
    T = np.eye(4)
    out = []
    for Ti in Ts:
        T = T @ Ti
        out.append(T[:3, 3].copy())
    return np.array(out)


def dh_curves(X, u):
    """alpha_1, alpha_2 from the D-H chain: tip, distal, proximal, knuckle of F1/F2, then F3 reversed."""
    fs = {k: finger_origins(k, u[0], u[k]) for k in (1, 2, 3)}
    # F3 runs from its base (frame 1) out to its tip: frames 1, 2, 3, 4.
    curves = [np.vstack([fs[k][::-1], fs[3]]) for k in (1, 2)]
    M = X.GetAsMatrix4()
    return [(M[:3, :3] @ c.T).T + M[:3, 3] for c in curves]


def random_config(rng, hand):
    q = rng.normal(size=4)
    X = RigidTransform(Quaternion(q / np.linalg.norm(q)), rng.uniform(-0.5, 0.5, 3))
    u = rng.uniform(hand.u_lower, hand.u_upper)
    return X, u


@pytest.fixture(scope="module")
def scene():
    return HandScene()


def test_registry_and_description():
    hand = get_hand("barrett")
    assert "barrett" in hand_names()
    assert hand.nu == 4 and hand.n_tangent == 10
    assert hand.actuated_names == ("spread", "f1", "f2", "f3")
    assert len(hand.control_curves) == 2
    assert hand.control_curves[0][0] == "f1_tip" and hand.control_curves[1][0] == "f2_tip"
    assert all(c[-1] == "f3_tip" for c in hand.control_curves)
    np.testing.assert_allclose(hand.approach_axis_P, [0, 0, 1])
    d = hand.to_dict()
    assert d["coupling"][3][1] == pytest.approx(1 / 3)


def test_unknown_hand_message():
    with pytest.raises(InputError, match=r"unknown hand 'shadow'; available: barrett"):
        get_hand("shadow")
    with pytest.raises(InputError, match="unknown hand"):
        HandScene(hand="shadow")


def test_model_loads_without_warnings():
    records = []

    class Capture(logging.Handler):
        def emit(self, record):
            records.append(record.getMessage())

    log = logging.getLogger("drake")
    h = Capture(level=logging.DEBUG)
    log.addHandler(h)
    try:
        plant = MultibodyPlant(0.0)
        parser = Parser(plant)
        parser.SetStrictParsing()  # warnings become errors
        (model,) = parser.AddModels(str(get_hand("barrett").model_file))
        plant.Finalize()
    finally:
        log.removeHandler(h)
    assert [m for m in records if "warn" in m.lower()] == []
    assert plant.num_positions() == 7 + 8 and plant.num_velocities() == 6 + 8
    masses = [plant.get_body(b).default_mass() for b in plant.GetBodyIndices(model)]
    assert 1.1 < sum(masses) < 1.3
    ctx = plant.CreateDefaultContext()
    for b in plant.GetBodyIndices(model):
        body = plant.get_body(b)
        I = body.CalcSpatialInertiaInBodyFrame(ctx).CalcRotationalInertia().CopyToFullMatrix3()
        assert np.all(np.linalg.eigvalsh(I) > 0)
    assert HandScene().parse_log == []


def test_forward_kinematics_equals_dh_table(scene):
    rng = np.random.default_rng(7)
    hand = scene.hand
    worst = 0.0
    for _ in range(120):
        X, u = random_config(rng, hand)
        scene.set_configuration(X, u)
        got = scene.control_curves()
        want = dh_curves(X, u)
        for g, w in zip(got, want):
            assert g.shape == (8, 3)
            worst = max(worst, np.abs(g - w).max())
    assert worst < 1e-9


def test_fingertip_at_zero_matches_hand_dimensions(scene):
    scene.set_configuration(RigidTransform(), np.zeros(4))
    a1, a2 = scene.control_curves()
    # F3 flat (theta2 = 0, theta3 = 0 + 42 deg): tip = base + A1 + A2 along y, then the bent distal.
    tip3 = a1[-1]
    want = np.array(
        [
            0.0,
            A1 + A2 + A3 * math.cos(PHI3) - D3 * math.sin(PHI3),
            DW + A3 * math.sin(PHI3) + D3 * math.cos(PHI3),
        ]
    )
    np.testing.assert_allclose(tip3, want, atol=1e-12)
    np.testing.assert_allclose(a1[3], [-AW, 0, DW], atol=1e-12)
    np.testing.assert_allclose(a2[3], [AW, 0, DW], atol=1e-12)


def test_coupling_and_limits(scene):
    hand = scene.hand
    u = np.array([0.3, 0.9, 1.2, 2.4])
    qj = hand.joint_positions(u)
    names = hand.joint_names
    assert qj[names.index("f1_spread_joint")] == qj[names.index("f2_spread_joint")] == 0.3
    for k in (1, 2, 3):
        assert qj[names.index(f"f{k}_proximal_joint")] == pytest.approx(u[k])
        assert qj[names.index(f"f{k}_distal_joint")] == pytest.approx(u[k] / 3)
    # The 140 deg proximal limit keeps the coupled distal joint inside its 48 deg stop.
    top = hand.joint_positions(hand.u_upper)
    assert top[names.index("f1_distal_joint")] == pytest.approx(math.radians(140) / 3)
    assert math.radians(140) / 3 < math.radians(48)
    np.testing.assert_allclose(hand.u_upper, np.radians([180, 140, 140, 140]))
    np.testing.assert_allclose(hand.clamp_u([-1, 5, 0.2, 3]), [0, math.radians(140), 0.2, math.radians(140)])
    # q_from clamps, pose_u_from inverts.
    X = RigidTransform(RotationMatrix.MakeZRotation(0.4), [0.1, -0.2, 0.3])
    q = scene.q_from(X, [4.0, -1.0, 1.0, 0.5])
    X2, u2 = scene.pose_u_from(q)
    np.testing.assert_allclose(u2, [math.pi, 0, 1.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(X2.GetAsMatrix4(), X.GetAsMatrix4(), atol=1e-12)
    # The plant's own joint limits are the manual's ranges.
    plant = scene.plant
    lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    for name, top_deg in (("f1_spread_joint", 180), ("f3_proximal_joint", 140), ("f2_distal_joint", 48)):
        j = plant.GetJointByName(name)
        assert lo[j.position_start()] == 0 and hi[j.position_start()] == pytest.approx(math.radians(top_deg))


def _exp(w):
    th = np.linalg.norm(w)
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    return np.eye(3) + (np.sin(th) / th) * K + ((1 - np.cos(th)) / th**2) * K @ K if th > 0 else np.eye(3)


def _perturbed(X, u, dp, h):
    R = _exp(dp[:3] * h) @ X.rotation().matrix()
    return RigidTransform(RotationMatrix(R), X.translation() + dp[3:6] * h), u + dp[6:] * h


def test_control_curve_jacobians_match_finite_differences(scene):
    rng = np.random.default_rng(3)
    hand = scene.hand
    h = 1e-6
    for _ in range(10):
        X, u = random_config(rng, hand)
        u = np.clip(u, hand.u_lower + 1e-3, hand.u_upper - 1e-3)
        scene.set_configuration(X, u)
        Js = scene.control_curve_jacobians()
        for i in range(hand.n_tangent):
            e = np.zeros(hand.n_tangent)
            e[i] = 1.0
            scene.set_configuration(*_perturbed(X, u, e, h))
            cp = scene.control_curves()
            scene.set_configuration(*_perturbed(X, u, e, -h))
            cm = scene.control_curves()
            for J, a, b in zip(Js, cp, cm):
                np.testing.assert_allclose(J[:, :, i], (a - b) / (2 * h), atol=1e-7)


def test_point_and_palm_centre_jacobian(scene):
    X = RigidTransform(RotationMatrix.MakeXRotation(0.7), [0.2, 0.1, -0.3])
    u = np.array([0.2, 0.4, 0.6, 0.8])
    scene.set_configuration(X, u)
    c, J = scene.palm_centre_jacobian()
    np.testing.assert_allclose(c, X @ np.array([0, 0, DW]), atol=1e-12)
    np.testing.assert_allclose(scene.approach_axis(), X.rotation().matrix()[:, 2], atol=1e-12)
    dp = np.random.default_rng(0).normal(size=10)
    h = 1e-6
    scene.set_configuration(*_perturbed(X, u, dp, h))
    cp = scene.palm_centre()
    scene.set_configuration(*_perturbed(X, u, dp, -h))
    cm = scene.palm_centre()
    np.testing.assert_allclose(J @ dp, (cp - cm) / (2 * h), atol=1e-7)
    assert np.all(J[:, 6:] == 0)  # the palm centre does not move with the fingers


def test_integrate_steps_and_clamps(scene):
    X = RigidTransform([0.0, 0.0, 0.1])
    u = np.array([0.1, 0.1, 0.1, 2.4])
    dp = np.array([0, 0, 0.5, 0.1, 0, 0, -1.0, 0.2, 0.0, 1.0])
    X2, u2 = scene.integrate(X, u, dp, 0.5)
    np.testing.assert_allclose(X2.translation(), [0.05, 0, 0.1], atol=1e-12)
    np.testing.assert_allclose(
        X2.rotation().matrix(), RotationMatrix.MakeZRotation(0.25).matrix(), atol=1e-12
    )
    np.testing.assert_allclose(u2, [0.0, 0.2, 0.1, math.radians(140)], atol=1e-12)
    with pytest.raises(ParameterError, match=r"tangent step must be a finite \(10,\) array"):
        scene.integrate(X, u, np.zeros(9), 0.1)


def test_pose_formats_and_errors(scene):
    X = RigidTransform(RotationMatrix.MakeYRotation(0.3), [1, 2, 3])
    lst = pose_to_list(X)
    np.testing.assert_allclose(as_pose(lst).GetAsMatrix4(), X.GetAsMatrix4(), atol=1e-12)
    np.testing.assert_allclose(as_pose(X.GetAsMatrix4()).GetAsMatrix4(), X.GetAsMatrix4(), atol=1e-12)
    with pytest.raises(
        ParameterError,
        match=r"pose must be a RigidTransform, a \(4,4\) matrix or "
        r"\[x, y, z, qw, qx, qy, qz\]; got shape \(6,\)",
    ):
        scene.set_configuration(np.zeros(6), np.zeros(4))
    with pytest.raises(ParameterError, match="pose quaternion has zero norm"):
        scene.set_configuration([0, 0, 0, 0, 0, 0, 0], np.zeros(4))
    with pytest.raises(ParameterError, match="pose contains non-finite values"):
        scene.set_configuration([0, 0, np.nan, 1, 0, 0, 0], np.zeros(4))
    with pytest.raises(ParameterError, match=r"hand 'barrett' expects u of shape \(4,\), got \(3,\)"):
        scene.set_configuration(X, np.zeros(3))
    with pytest.raises(ParameterError, match=r"q must have shape \(15,\), got \(3,\)"):
        scene.pose_u_from(np.zeros(3))


# ----------------------------------------------------------------------------- closing fingers
def _rz(s):
    c, n = math.cos(s), math.sin(s)
    return np.array([[c, -n, 0.0], [n, c, 0.0], [0.0, 0.0, 1.0]])


def _plane_normal(points):
    """Unit normal of the best-fit plane of points (m,3) and the residual spread (m) off it."""
    c = points - points.mean(axis=0)
    _, sv, vt = np.linalg.svd(c)
    return vt[2], sv[2], sv[1]


def test_closing_description():
    hand = get_hand("barrett")
    assert hand.closing_u == (1, 2, 3)
    np.testing.assert_allclose(hand.closing_plane_normal_P, [1.0, 0.0, 0.0])
    d = hand.to_dict()
    assert d["closing_u"] == [1, 2, 3] and d["closing_plane_normal_P"] == [1.0, 0.0, 0.0]
    # Defaults for a simpler hand: every u closes; the normal is normalised.
    import dataclasses

    other = dataclasses.replace(
        hand,
        name="other",
        closing_u=None,
        closing_signs=None,
        closing_plane_normal_P=np.array([0.0, 2.0, 0.0]),
    )
    assert other.closing_u == (0, 1, 2, 3)
    np.testing.assert_allclose(other.closing_plane_normal_P, [0.0, 1.0, 0.0])
    with pytest.raises(
        ParameterError,
        match=r"hand 'bad': closing_u must be distinct indices into u \(0\.\.3\), got \(1, 4\)",
    ):
        dataclasses.replace(hand, name="bad", closing_u=(1, 4))
    with pytest.raises(ParameterError, match="hand 'bad': closing_plane_normal_P must be a non-zero finite"):
        dataclasses.replace(hand, name="bad", closing_plane_normal_P=np.zeros(3))
    assert other.closing_signs == (1.0, 1.0, 1.0, 1.0)  # default: every closing coordinate closes upwards
    with pytest.raises(
        ParameterError, match=r"hand 'bad': closing_signs must hold \+1 or -1 for each of the 4 "
    ):
        dataclasses.replace(hand, name="bad", closing_u=None, closing_signs=(1.0, 1.0, 1.0))


# Points of finger k (tip, distal, proximal joint origins) in the stacked curves alpha_1, alpha_2.
_FINGER_ROWS = {1: (0, [0, 1, 2]), 2: (1, [0, 1, 2]), 3: (0, [7, 6, 5])}


@pytest.mark.parametrize("spread", [0.0, 0.6])
def test_fingers_close_in_planes_normal_to_closing_normal(scene, spread):
    """Sweeping u_k (k in closing_u) moves finger k's tip in a plane; at spread 0 its normal is
    closing_plane_normal_P (all fingers); a spread s turns F1/F2's planes about the palm z axis
    by r_k s (D-H r = -1, +1) and leaves F3's. Checked on the Drake model and on the D-H table."""
    hand = scene.hand
    rng = np.random.default_rng(12)
    n_P = hand.closing_plane_normal_P
    r = {1: -1.0, 2: 1.0, 3: 0.0}
    for k in hand.closing_u:
        X, u = random_config(rng, hand)
        u[0] = spread
        sweep = np.linspace(hand.u_lower[k], hand.u_upper[k], 15)
        model_pts, dh_pts = [], []
        for v in sweep:
            uu = u.copy()
            uu[k] = v
            scene.set_configuration(X, uu)
            c, rows = _FINGER_ROWS[k]
            P_W = scene.control_curves()[c][rows]
            model_pts.append((P_W - X.translation()) @ X.rotation().matrix())  # palm frame
            dh_pts.append(finger_origins(k, spread, v)[[3, 2, 1]])  # tip, distal, proximal
        want = _rz(r[k] * spread) @ n_P
        for pts in (np.array(model_pts), np.array(dh_pts)):
            tips = pts[:, 0]
            normal, off_plane, in_plane = _plane_normal(tips)
            assert off_plane < 1e-10 and in_plane > 0.05  # a genuine planar arc, ~10 cm
            assert abs(abs(normal @ want) - 1.0) < 1e-10
            # every joint origin of the finger stays in that same plane x' = const
            assert np.ptp(pts.reshape(-1, 3) @ want) < 1e-10


def test_non_closing_u_does_not_move_thumb(scene):
    hand = scene.hand
    assert 0 not in hand.closing_u
    X, u = random_config(np.random.default_rng(4), hand)
    scene.set_configuration(X, u)
    a = scene.control_curves()
    u2 = u.copy()
    u2[0] = (u[0] + 1.0) % hand.u_upper[0]
    scene.set_configuration(X, u2)
    b = scene.control_curves()
    np.testing.assert_allclose(a[0][4:], b[0][4:], atol=1e-12)  # F3 (thumb) unchanged
    assert np.abs(a[0][:3] - b[0][:3]).max() > 0.01  # F1 moved


def test_integrate_q_equals_pose_round_trip(scene):
    rng = np.random.default_rng(21)
    hand = scene.hand
    for _ in range(50):
        X, u = random_config(rng, hand)
        q = scene.q_from(X, u)
        dp = rng.normal(size=hand.n_tangent) * 3.0
        dt = float(rng.uniform(0.001, 0.5))
        q_new = scene.integrate_q(q, dp, dt)
        q_ref = scene.q_from(*scene.integrate(*scene.pose_u_from(q), dp, dt))
        np.testing.assert_allclose(q_new, q_ref, atol=1e-14)
        assert q_new[0] >= 0 and abs(np.linalg.norm(q_new[:4]) - 1) < 1e-15
        # Against an independent rotation-matrix exponential (world-frame angular velocity).
        X_new, _ = scene.pose_u_from(q_new)
        R_want = _exp(dp[:3] * dt) @ X.rotation().matrix()
        np.testing.assert_allclose(X_new.rotation().matrix(), R_want, atol=1e-13)
        np.testing.assert_allclose(X_new.translation(), X.translation() + dp[3:6] * dt, atol=1e-15)
        _, u_new = scene.pose_u_from(q_new)
        np.testing.assert_allclose(u_new, np.clip(u + dp[6:] * dt, hand.u_lower, hand.u_upper), atol=1e-14)
    with pytest.raises(ParameterError, match=r"tangent step must be a finite \(10,\) array"):
        scene.integrate_q(q, np.full(10, np.nan), 0.1)
    with pytest.raises(ParameterError, match="q holds a zero or non-finite palm quaternion"):
        scene.integrate_q(np.zeros(15), np.zeros(10), 0.1)


def test_hand_scale_and_start_fields():
    """The Barrett's loop-size bounds, start and auto-grasp parameters, and their checks."""
    import dataclasses

    hand = get_hand("barrett")
    assert hand.min_loop_diameter == 0.03 and hand.start_distance == 0.5 and hand.start_axis == "V1"
    assert hand.pregrasp_standoffs == (0.15, 0.12, 0.18, 0.20) and hand.closing_step == 0.05
    assert hand.closing_signs == (1.0, 1.0, 1.0)
    assert [hand.closed_limit(k) for k in hand.closing_u] == list(hand.u_upper[1:])
    flipped = dataclasses.replace(hand, name="flipped", closing_signs=(1, -1, 1))
    assert flipped.closed_limit(2) == hand.u_lower[2] and flipped.closed_limit(1) == hand.u_upper[1]
    bad = {
        "closing_signs": (1, 1),
        "start_axis": "V3",
        "start_distance": 0.0,
        "closing_step": -1.0,
        "max_loop_diameter": 0.01,
        "pregrasp_standoffs": (),
    }
    for key, value in bad.items():
        with pytest.raises(ParameterError, match=rf"^hand 'bad': {key} "):
            dataclasses.replace(hand, name="bad", **{key: value})
    fields = {f.name: f for f in dataclasses.fields(hand)}
    for key in ("closing_step", "pregrasp_standoffs"):
        assert fields[key].kw_only and fields[key].default is dataclasses.MISSING  # every hand states it


def test_max_loop_diameter_is_the_fingertip_span(scene):
    """max_loop_diameter is the widest fingertip-to-fingertip distance of the model's forward
    kinematics over the spread (fingers flat, and slightly flexed), within 5 mm."""
    import itertools

    hand = scene.hand
    ctx = scene.plant.CreateDefaultContext()
    widest = 0.0
    for spread, flex in itertools.product(np.linspace(0.0, np.pi, 13), (0.0, 0.2)):
        scene.plant.SetPositions(ctx, scene.q_from(RigidTransform(), np.array([spread, flex, flex, flex])))
        tips = [scene.plant.GetFrameByName(f"f{k}_tip").CalcPoseInWorld(ctx).translation() for k in (1, 2, 3)]
        widest = max(widest, max(np.linalg.norm(a - b) for a, b in itertools.combinations(tips, 2)))
    assert abs(widest - hand.max_loop_diameter) < 0.005


def test_loop_size_filter_comes_from_the_hand(tmp_path):
    """The topology layer takes a number (default 0: every loop); the command line passes the
    hand's min_loop_diameter: the 40 % cup's 15 mm handle is rejected for the Barrett hand."""
    import json
    import subprocess
    import sys

    from topo_drake.io import load_points
    from topo_drake.topology import find_loops

    cloud = load_points("cup", scale=0.4, points=1000, noise=0.0, seed=0)
    loops = find_loops(cloud.points, seed=0).loops
    assert loops and all(lp.graspable for lp in loops)
    out = tmp_path / "loops.json"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "topo_drake.cli",
            "loops",
            "cup",
            "--scale",
            "0.4",
            "--points",
            "1000",
            "--noise",
            "0",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    got = json.loads(out.read_text())["loops"]
    assert [lp["min_inner_diameter"] for lp in got] == pytest.approx([lp.min_inner_diameter for lp in loops])
    assert not any(lp["graspable"] for lp in got)
    assert all(lp["reason"].endswith("< hand minimum 30 mm") for lp in got)
