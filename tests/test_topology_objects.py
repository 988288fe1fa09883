"""Loops of the built-in objects are exactly their holes: counts and threading.

A loop is a hole's loop when its linking number with the hole's threading curve
(``topo_drake.holes``, a rectangle through the opening closing far outside) is +-1, from the
Gauss linking integral checked by a crossing count. Each run's cloud is turned by a random
rotation; the loops are turned back before the test. The full sweep (every density from
1,000 to 50,000 points, sigma 0.5 / 1.5 / 3 mm) is ``benchmarks/loops_sweep.py``; here a fast
subset: 2100 points at sigma 3 mm (the paper's setting) and the real-size targets.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from topo_drake.holes import hole_curves, threaded_holes
from topo_drake.io import sample_surface
from topo_drake.objects import get_mesh
from topo_drake.topology import find_loops

EXPECTED = {
    "torus": 1,
    "double_torus": 2,
    "cup": 1,
    "scissors": 2,
    "chair": 7,
    "toy": 1,
    "sphere": 0,
    "box": 0,
}
SEEDS = range(4)


def _cloud(name, seed, n=2100, sigma=0.003, **params):
    rng = np.random.default_rng(seed)
    p = sample_surface(get_mesh(name, **params), n, rng)
    p = p + rng.normal(0.0, sigma, p.shape)
    R = Rotation.random(random_state=1000 + seed).as_matrix()
    return p @ R.T, R


def _assert_exactly_the_holes(res, R, name, **params):
    curves = hole_curves(name, **params)
    assert len(res.loops) == len(curves), (len(res.loops), res.regime, res.epsilon, res.scale)
    hits = [threaded_holes(lp.vertices @ R, curves) for lp in res.loops]
    assert all(len(h) == 1 for h in hits), hits  # each loop threads exactly one hole
    assert sorted(h[0] for h in hits) == list(range(len(curves))), hits  # each hole by one loop


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", list(EXPECTED))
def test_loops_are_the_holes_auto(name, seed):
    p, R = _cloud(name, seed)
    res = find_loops(p)
    assert len(res.loops) == res.scale.b1 == EXPECTED[name] <= res.betti[1]
    assert res.regime == "solid"
    _assert_exactly_the_holes(res, R, name)


@pytest.mark.parametrize("scale", [0.6, 1.4])
def test_cup_scales(scale):
    p, R = _cloud("cup", 0, sigma=0.0015, scale=scale)
    _assert_exactly_the_holes(find_loops(p), R, "cup", scale=scale)


@pytest.mark.parametrize("n", [2100, 4000, 8000, 16000])
def test_ycb_mug_real_size_gives_its_handle_at_sigma_1p5_mm(n):
    # the surface regime of this mug (hole + handle meridian) spans the densities where
    # the previous edge limit reported two loops for half of the clouds
    for seed in range(2):
        p, R = _cloud("ycb_mug", seed, n=n, sigma=0.0015)
        res = find_loops(p)
        _assert_exactly_the_holes(res, R, "ycb_mug")
        assert res.regime == "solid"
        if n >= 4000:  # dense enough for the handle's hollow shell: its meridian is set aside
            assert res.scale.surface_classes >= 1


def test_ycb_scissors_real_size_two_rings_in_9_of_10_seeds():
    good = 0
    for seed in range(10):
        p, R = _cloud("ycb_scissors", seed, n=4000, sigma=0.0005)
        try:
            _assert_exactly_the_holes(find_loops(p), R, "ycb_scissors")
            good += 1
        except AssertionError:
            pass
    assert good >= 9


@pytest.mark.parametrize("name", ["sphere", "box"])
@pytest.mark.parametrize("n,sigma", [(1000, 0.003), (16000, 0.0005)])
def test_genus_zero_gives_no_loop(name, n, sigma):
    p, _ = _cloud(name, 0, n=n, sigma=sigma)
    res = find_loops(p)
    assert res.loops == [] and res.regime == "solid"


def test_too_sparse_chair_says_there_is_no_solid_regime():
    p, _ = _cloud("chair", 0, n=1000, sigma=0.0015)
    res = find_loops(p)
    assert res.loops == [] and res.regime == "none"
    (line,) = [s for s in res.summary_lines() if s.startswith("no solid regime")]
    assert "more points" in line and "--scale" in line and "--epsilon" in line


@pytest.mark.parametrize("name,expected", [("torus", 1), ("double_torus", 2), ("scissors", 2), ("toy", 1)])
def test_fixed_paper_edge_limit(name, expected):
    p, _ = _cloud(name, 0)
    assert len(find_loops(p, epsilon=0.04).loops) == expected
