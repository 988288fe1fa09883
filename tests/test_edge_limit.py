"""The solid regime of the automatic edge limit, against independent computations.

* ``outside_levels`` (a walk down the dual spanning tree) against scipy's connected
  components of the complement of the complex at several limits.
* On a densely sampled torus, a fixed limit in the thickened-surface regime has two loops:
  the hole (linking its threading curve) and the tube's meridian (linking the tube's core
  circle, not the threading curve); the class that dies inside a void is that meridian;
  the automatic limit lies in the solid regime with the hole alone.
* The threading-curve oracle: its crossing count agrees with the Gauss linking integral.
* The command line reports the regime and b2, and says so in one line when there is no
  solid regime.
"""

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from topo_drake.holes import crossing_number, hole_curves, linking_numbers
from topo_drake.invariants import gauss_linking
from topo_drake.io import sample_surface
from topo_drake.objects import get_mesh
from topo_drake.objects.shapes import TORUS
from topo_drake.topology import DelaunayFiltration, betti_curve, find_loops, h1_persistence
from topo_drake.topology.edge_limit import class_plateaus, outside_levels, surface_classes


def _torus(n=8000, sigma=0.0005, seed=0):
    rng = np.random.default_rng(seed)
    p = sample_surface(get_mesh("torus"), n, rng)
    return p + rng.normal(0.0, sigma, p.shape)


def _core_circle(k=128):
    t = np.linspace(0.0, 2 * np.pi, k, endpoint=False) + 0.01
    return TORUS["major"] * np.c_[np.cos(t), np.sin(t), np.zeros(k)]


@pytest.fixture(scope="module")
def torus_filtration():
    return DelaunayFiltration(_torus())


def test_outside_levels_match_the_components_of_the_complement(torus_filtration):
    f = torus_filtration
    level = outside_levels(f)
    t = len(f.tetrahedra)
    tt = f.triangle_tets
    for L in np.quantile(f.triangle_value, [0.5, 0.9, 0.97, 0.99, 0.995]):
        keep = f.triangle_value > L  # the complement: simplices above the limit, plus the outside
        u, v = tt[keep, 0], np.where(tt[keep, 1] < 0, t, tt[keep, 1])
        g = coo_matrix((np.ones(len(u)), (u, v)), shape=(t + 1, t + 1))
        _, lab = connected_components(g, directed=False)
        free = f.tetrahedron_value > L
        outside = lab[:t] == lab[t]
        assert np.array_equal(outside[free], level[:t][free] > L)


def test_a_limit_in_the_surface_regime_has_the_meridian_and_the_auto_limit_does_not(torus_filtration):
    f = torus_filtration
    pers = h1_persistence(f)
    surf = surface_classes(f)
    long = pers.deaths > 1.5 * pers.births
    assert np.count_nonzero(surf & long) == 1  # the tube's meridian
    (m,) = np.flatnonzero(surf & long)
    hole = np.argmax(np.where(~surf, pers.deaths / pers.births, 0.0))
    assert pers.deaths[m] < pers.deaths[hole]  # the tube fills before the hole
    # a limit where exactly the hole and the meridian are alive
    grid = np.geomspace(pers.births[m] * 1.01, pers.deaths[m] * 0.99, 60)
    b1 = betti_curve(f, grid).b1
    L = float(grid[np.flatnonzero(b1 == 2)[len(np.flatnonzero(b1 == 2)) // 2]])
    p = f.points
    res = find_loops(p, epsilon=L)
    assert res.regime == "surface" and len(res.loops) == 2
    assert any("surface regime" in line for line in res.summary_lines())
    hole_curve = hole_curves("torus")
    hole_lk = [abs(linking_numbers(lp.vertices, hole_curve)[0]) for lp in res.loops]
    core_lk = [abs(round(gauss_linking(_core_circle(), lp.vertices, True, True))) for lp in res.loops]
    assert sorted(zip(hole_lk, core_lk)) == [(0, 1), (1, 0)]  # the meridian links the core only
    auto = find_loops(p)
    assert auto.regime == "solid" and len(auto.loops) == 1 and auto.scale.surface_classes >= 1
    assert abs(linking_numbers(auto.loops[0].vertices, hole_curve)[0]) == 1
    assert class_plateaus(f).surface_alive(auto.epsilon) == 0


def test_crossing_count_agrees_with_gauss_linking():
    rng = np.random.default_rng(3)
    rect = hole_curves("torus")[0]
    seen = set()
    for _ in range(60):
        k = int(rng.integers(5, 40))
        centre = rng.normal(0.0, 0.05, 3)
        loop = centre + rng.normal(0.0, 0.08, (k, 3))
        lk = round(gauss_linking(rect, loop, True, True))
        assert lk == crossing_number(loop, rect)
        seen.add(lk)
    assert len(seen) >= 2  # linked and unlinked cases both occur
    t = np.linspace(0.0, 4 * np.pi, 200, endpoint=False) + 0.01  # a loop through the disk twice
    twice = np.c_[0.05 * np.cos(t) * (1 + 0.2 * (t > 2 * np.pi)), 0.05 * np.sin(t), 0.001 * t]
    assert abs(linking_numbers(twice, [rect])[0]) == 2


@pytest.mark.parametrize(
    "name", ["torus", "double_torus", "cup", "chair", "scissors", "toy", "ycb_mug", "ycb_scissors"]
)
def test_threading_curves_stay_clear_of_the_object(name):
    import trimesh

    from topo_drake.objects import OBJECTS

    mesh = get_mesh(name)
    curves = hole_curves(name)
    assert len(curves) == OBJECTS[name].expected_b1
    for c in curves:
        closed = np.vstack([c, c[:1]])
        pts = np.concatenate([np.linspace(closed[i], closed[i + 1], 200) for i in range(4)])
        _, d, _ = trimesh.proximity.closest_point(mesh, pts)
        assert d.min() > 0.008


def test_cli_reports_the_regime_and_says_when_there_is_none(tmp_path):
    path = tmp_path / "l.json"
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "topo_drake.cli",
            "loops",
            "chair",
            "--points",
            "1000",
            "--noise",
            "0.0015",
            "--json",
            str(path),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    lines = [s for s in out.stdout.splitlines() if "no solid regime" in s]
    assert len(lines) == 1 and "more points" in lines[0]
    data = json.loads(path.read_text())
    assert data["regime"] == "none" and data["loops"] == [] and data["b2"] == data["betti"][2]
