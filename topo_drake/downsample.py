"""Large clouds: a voxel grid (open3d) reduces clouds above ``DOWNSAMPLE_ABOVE`` points.

The topology stage needs about 5.4 kB per point (``topo_drake.memory``) and minutes of CPU
time at 10^6 points, while the loops a hand can grasp need far fewer points: a hole of the
hand's smallest graspable inner diameter d_min is resolved by points a quarter of d_min
apart, and points closer than the sensor noise sigma add no information. The voxel edge is
therefore

    spacing = max(2 sigma, d_min / 4)

(Barrett: d_min = 30 mm, so 7.5 mm up to sigma = 3.75 mm). A finer grid is worse, not
better: voxel centroids of a noise-free surface lie on a near-regular lattice whose surface
classes (a torus tube's meridian) outlive the holes in the edge-length filtration; at 3 mm
the noise-free double torus gives b1 = 4 (its surface) instead of 2, at 7.5 mm it gives 2,
like the 2,100 random samples of the paper's setting. The spacing is grown
by sqrt(count / DOWNSAMPLE_ABOVE) until at most ``DOWNSAMPLE_ABOVE`` voxels remain. Each voxel
keeps the centroid of its points (open3d's ``voxel_down_sample``), which also averages the
noise. ``benchmarks/large_clouds.py`` checks that the loops of 10^6-point clouds reduced
this way equal those of the full clouds.
"""

from __future__ import annotations

import numpy as np

DOWNSAMPLE_ABOVE = 200_000


def voxel_spacing(noise: float, min_loop_diameter: float) -> float:
    """Voxel edge (m) from the noise sigma (m) and the smallest graspable inner diameter (m)."""
    return max(2.0 * float(noise), float(min_loop_diameter) / 4.0, 1e-4)


def voxel_downsample(points: np.ndarray, spacing: float, limit: int = DOWNSAMPLE_ABOVE):
    """Centroids of the occupied voxels of edge ``spacing`` (m) of ``points`` (N, 3) metres.

    Returns:
        (points (M, 3) float64 with M <= limit, the spacing used in metres).
    """
    import open3d as o3d  # heavy: only for large clouds

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))
    while True:
        out = np.asarray(pcd.voxel_down_sample(spacing).points, dtype=np.float64)
        if len(out) <= limit:
            return out, spacing
        spacing *= max(1.05, float(np.sqrt(len(out) / limit)))
