"""A self-contained HTML replay (Drake Meshcat recording) of one hold test."""

from __future__ import annotations

from pathlib import Path


def write_hold_replay(
    object_mesh,
    decomposition,
    hypothesis,
    path,
    *,
    scenario="barrett",
    options=None,
    friction: float | None = None,
) -> Path:
    """Run the hold test of ``hypothesis`` (dict or GraspHypothesis) with Meshcat recording
    and write the recording as one HTML file to ``path`` (atomically). The hand frame is
    Meshcat's world frame. friction: default the grasp friction of ``options.settings``."""
    from pydrake.geometry import StartMeshcat

    from topo_drake.report import atomic_path, check_writable
    from topo_drake.verify.hold import run_hold
    from topo_drake.verify.plant import build_hold_plant
    from topo_drake.verify.verifier import VerifyOptions, _field, hypothesis_seed

    path = check_writable(path, "HTML replay")
    options = options or VerifyOptions()
    meshcat = StartMeshcat()
    hold = build_hold_plant(object_mesh, decomposition.pieces, scenario, options.settings, meshcat=meshcat)
    seed = hypothesis_seed(
        options.seed, int(_field(hypothesis, "loop", 0)), int(_field(hypothesis, "segment", 0))
    )
    mu = options.settings.friction if friction is None else friction
    run_hold(hold, _field(hypothesis, "pose"), _field(hypothesis, "u"), mu, seed=seed)
    html = meshcat.StaticHtml()
    with atomic_path(path) as tmp:
        tmp.write_text(html)
    return path
