"""The experiments' command registration, configuration errors and the real-mug partial view
(the experiments themselves run end to end in tests/test_notebooks.py)."""

import argparse

import numpy as np
import pytest

from topo_drake import cli
from topo_drake.commands.experiment import add_experiment_parser, config_from_args
from topo_drake.errors import ParameterError
from topo_drake.experiments import (
    EXPERIMENTS,
    PAPER,
    ExperimentConfig,
    run_experiment,
)
from topo_drake.experiments.real_mug import MUG_CAMERA, partial_view


def _parser():
    parser = cli.build_parser()
    if "experiment" not in parser._subparsers._group_actions[0].choices:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        add_experiment_parser(sub)
    return parser


def test_parser_registers_the_experiments():
    args = _parser().parse_args(
        [
            "experiment",
            "objects",
            "--quick",
            "--approach",
            "straight",
            "--seed",
            "3",
            "--segment-length",
            "0.05",
            "--workers",
            "1",
        ]
    )
    assert args.func.__name__ == "cmd_experiment" and args.name == "objects" and args.out == "results"
    config = config_from_args(args)
    assert config.quick and config.seed == 3 and config.approaches == ("straight",) and config.workers == 1
    assert config.segment() == 0.05 and config.stop_rule().window == 100
    default = config_from_args(_parser().parse_args(["experiment", "all"]))
    assert default.approaches is None and not default.quick and default.stop_rule() is None
    assert default.segment() == pytest.approx(0.015)


def test_bad_experiment_name_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:
        _parser().parse_args(["experiment", "fig11"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "invalid choice: 'fig11'" in err


def test_paper_numbers_are_the_papers():
    assert [PAPER["objects"]["loops"][k] for k in ("chair", "scissors", "double_torus", "toy", "cup")] == [
        7,
        2,
        2,
        1,
        1,
    ]
    assert [
        PAPER["objects"]["start_poses"][k] for k in ("chair", "scissors", "double_torus", "toy", "cup")
    ] == [165, 15, 15, 38, 16]
    assert PAPER["real-mug"]["hypotheses"] == 13 and PAPER["real-mug"]["gli>=1.0"] == 9
    assert EXPERIMENTS == ("scale-sweep", "objects", "real-mug")


def test_configuration_errors_have_one_line_messages():
    from topo_drake.grasp import APPROACHES

    with pytest.raises(
        ParameterError, match=rf"^unknown approach 'teleport'; choose one of: {', '.join(APPROACHES)}$"
    ):
        ExperimentConfig(approaches=("teleport",))
    with pytest.raises(ParameterError, match=r"^--min-diameter must be >= 0 metres, got -0.01$"):
        ExperimentConfig(min_diameter=-0.01)
    with pytest.raises(
        ParameterError, match=r"^--segment-length must be a positive length in metres, got 0.0$"
    ):
        ExperimentConfig(segment_length=0.0)
    with pytest.raises(
        ParameterError,
        match=r"^unknown experiment 'fig11'; choose one of: scale-sweep, objects, "
        r"real-mug, all$",
    ):
        run_experiment("fig11")


def test_partial_view_sees_the_camera_side_only():
    """About the asked number of points, every one on the mesh and (checked by independent ray
    casting against the mesh) not hidden behind it from the camera."""
    pytest.importorskip("open3d")
    from topo_drake.objects import get_mesh

    camera = np.asarray(MUG_CAMERA)
    cloud, pts, samples = partial_view("ycb_mug", 1200, camera, 1.0, 0.0, seed=0)
    assert abs(len(pts) - 1200) <= 60 and samples > 1200
    mesh = get_mesh("ycb_mug")
    _, dist, _ = mesh.nearest.on_surface(pts)
    assert dist.max() < 1e-9
    rays = pts - camera
    length = np.linalg.norm(rays, axis=1)
    hits, ray_idx = mesh.ray.intersects_location(
        np.repeat(camera[None], len(pts), 0), rays / length[:, None], multiple_hits=True
    )[:2]
    first = np.full(len(pts), np.inf)
    np.minimum.at(first, ray_idx, np.linalg.norm(hits - camera, axis=1))
    occluded = first < length - 2e-3  # a surface at least 2 mm before the point
    assert occluded.mean() <= 0.05, occluded.mean()
    # and the view is partial: the far side of the mug (y > 0, seen from y < 0) is mostly missing
    far_side = get_mesh("ycb_mug").vertices[:, 1] > 0.03
    assert far_side.any() and np.mean(pts[:, 1] > 0.03) < 0.05
    # the same seed gives the same view; noise is seeded
    _, again, _ = partial_view("ycb_mug", 1200, camera, 1.0, 0.001, seed=0)
    _, again2, _ = partial_view("ycb_mug", 1200, camera, 1.0, 0.001, seed=0)
    np.testing.assert_array_equal(again, again2)
    assert 0.0005 < np.std(again - pts) < 0.0015


def test_grasp_view_options_give_the_experiments_cloud():
    """``load_points(view=...)`` (``topo-drake grasp --view X,Y,Z --points S --noise N``) with
    the samples the experiment's ``partial_view`` used gives its cloud, noise included."""
    pytest.importorskip("open3d")
    from topo_drake.io import load_points

    camera = np.asarray(MUG_CAMERA)
    _, pts, samples = partial_view("ycb_mug", 600, camera, 1.0, 0.001, seed=3)
    cloud = load_points("ycb_mug", points=samples, noise=0.001, seed=3, view=camera)
    np.testing.assert_array_equal(cloud.points, pts)
    noise_free = load_points("ycb_mug", points=samples, noise=0.0, seed=3, view=camera)
    assert 0.0005 < np.std(cloud.points - noise_free.points) < 0.0015
