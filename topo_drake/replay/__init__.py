"""Replays of grasp hypotheses: the trajectory of one hypothesis re-created on a diagram
(``trajectory``) and a self-contained HTML 3-D replay of it (``html``)."""

from topo_drake.replay.html import render_replay_html, replay_best_hypothesis, write_grasp_replay
from topo_drake.replay.trajectory import GraspTrajectory, autograsp_frames, grasp_trajectory, record_control

__all__ = [
    "GraspTrajectory",
    "autograsp_frames",
    "grasp_trajectory",
    "record_control",
    "render_replay_html",
    "replay_best_hypothesis",
    "write_grasp_replay",
]
