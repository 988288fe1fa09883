"""Procedural families: watertight meshes of the stated genus, reproducible, with a manifest."""

import hashlib
import json

import numpy as np
import pytest
import trimesh

from topo_drake.families import FAMILIES, build_member, family_members, read_manifest, write_family


def _euler_and_closed(mesh):
    """(V - E + F, every edge shared by exactly two faces), counted here from the faces."""
    faces = np.asarray(mesh.faces)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    vertices = len(np.unique(faces))
    return vertices - len(unique) + len(faces), bool(np.all(counts == 2))


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_members_are_closed_surfaces_of_the_family_genus(family):
    for m in family_members(family, 4, seed=3):
        mesh = build_member(m)
        chi, closed = _euler_and_closed(mesh)
        assert closed and chi == 2 - 2 * m.genus == 0
        assert mesh.volume > 0 and len(mesh.split(only_watertight=False)) == 1


def test_members_depend_on_seed_and_index_only():
    five = family_members("mugs", 5, seed=7)
    two = family_members("mugs", 2, seed=7)
    assert [m.params for m in two] == [m.params for m in five[:2]]
    assert five[0].params != family_members("mugs", 1, seed=8)[0].params
    assert len({m.id for m in five}) == 5
    radii = [m.params["radius"] for m in family_members("mugs", 30, seed=0)]
    assert 0.040 <= min(radii) < 0.043 and 0.052 < max(radii) <= 0.055  # the documented range is used
    majors = [m.params["major"] for m in family_members("tori", 30, seed=0)]
    assert 0.05 <= min(majors) < 0.06 and 0.08 < max(majors) <= 0.09


def test_manifest_lists_the_written_files(tmp_path):
    path = write_family("tori", 3, 1, tmp_path / "t")
    data = read_manifest(path)
    assert data["family"] == "tori" and data["count"] == 3 and len(data["objects"]) == 3
    for e in data["objects"]:
        f = tmp_path / "t" / e["file"]
        assert hashlib.sha256(f.read_bytes()).hexdigest() == e["sha256"]
        mesh = trimesh.load(f, force="mesh")
        assert mesh.is_watertight and e["genus"] == 1 and len(mesh.faces) == e["faces"]
    assert json.loads(path.read_text())["objects"][0]["id"] == "tori-s1-0000"


def test_loops_of_a_mug_match_its_genus():
    from topo_drake.io import sample_surface
    from topo_drake.topology import find_loops

    m = family_members("mugs", 1, seed=0)[0]
    mesh = build_member(m)
    points = sample_surface(mesh, 2100, np.random.default_rng(0))
    points = points + np.random.default_rng(1).normal(0.0, 0.003, points.shape)
    result = find_loops(points, seed=0)
    assert result.betti[1] == m.genus and sum(lp.graspable for lp in result.loops) == 1


def test_cli_writes_a_family(tmp_path, capsys):
    from topo_drake.cli import main

    assert (
        main(["objects", "--family", "mugs", "--count", "2", "--seed", "4", "--out", str(tmp_path / "m")])
        == 0
    )
    out = capsys.readouterr().out
    assert "mugs-s4-0001" in out and "manifest.json" in out
    assert sorted(p.name for p in (tmp_path / "m").iterdir()) == [
        "manifest.json",
        "mugs_0000.obj",
        "mugs_0001.obj",
    ]
