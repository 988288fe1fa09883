"""Loop counts on the built-in objects (issue 3): 2100 points, sigma 3 mm, 10 seeds, each
with a random rotation, default auto edge limit; every seed must give the expected count.

The YCB mug at real size is at the limit of what 2100 points resolve: its handle hole dies
(at 15-19.7 mm) only 5-40 % after the last sampling gap of the surface, so it is found on
a short plateau by the tunnel test (``topo_drake.topology.edge_limit.auto_edge_limit``, tier
"tunnel"); every other object has a stable plateau (or none, for the genus-0 controls).
"""

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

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
SEEDS = range(10)


def _cloud(name, seed, n=2100, sigma=0.003):
    p, _ = trimesh.sample.sample_surface(get_mesh(name), n, seed=seed)
    p = p + np.random.default_rng(seed).normal(0.0, sigma, p.shape)
    R = Rotation.random(random_state=1000 + seed).as_matrix()
    return p @ R.T, R


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", list(EXPECTED))
def test_loop_count_auto(name, seed):
    p, _ = _cloud(name, seed)
    res = find_loops(p)
    assert len(res.loops) == res.betti[1] == res.scale.b1 == EXPECTED[name], (res.epsilon, res.scale)
    assert res.scale.tier == ("none" if EXPECTED[name] == 0 else "stable")


@pytest.mark.parametrize("seed", SEEDS)
def test_ycb_mug_one_loop_around_the_handle(seed):
    p, R = _cloud("ycb_mug", seed)
    res = find_loops(p)
    assert len(res.loops) == res.betti[1] == 1, (res.epsilon, res.scale)
    c = res.loops[0].vertices.mean(axis=0) @ R  # back to the mug's own frame
    # the handle hole of 025_mug.obj is at x ~ 0.045-0.055, y ~ 0, z ~ 0.03-0.05
    assert c[0] > 0.04 and abs(c[1]) < 0.015 and 0.02 < c[2] < 0.06, c
    assert res.scale.tier == "tunnel"
    # the limit lies where the handle is the only class alive (persistence, independent of loops)
    assert res.persistence().alive(res.epsilon).sum() == 1


@pytest.mark.parametrize("name,expected", [("torus", 1), ("double_torus", 2), ("scissors", 2), ("toy", 1)])
def test_fixed_paper_edge_limit(name, expected):
    p, _ = _cloud(name, 0)
    assert len(find_loops(p, epsilon=0.04).loops) == expected
