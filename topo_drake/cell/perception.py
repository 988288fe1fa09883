"""What the camera sees: depth images -> the object's points in the world frame.

Per camera: the station renders a depth image (``RgbdSensor``, ``RenderEngineVtk``); each
pixel with a finite depth d at (u, v) becomes the camera-frame point
((u - c_x) d / f_x, (v - c_y) d / f_y, d) (the camera's intrinsics), then the world point
X_WC p_C. Views are fused by concatenation. The points are cropped to the workspace box, the
table plane is found with open3d's RANSAC ``segment_plane`` and removed (its inliers and every
point within ``above_plane`` of it or below it), then open3d's statistical outlier removal
cleans the rest. No mesh is sampled anywhere in this path.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from topo_drake.errors import PointCloudError


@dataclass
class Perceived:
    """The perception result.

    points: (N,3) object points, world frame (m), after every step; views: the cameras used;
    counts: points left after each step; plane: (4,) table plane [a, b, c, d] with
    a x + b y + c z + d = 0 (unit normal pointing up); seconds: per step.
    """

    points: np.ndarray
    views: list[str]
    counts: dict = field(default_factory=dict)
    plane: np.ndarray = field(default_factory=lambda: np.zeros(4))
    seconds: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "points": int(len(self.points)),
            "views": list(self.views),
            "counts": dict(self.counts),
            "plane": [float(x) for x in self.plane],
            "seconds": dict(self.seconds),
        }


def camera_pose(config):
    """X_WC of a CameraConfig's depth sensor (its X_PB in the world, then X_BD)."""
    return config.X_PB.GetDeterministicValue() @ config.X_BD.GetDeterministicValue()


def depth_to_points(depth: np.ndarray, intrinsics, X_WC) -> np.ndarray:
    """World points (N,3) of the finite pixels of a depth image (H,W) in metres.

    intrinsics: Drake CameraInfo (focal_x, focal_y, center_x, center_y, in pixels); X_WC the
    camera pose (z forward, x right, y down, Drake's camera frame convention).
    """
    d = np.asarray(depth, np.float64).reshape(intrinsics.height(), intrinsics.width())
    v, u = np.nonzero(np.isfinite(d) & (d > 0))
    z = d[v, u]
    p_C = np.column_stack(
        [
            (u - intrinsics.center_x()) * z / intrinsics.focal_x(),
            (v - intrinsics.center_y()) * z / intrinsics.focal_y(),
            z,
        ]
    )
    M = X_WC.GetAsMatrix34()
    return p_C @ M[:, :3].T + M[:, 3]


def render_views(station, context, views: int) -> list:
    """The depth images of the first ``views`` cameras of a built station, with their
    intrinsics and poses (``see_through.DepthView``)."""
    from topo_drake.cell.see_through import DepthView

    out = []
    for config in station.cameras[:views]:
        sensor = station.diagram.GetSubsystemByName(f"rgbd_sensor_{config.name}")
        image = sensor.GetOutputPort("depth_image_32f").Eval(sensor.GetMyContextFromRoot(context))
        _, depth_camera = config.MakeCameras()
        intr = depth_camera.core().intrinsics()
        depth = np.array(image.data, np.float64).reshape(intr.height(), intr.width())
        out.append(
            DepthView(
                config.name,
                depth,
                intr.focal_x(),
                intr.focal_y(),
                intr.center_x(),
                intr.center_y(),
                camera_pose(config).GetAsMatrix4(),
            )
        )
    return out


def view_points(view) -> np.ndarray:
    """World points (N,3) of a ``DepthView``'s finite pixels (``depth_to_points``)."""
    from pydrake.math import RigidTransform
    from pydrake.systems.sensors import CameraInfo

    h, w = view.depth.shape
    info = CameraInfo(w, h, view.fx, view.fy, view.cx, view.cy)
    return depth_to_points(view.depth, info, RigidTransform(view.X_WC))


def render_points(station, context, views: int) -> tuple[np.ndarray, list[str]]:
    """Fused world points (N,3) of the first ``views`` cameras of a built station, and their names."""
    rendered = render_views(station, context, views)
    return np.vstack([view_points(v) for v in rendered]), [v.name for v in rendered]


def segment_object(points, settings, seed: int = 0) -> Perceived:
    """Crop, table-plane removal (RANSAC) and outlier removal of world points (N,3).

    Raises PointCloudError when nothing is left above the table.
    """
    import open3d as o3d

    seconds, counts = {}, {"camera": int(len(points))}
    t0 = time.perf_counter()
    lo, hi = np.asarray(settings.crop_lo), np.asarray(settings.crop_hi)
    P = np.asarray(points, float)
    P = P[np.all((P >= lo) & (P <= hi), axis=1)]
    counts["cropped"] = int(len(P))
    if len(P) < 10:
        raise PointCloudError("the camera sees nothing in the workspace box")
    o3d.utility.random.seed(int(seed))
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))
    plane, inliers = pcd.segment_plane(settings.plane_distance, 3, settings.plane_iterations)
    plane = np.asarray(plane, float)
    plane = plane / np.linalg.norm(plane[:3])
    if plane[2] < 0:
        plane = -plane
    keep = np.ones(len(P), bool)
    keep[np.asarray(inliers, int)] = False
    height = P @ plane[:3] + plane[3]
    keep &= height > settings.above_plane
    P = P[keep]
    counts["above_table"] = int(len(P))
    seconds["plane"] = time.perf_counter() - t0
    if len(P) < 50:
        raise PointCloudError(f"only {len(P)} points above the table: the camera does not see the object")
    t0 = time.perf_counter()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))
    _, idx = pcd.remove_statistical_outlier(settings.outlier_neighbours, settings.outlier_std)
    P = P[np.asarray(idx, int)]
    counts["inliers"] = int(len(P))
    seconds["outliers"] = time.perf_counter() - t0
    return Perceived(P, [], counts, plane, seconds)


def perceive(station, context, settings, views: int, seed: int = 0):
    """The pick's perception on a built station: the depth views of its first ``views``
    cameras (``render_views``), the segmented object (``segment_object``, fused over the
    views) and the seeded subset of ``settings.points`` points the loops stage gets.

    Returns (views, perceived, points (n,3) world m). Raises PointCloudError as
    ``segment_object``.
    """
    rendered = render_views(station, context, int(views))
    seen = segment_object(np.vstack([view_points(v) for v in rendered]), settings, seed)
    seen.views = [v.name for v in rendered]
    return rendered, seen, subsample(seen.points, settings.points, seed)


def subsample(points, n: int, seed: int) -> np.ndarray:
    """A seeded random subset of n points (all when fewer), kept in their original order."""
    if len(points) <= n:
        return np.asarray(points)
    idx = np.sort(np.random.default_rng(seed).choice(len(points), n, replace=False))
    return np.asarray(points)[idx]
