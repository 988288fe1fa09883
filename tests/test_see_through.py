"""The see-through test of loops (topo_drake.cell.see_through) on depth images computed by
hand: a camera 1 m above the table looking straight down at height fields whose answers are
known (a washer's hole shows the table; a cup's rim shows its own bottom)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from topo_drake.cell.see_through import (
    DISC_FILL,
    MIN_THROUGH,
    DepthView,
    disc_samples,
    mark_seen_through,
    see_through,
)

W = H = 160
F = 200.0  # focal length (pixels): the image spans 0.8 m x 0.8 m of the table
CAMERA_HEIGHT = 1.0


def _camera() -> np.ndarray:
    """X_WC of a camera at (0, 0, 1) looking down -z (its x along world x, y along -y)."""
    X = np.eye(4)
    X[:3, :3] = np.diag([1.0, -1.0, -1.0])
    X[2, 3] = CAMERA_HEIGHT
    return X


def _view(height) -> tuple[DepthView, np.ndarray]:
    """The depth view of a height field ``height(x, y)`` (m above the table; the table at 0)
    and the object's points (everything above 5 mm)."""
    v, u = np.mgrid[0:H, 0:W]
    # where each pixel's ray meets the plane of the surface below it: for a flat-topped field
    # the ray through (u, v) at depth d hits (x, y) = ((u - c) d / F, -(v - c) d / F)
    c = (W - 1) / 2
    depth = np.full((H, W), CAMERA_HEIGHT)
    for _ in range(6):  # fixed point: the height under the ray at its current depth
        x, y = (u - c) * depth / F, -(v - c) * depth / F
        depth = CAMERA_HEIGHT - height(x, y)
    view = DepthView("top", depth, F, F, c, c, _camera())
    x, y = (u - c) * depth / F, -(v - c) * depth / F
    z = CAMERA_HEIGHT - depth
    pts = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    return view, pts[pts[:, 2] > 0.005]


def _ring(radius: float, z: float, n: int = 24) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([radius * np.cos(t), radius * np.sin(t), np.full(n, z)])


def washer(x, y):
    """A washer 10 cm high, hole radius 4 cm, outer radius 8 cm: its hole shows the table."""
    r = np.hypot(x, y)
    return np.where((r > 0.04) & (r < 0.08), 0.10, 0.0)


def cup(x, y):
    """A cup 10 cm high: wall between radius 4 and 4.6 cm, bottom 1 cm thick inside."""
    r = np.hypot(x, y)
    return np.where(r < 0.04, 0.01, np.where(r < 0.046, 0.10, 0.0))


def test_disc_samples_stay_inside_the_loop_and_clear_of_it():
    ring = _ring(0.05, 0.1)
    s = disc_samples(ring)
    r = np.hypot(s[:, 0], s[:, 1])
    assert len(s) > 100
    assert r.max() <= DISC_FILL * 0.05 + 1e-12  # clear of the loop's own surface
    np.testing.assert_allclose(s[:, 2], 0.1)


def test_a_washer_hole_is_seen_through():
    view, pts = _view(washer)
    test = see_through(_ring(0.045, 0.10), [view], cKDTree(pts))
    assert test["hole"] is True
    assert test["views"][0]["share"] > 0.95 and test["views"][0]["blocked"] == 0


def test_a_cups_rim_is_blocked_by_its_bottom():
    view, pts = _view(cup)
    test = see_through(_ring(0.043, 0.10), [view], cKDTree(pts))
    assert test["hole"] is False
    assert test["views"][0]["share"] < 0.05 and test["views"][0]["blocked"] > 50


def test_a_view_that_cannot_judge_keeps_the_loop():
    """A plate 50 cm above the table hides the washer: every sample is behind it, no view
    judges the loop, and no evidence sets it aside."""
    view, pts = _view(lambda x, y: np.full_like(x, 0.5))
    test = see_through(_ring(0.045, 0.10), [view], cKDTree(pts))
    assert test["views"][0]["share"] is None and test["hole"] is None


def test_one_view_that_sees_through_is_enough():
    blocked, pts_b = _view(cup)
    through, pts_t = _view(washer)
    ring = _ring(0.043, 0.10)
    test = see_through(ring, [blocked, through], cKDTree(np.vstack([pts_b, pts_t])))
    shares = [v["share"] for v in test["views"]]
    assert shares[0] < MIN_THROUGH <= shares[1] and test["hole"] is True


def test_mark_seen_through_sets_the_rim_aside_with_its_reason():
    from topo_drake.topology.basis import Loop
    from topo_drake.topology.loops import LoopsResult

    view, pts = _view(cup)
    rim = Loop(_ring(0.043, 0.1), np.arange(24), 0.27)
    loops = LoopsResult(
        n_points=len(pts), epsilon=0.02, epsilon_mode="fixed", betti=(1, 1, 0), loops=[rim], seconds={}
    )
    marked, tests = mark_seen_through(loops, [view], pts)
    assert not marked.loops[0].graspable and "sees through" in marked.loops[0].reason
    assert rim.graspable  # the input is not modified
    assert tests[0]["hole"] is False


@pytest.mark.parametrize("angle", [0.0, 0.7, 2.1])
def test_the_verdict_is_invariant_under_turns_about_the_view_axis(angle):
    """Turning the scene and the camera together about the vertical leaves every verdict."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    for field, ring, expected in ((washer, _ring(0.045, 0.1), True), (cup, _ring(0.043, 0.1), False)):
        view, pts = _view(field)
        T = np.eye(4)
        T[:3, :3] = R
        turned = DepthView(view.name, view.depth, view.fx, view.fy, view.cx, view.cy, T @ view.X_WC)
        assert see_through(ring @ R.T, [turned], cKDTree(pts @ R.T))["hole"] is expected
