"""The paper's experiments (Sec. IV) as functions, reports and ``topo-drake experiment``.

Three experiments, each a function returning an :class:`ExperimentResult` and written by
:func:`write_experiment` to ``<out>/<name>/`` (results.json, table.csv, report.md, PNGs, and
``runs/<label>.json`` with every hypothesis):

- ``scale-sweep`` (Fig. 6, 7): the cup at 40 % .. 140 % in 20 % steps, ~1000 points, no
  noise; per scale the loops, start poses generated and rejected, hypotheses and the
  distribution of the max Gauss linking (GLI).
- ``objects`` (Fig. 8, 9): chair, scissors, double torus, toy and cup at 2100 points with
  sigma = 3 mm, for every approach mode (``straight``: the paper's obstruction test;
  ``rrt``: OMPL approach paths, when ``topo_drake.approaches.APPROACHES`` has it), beside the
  paper's counts (loops 7, 2, 2, 1, 1; start poses 165, 15, 15, 38, 16).
- ``real-mug`` (Fig. 10): the YCB 025_mug scan seen from one camera position (a partial view
  of ~3200 points), scaled by 2.5 as the paper did, with the collision potential taken from
  the filtered Delaunay mesh (as the paper); and the same view at the mug's real size.

``quick=True`` runs reduced versions for CI (fewer scales/objects/points, coarse grasp
targets, a shorter controller stop window, 2 workers); the numbers are then not comparable
with the paper's.
"""

from __future__ import annotations

import logging
import re
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from topo_drake.constants import GLI_LINKED, GLI_PARTIAL, MAX_SEGMENT_LENGTH
from topo_drake.errors import NoLoopsError, ParameterError
from topo_drake.hands import get_hand

log = logging.getLogger(__name__)

EXPERIMENTS = ("scale-sweep", "objects", "real-mug")

#: The paper's numbers (Sec. IV, Fig. 6-10), quoted beside ours in every report.
PAPER = {
    "scale-sweep": {
        "scales": [0.4, 0.6, 0.8, 1.0, 1.2, 1.4],
        "points": 1000,
        "noise": 0.0,
        "loops": 1,
        "start_poses": "11 (60 %) to 15 (100 % and 140 %)",
        "rejected": "6 to 8 per scale",
        "gli": "60 % fits the hand best; 140 %: one hypothesis with GLI > 1.0; 40 %: low GLI "
        "(the fingers do not fit through the handle)",
    },
    "objects": {
        "points": 2100,
        "noise": 0.003,
        "loops": {"chair": 7, "scissors": 2, "double_torus": 2, "toy": 1, "cup": 1},
        "start_poses": {"chair": 165, "scissors": 15, "double_torus": 15, "toy": 38, "cup": 16},
        "gli": "all objects but the toy: a large share of hypotheses with GLI > 1.0",
    },
    "real-mug": {"points": 3213, "scale": 2.5, "loops": 1, "hypotheses": 13, "gli>=1.0": 9},
}

SCALES = (0.4, 0.6, 0.8, 1.0, 1.2, 1.4)
OBJECTS = ("chair", "scissors", "double_torus", "toy", "cup")
SWEEP_POINTS = 1000
OBJECT_POINTS = 2100
OBJECT_NOISE = 0.003  # m
#: Camera of the real-mug view in the mug's real-size frame (m): 40 cm in front of the
#: handle (the handle ring lies in the x-z plane on +x), at handle height, so the hole is seen
#: through and the open top is not (one loop, as in the paper's Fig. 10).
MUG_CAMERA = (0.12, -0.40, 0.04)
MUG_SCALE = 2.5
MUG_POINTS = 3200  # visible points wanted (the paper's view has 3213)
MUG_NOISE = 0.001  # m at real size, depth noise added to the visible points (scaled with the mug)

#: The reduced versions (``quick``): what each experiment keeps.
QUICK = {
    "scales": (0.6, 1.4),
    "sweep_points": 500,
    "objects": ("scissors", "cup"),
    "object_points": 500,
    "mug_points": 1200,
    "segment_length": 0.2,
    "workers": 2,
    # controller stop rule: windings judged over 100 iterations (paper: 200), at most 600
    "stop_window": 100,
    "max_iterations": 600,
}


# ----------------------------------------------------------------------------- configuration
@dataclass
class ExperimentConfig:
    """Options shared by the experiments.

    quick: the reduced CI versions (``QUICK``). seed: every random choice. workers: processes
    over segments (default: available cores; quick: 2). controller: "diffik" or "jt".
    approaches: approach modes (default: the experiment's own: objects all available modes,
    the others "straight"). segment_length: grasp-target spacing along loops (m; default
    ``constants.MAX_SEGMENT_LENGTH``, quick 0.2, i.e. the loop's own edges). epsilon, exact,
    min_diameter: loops options (min_diameter None: the hand's, except the scale sweep which
    tries every loop as the paper did). points, noise: override the paper's samples/sigma.
    figures: write PNGs. progress: tqdm bars on stderr.
    """

    quick: bool = False
    seed: int = 0
    workers: int | None = None
    controller: str = "diffik"
    hand: str = "barrett"
    approaches: tuple | None = None
    segment_length: float | None = None
    epsilon: object = "auto"
    exact: bool = False
    min_diameter: float | None = None
    points: int | None = None
    noise: float | None = None
    figures: bool = True
    progress: bool = False
    verify: object = None  # topo_drake.verify.VerifyOptions: verify every hypothesis (off: None)

    def __post_init__(self):
        if self.workers is None and self.quick:
            self.workers = QUICK["workers"]
        if self.min_diameter is not None and not (np.isfinite(self.min_diameter) and self.min_diameter >= 0):
            raise ParameterError(f"--min-diameter must be >= 0 metres, got {self.min_diameter}")
        if self.segment_length is not None and not (
            np.isfinite(self.segment_length) and self.segment_length > 0
        ):
            raise ParameterError(
                f"--segment-length must be a positive length in metres, got {self.segment_length}"
            )
        if self.approaches is not None:
            from topo_drake.approaches import APPROACHES

            self.approaches = tuple(APPROACHES.check(a) for a in self.approaches)

    @property
    def hands(self) -> tuple[str, ...]:
        """The hands to run: ``hand`` is one registry name or several, comma-separated."""
        return tuple(h.strip() for h in str(self.hand).split(",") if h.strip())

    def for_hand(self, hand: str) -> ExperimentConfig:
        """This configuration with one hand."""
        return replace(self, hand=hand)

    def segment(self) -> float:
        """Grasp-target spacing (m)."""
        if self.segment_length is not None:
            return float(self.segment_length)
        return QUICK["segment_length"] if self.quick else MAX_SEGMENT_LENGTH

    def stop_rule(self):
        """The controller's StopRule: the paper's (None, the default) or quick's shorter one."""
        if not self.quick:
            return None
        from topo_drake.control.diagram import StopRule

        return StopRule(window=QUICK["stop_window"], max_iterations=QUICK["max_iterations"])

    def to_dict(self) -> dict:
        d = asdict(self)
        d["verify"] = self.verify.to_dict() if self.verify is not None else None
        d["segment_length"] = self.segment()
        rule = self.stop_rule()
        d["stop_rule"] = asdict(rule) if rule is not None else "default (paper: 200-iteration window)"
        d["approaches"] = list(self.approaches) if self.approaches is not None else None
        return d


def available_approaches() -> tuple:
    """The approach modes of this build (``approaches.APPROACHES``)."""
    from topo_drake.approaches import APPROACHES

    paper_first = [a for a in ("straight", "rrt") if a in APPROACHES]
    return tuple(paper_first + [a for a in APPROACHES if a not in paper_first])


# ----------------------------------------------------------------------------- results
@dataclass
class RunRecord:
    """One grasp run (one object, scale and approach) of an experiment.

    Counts as in the paper's Fig. 7 / 9: start poses generated (accepted + rejected),
    rejected, hypotheses; max_gli (n,) the max Gauss linking of each hypothesis; loops: per
    loop its length (m), vertices, inner diameter (m) and graspable flag. ``result`` (the
    GraspResult), ``loops_result`` and ``points`` (N,3) stay in memory for the figures.
    """

    label: str
    object: str
    scale: float
    approach: str
    n_points: int
    epsilon: float
    betti: list
    loops: list
    start_poses: int = 0
    rejected: int = 0
    hypotheses: int = 0
    max_gli: list = field(default_factory=list)
    rejected_reasons: dict = field(default_factory=dict)
    accepted_straight: int | None = None
    seconds: float = 0.0
    note: str = ""
    verification: dict = field(default_factory=dict)
    hand: str = ""
    result: object = field(default=None, repr=False)
    loops_result: object = field(default=None, repr=False)
    points: object = field(default=None, repr=False)

    @property
    def graspable_loops(self) -> int:
        return sum(1 for lp in self.loops if lp["graspable"])

    def gli_count(self, threshold: float) -> int:
        """Hypotheses with max GLI >= threshold."""
        return int(np.sum(np.asarray(self.max_gli, dtype=float) >= threshold))

    def gli_share(self, threshold: float) -> float:
        """Share (0..1) of the hypotheses with max GLI >= threshold (0 without hypotheses)."""
        return self.gli_count(threshold) / self.hypotheses if self.hypotheses else 0.0

    def median_gli(self) -> float:
        return float(np.median(self.max_gli)) if self.max_gli else float("nan")

    def to_dict(self) -> dict:
        d = {k: v for k, v in asdict(self).items() if k not in ("result", "loops_result", "points")}
        d.update(
            {
                "graspable_loops": self.graspable_loops,
                f"gli>={GLI_PARTIAL}": self.gli_share(GLI_PARTIAL),
                f"gli>={GLI_LINKED}": self.gli_share(GLI_LINKED),
                f"n_gli>={GLI_LINKED}": self.gli_count(GLI_LINKED),
                "median_gli": self.median_gli(),
            }
        )
        return d


@dataclass
class ExperimentResult:
    """An experiment's runs, its table rows (what the command prints), the paper's numbers,
    the configuration and notes. ``figures`` lists the PNG names written beside it."""

    name: str
    title: str
    runs: list[RunRecord]
    rows: list[dict]
    paper: dict
    config: dict
    notes: list[str] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def table(self) -> str:
        """The table as plain text (markdown-compatible)."""
        from topo_drake.report import format_table

        return format_table(self.rows)

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "title": self.title,
            "config": self.config,
            "paper": self.paper,
            "rows": self.rows,
            "runs": [r.to_dict() for r in self.runs],
            "notes": self.notes,
            "figures": self.figures,
            "seconds": self.seconds,
        }


# ----------------------------------------------------------------------------- one run
def _loops_summary(loops_result) -> list[dict]:
    return [
        {
            "length": float(lp.length),
            "vertices": int(len(lp.vertices)),
            "inner_diameter": float(getattr(lp, "min_inner_diameter", float("nan"))),
            "graspable": bool(lp.graspable),
            "reason": lp.reason,
        }
        for lp in loops_result.loops
    ]


def find_cloud_loops(points, config: ExperimentConfig, min_diameter: float | None = None):
    """``topology.find_loops`` with the config's loops options: the hand-size filter is the
    config's min_diameter, else ``min_diameter``, else the hand's ``min_loop_diameter``."""
    from topo_drake.topology import find_loops

    md = config.min_diameter if config.min_diameter is not None else min_diameter
    if md is None:
        md = get_hand(config.hand).min_loop_diameter
    return find_loops(
        points, epsilon=config.epsilon, exact=config.exact, seed=config.seed, hand_min_diameter=md
    )


def grasp_run(
    label: str, name: str, scale: float, points, loops_result, mesh, approach: str, config: ExperimentConfig
) -> RunRecord:
    """Procedure 1 on one cloud with the config's grasp options, as a RunRecord.

    Args:
        points: (N,3) m. loops_result: its LoopsResult. mesh: trimesh for the collision
            potential, or None for the filtered Delaunay boundary surface (the paper's real mug).
    A cloud without a graspable loop gives a record with zero start poses and the reason in
    ``note`` (an experiment reports it rather than failing).
    """
    from topo_drake.grasp import generate_grasp_hypotheses

    rec = RunRecord(
        label=label,
        object=name,
        scale=float(scale),
        approach=approach,
        n_points=len(points),
        epsilon=float(loops_result.epsilon),
        betti=[int(b) for b in loops_result.betti],
        loops=_loops_summary(loops_result),
        loops_result=loops_result,
        points=points,
        hand=config.hand,
    )
    from topo_drake import status

    status.say(
        f"{label}: {len(points)} points, {len(loops_result.graspable_loops)} graspable loop(s), "
        f"approach {approach}"
    )
    t0 = time.perf_counter()
    try:
        result = generate_grasp_hypotheses(
            points,
            loops_result,
            mesh=mesh,
            hand=config.hand,
            approach=approach,
            controller=config.controller,
            seed=config.seed,
            workers=config.workers,
            progress=config.progress,
            max_segment_length=config.segment(),
            stop_rule=config.stop_rule(),
            verify=config.verify,
        )
    except NoLoopsError as exc:
        rec.note = str(exc)
        rec.seconds = time.perf_counter() - t0
        return rec
    s = result.summary()
    rec.result = result
    rec.start_poses, rec.rejected, rec.hypotheses = s["start_poses"], s["rejected"], s["hypotheses"]
    rec.max_gli = [float(h.max_gauss_linking) for h in result.hypotheses]
    rec.accepted_straight = s.get("accepted_straight")
    if "verified" in s:  # verification shares and GLI AUCs (topo_drake.verify.summary)
        rec.verification = {
            k: s[k]
            for k in ("verified", "caged", "held", "cage_held", "auc_caged", "auc_held", "auc_cage_held")
        }
    reasons: dict = {}
    for h in result.rejected:
        key = re.sub(r"[-+]?\d+\.\d+", "#", h.reason)
        reasons[key] = reasons.get(key, 0) + 1
    rec.rejected_reasons = reasons
    rec.seconds = time.perf_counter() - t0
    log.info(
        "%s: %d start poses, %d rejected, %d hypotheses in %.1f s",
        label,
        rec.start_poses,
        rec.rejected,
        rec.hypotheses,
        rec.seconds,
    )
    return rec


def _pct(x: float) -> str:
    return f"{100 * x:.0f} %"


def _grasp_columns(r: RunRecord) -> dict:
    return {
        "start poses": r.start_poses,
        "rejected": r.rejected,
        "hypotheses": r.hypotheses,
        f"GLI>={GLI_PARTIAL}": _pct(r.gli_share(GLI_PARTIAL)),
        f"GLI>={GLI_LINKED}": _pct(r.gli_share(GLI_LINKED)),
        "median GLI": r.median_gli(),
        **_verify_columns(r),
        "time (s)": round(r.seconds, 1),
    }


def _verify_columns(r: RunRecord) -> dict:
    """caged / held / cage-held shares and the AUC of GLI for each (empty when not verified)."""
    if not r.verification:
        return {}
    from topo_drake.verify.summary import summary_row

    row = summary_row(r.verification)
    return {k: row[k] for k in ("caged", "held", "cage-held", "AUC caged", "AUC held", "AUC cage-held")}


# ----------------------------------------------------------------------------- experiments
def scale_sweep(config: ExperimentConfig | None = None) -> ExperimentResult:
    """Paper Fig. 6 / 7: the cup at 40 %..140 % (quick: 60 % and 140 %), ~1000 points, no noise.

    Every loop is tried (hand_min_diameter 0, as the paper did); the table's "inner diam."
    column shows what the hand-size filter (3 cm) would say.
    """
    from topo_drake.io import load_points

    config = config or ExperimentConfig()
    t0 = time.perf_counter()
    scales = QUICK["scales"] if config.quick else SCALES
    n = config.points or (QUICK["sweep_points"] if config.quick else SWEEP_POINTS)
    noise = 0.0 if config.noise is None else config.noise
    approach = (config.approaches or ("straight",))[0]
    runs, rows = [], []
    hands = config.hands
    for s in scales:
        cloud = load_points("cup", points=n, noise=noise, seed=config.seed, scale=s)
        loops = find_cloud_loops(cloud.points, config, min_diameter=0.0)
        for hand in hands:
            label = f"cup_{round(100 * s):03d}" + (f"_{hand}" if len(hands) > 1 else "")
            r = grasp_run(label, "cup", s, cloud.points, loops, cloud.mesh, approach, config.for_hand(hand))
            runs.append(r)
            diam = ", ".join(f"{1000 * lp['inner_diameter']:.0f}" for lp in r.loops) or "-"
            rows.append(
                {
                    "scale": f"{100 * s:.0f} %",
                    **({"hand": hand} if len(hands) > 1 else {}),
                    "points": r.n_points,
                    "edge limit (cm)": round(100 * r.epsilon, 2),
                    "loops": len(r.loops),
                    "inner diam. (mm)": diam,
                    **_grasp_columns(r),
                }
            )
    notes = [
        f"paper: 1 loop at every scale; {PAPER['scale-sweep']['start_poses']} start poses generated, "
        f"{PAPER['scale-sweep']['rejected']} rejected; {PAPER['scale-sweep']['gli']}.",
        "every loop is tried (as the paper); the hand-size filter of `topo-drake grasp` rejects loops whose "
        "inner diameter is below "
        + ", ".join(f"{1000 * get_hand(h).min_loop_diameter:.0f} mm ({h})" for h in hands)
        + ".",
        f"approach {approach}, controller {config.controller}, grasp targets every {100 * config.segment():.1f} cm "
        "along the loop.",
    ]
    if config.quick:
        notes.append("quick mode: reduced scales, points and grasp targets; not comparable with the paper.")
    return ExperimentResult(
        "scale-sweep",
        "Cup scale sweep (paper Fig. 6 and 7)",
        runs,
        rows,
        PAPER["scale-sweep"],
        config.to_dict(),
        notes,
        seconds=time.perf_counter() - t0,
    )


def objects_experiment(config: ExperimentConfig | None = None) -> ExperimentResult:
    """Paper Fig. 8 / 9: five objects at 2100 points, sigma 3 mm, for every approach mode."""
    from topo_drake.io import load_points

    config = config or ExperimentConfig()
    t0 = time.perf_counter()
    names = QUICK["objects"] if config.quick else OBJECTS
    n = config.points or (QUICK["object_points"] if config.quick else OBJECT_POINTS)
    noise = OBJECT_NOISE if config.noise is None else config.noise
    approaches = config.approaches or available_approaches()
    runs, rows = [], []
    hands = config.hands
    for name in names:
        cloud = load_points(name, points=n, noise=noise, seed=config.seed)
        for hand in hands:
            hc = config.for_hand(hand)
            loops = find_cloud_loops(cloud.points, hc)
            for approach in approaches:
                label = f"{name}_{approach}" + (f"_{hand}" if len(hands) > 1 else "")
                r = grasp_run(label, name, 1.0, cloud.points, loops, cloud.mesh, approach, hc)
                runs.append(r)
                rows.append(
                    {
                        "object": name,
                        **({"hand": hand} if len(hands) > 1 else {}),
                        "approach": approach,
                        "loops (paper)": PAPER["objects"]["loops"][name],
                        "loops": f"{r.graspable_loops}/{len(r.loops)}",
                        "start poses (paper)": PAPER["objects"]["start_poses"][name],
                        **_grasp_columns(r),
                    }
                )
                # the straight-line test's verdict on the same starts, beside "hypotheses"
                rows[-1]["straight-line OK"] = "-" if r.accepted_straight is None else r.accepted_straight
    notes = [
        f"paper: {PAPER['objects']['gli']}; the chair loses many start poses to obstruction.",
        "loops: graspable/found; start poses: generated (accepted + rejected), as the paper counts them.",
        f"controller {config.controller}, grasp targets every {100 * config.segment():.1f} cm along each loop "
        "(the paper used the loop's own segments).",
        "approach modes: "
        + ", ".join(approaches)
        + ("" if "rrt" in approaches else " (rrt: not available in this build)"),
    ]
    if config.quick:
        notes.append(
            "quick mode: two objects, fewer points and grasp targets; not comparable with the paper."
        )
    return ExperimentResult(
        "objects",
        "Five objects (paper Fig. 8 and 9)",
        runs,
        rows,
        PAPER["objects"],
        config.to_dict(),
        notes,
        seconds=time.perf_counter() - t0,
    )


def partial_view(
    source: str, target_points: int, camera, scale: float, noise: float, seed: int, max_rounds: int = 4
):
    """A one-camera view of ``source`` with about ``target_points`` visible points.

    Samples the surface densely, keeps the points visible from ``camera`` (hidden point
    removal, ``io.load_points(view=...)``), and re-samples with a corrected count until the
    visible count is within 5 % of the target; then adds Gaussian depth noise ``noise`` (m)
    to the visible points (a camera sees the surface, then measures it with noise).

    Returns:
        (PointCloud of the noise-free view, points (M,3) with noise, samples used).
    """
    from topo_drake.io import load_points

    samples = 5 * target_points
    for _ in range(max_rounds):
        cloud = load_points(source, points=samples, noise=0.0, seed=seed, view=camera, scale=scale)
        m = len(cloud.points)
        if abs(m - target_points) <= 0.05 * target_points:
            break
        samples = int(round(samples * target_points / max(m, 1)))
    rng = np.random.default_rng(seed + 1)
    pts = cloud.points + rng.normal(0.0, noise, size=cloud.points.shape) if noise > 0 else cloud.points.copy()
    return cloud, pts, samples


def real_mug(config: ExperimentConfig | None = None) -> ExperimentResult:
    """Paper Fig. 10: the YCB mug from one camera, scaled by 2.5, and at its real size.

    Collision potential from the filtered Delaunay mesh (as the paper; mesh=None). At real
    size the handle is found but its hole is narrower than the hand; the run with the
    hand-size filter off shows what the hand then does with it.
    """
    config = config or ExperimentConfig()
    t0 = time.perf_counter()
    target = config.points or (QUICK["mug_points"] if config.quick else MUG_POINTS)
    sigma = MUG_NOISE if config.noise is None else config.noise
    approach = (config.approaches or ("straight",))[0]
    runs, rows = [], []
    cases = [("mug_x2.5", MUG_SCALE, None), ("mug_real_size", 1.0, None)]
    if not config.quick:
        cases.append(("mug_real_size_no_filter", 1.0, 0.0))
    hands = config.hands
    for (label, s, md), hand in ((c, h) for h in hands for c in cases):
        hc = config.for_hand(hand)
        label = label + (f"_{hand}" if len(hands) > 1 else "")
        camera = s * np.asarray(MUG_CAMERA)
        _, pts, samples = partial_view("ycb_mug", target, camera, s, sigma * s, config.seed)
        loops = find_cloud_loops(pts, hc, min_diameter=md)
        r = grasp_run(label, "ycb_mug", s, pts, loops, None, approach, hc)
        r.note = (r.note + f" (samples before the view: {samples})").strip()
        runs.append(r)
        rows.append(
            {
                "run": label,
                **({"hand": hand} if len(hands) > 1 else {}),
                "scale": s,
                "hand filter": "off" if md == 0.0 else "on",
                "points": r.n_points,
                "edge limit (cm)": round(100 * r.epsilon, 2),
                "loops": f"{r.graspable_loops}/{len(r.loops)}",
                "inner diam. (mm)": ", ".join(f"{1000 * lp['inner_diameter']:.0f}" for lp in r.loops) or "-",
                "start poses": r.start_poses,
                "rejected": r.rejected,
                "hypotheses": r.hypotheses,
                f"GLI>={GLI_LINKED}": r.gli_count(GLI_LINKED),
                f"GLI>={GLI_PARTIAL}": r.gli_count(GLI_PARTIAL),
                "median GLI": r.median_gli(),
                **_verify_columns(r),
                "time (s)": round(r.seconds, 1),
            }
        )
    p = PAPER["real-mug"]
    notes = [
        f"paper: {p['points']} points, scaled by {p['scale']}, {p['loops']} loop, {p['hypotheses']} grasps, "
        f"{p['gli>=1.0']} of them with GLI >= 1.0.",
        f"view: camera at {tuple(MUG_CAMERA)} m (real-size frame, scaled with the mug), hidden point removal, "
        f"depth noise sigma {1000 * sigma:.1f} mm at real size; collision potential from the filtered "
        "Delaunay mesh (the paper's choice).",
        "GLI columns here are counts of hypotheses.",
    ]
    for r in runs:
        if r.note:
            notes.append(f"{r.label}: {r.note}")
    if config.quick:
        notes.append(
            "quick mode: fewer visible points and grasp targets, no run without the hand filter; "
            "not comparable with the paper."
        )
    return ExperimentResult(
        "real-mug",
        "Real mug scan, one camera (paper Fig. 10)",
        runs,
        rows,
        PAPER["real-mug"],
        config.to_dict(),
        notes,
        seconds=time.perf_counter() - t0,
    )


RUNNERS = {"scale-sweep": scale_sweep, "objects": objects_experiment, "real-mug": real_mug}


def run_experiment(name: str, config: ExperimentConfig | None = None) -> ExperimentResult:
    """Run one experiment by name ("scale-sweep", "objects", "real-mug")."""
    if name not in RUNNERS:
        raise ParameterError(f"unknown experiment {name!r}; choose one of: {', '.join(EXPERIMENTS)}, all")
    return RUNNERS[name](config)


# ----------------------------------------------------------------------------- figures
def plot_start_counts(labels, generated, rejected, paper=None, title: str = "start poses"):
    """Bars of start poses generated and rejected per run (paper Fig. 7 top, Fig. 9 top);
    ``paper`` (same length, None entries allowed) draws the paper's generated counts as dots."""
    from topo_drake.figures import _new_figure

    fig = _new_figure((max(4.0, 0.9 * len(labels) + 2.0), 3.2))
    ax = fig.add_subplot(111)
    x = np.arange(len(labels))
    ax.bar(x - 0.2, generated, 0.4, label="generated", color="tab:blue")
    ax.bar(x + 0.2, rejected, 0.4, label="rejected", color="tab:red")
    if paper is not None and any(p is not None for p in paper):
        px = [i for i, p in enumerate(paper) if p is not None]
        ax.scatter(
            np.asarray(px) - 0.2,
            [paper[i] for i in px],
            marker="D",
            color="k",
            zorder=3,
            label="paper: generated",
        )
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("start poses")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    return fig


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)


def write_figures(exp: ExperimentResult, out_dir: Path) -> list[Path]:
    """The experiment's PNGs: per run loops, start poses and grasps; counts; GLI box plots."""
    from topo_drake import figures as fig
    from topo_drake.report import save_figure
    from topo_drake.topology import plot

    written: list[Path] = []
    seen_loops = set()
    for r in exp.runs:
        key = r.label.rsplit("_", 1)[0] if exp.name == "objects" else r.label
        if key not in seen_loops and r.loops_result is not None:
            seen_loops.add(key)
            path = out_dir / f"loops_{_slug(key)}.png"
            title = f"{key}: {len(r.loops)} loop{'' if len(r.loops) == 1 else 's'}"
            written.append(save_figure(plot.plot_loops(r.loops_result, title=title), path, dpi=110))
        if r.result is not None:
            written.append(
                save_figure(
                    fig.plot_start_poses(r.result, r.points), out_dir / f"start_poses_{_slug(r.label)}.png"
                )
            )
            written.append(
                save_figure(fig.plot_grasps(r.result, r.points), out_dir / f"grasps_{_slug(r.label)}.png")
            )
            t = GLI_LINKED if exp.name == "real-mug" else GLI_PARTIAL
            written.append(
                save_figure(
                    fig.plot_grasps(r.result, r.points, min_gli=t),
                    out_dir / f"grasps_gli{int(100 * t):03d}_{_slug(r.label)}.png",
                )
            )
    if exp.name == "objects":
        for approach in dict.fromkeys(r.approach for r in exp.runs):
            rs = [r for r in exp.runs if r.approach == approach]
            labels = [r.object if len({q.hand for q in rs}) == 1 else f"{r.object} {r.hand}" for r in rs]
            written.append(
                save_figure(
                    plot_start_counts(
                        labels,
                        [r.start_poses for r in rs],
                        [r.rejected for r in rs],
                        [PAPER["objects"]["start_poses"].get(r.object) for r in rs],
                        title=f"start poses, approach {approach} (paper Fig. 9 top)",
                    ),
                    out_dir / f"start_counts_{approach}.png",
                )
            )
            several = len({r.hand for r in rs}) > 1
            written.append(
                save_figure(
                    fig.plot_gli_boxplot(
                        {(f"{r.object} {r.hand}" if several else r.object): r.max_gli for r in rs},
                        title=f"max GLI, approach {approach} (paper Fig. 9 bottom)",
                    ),
                    out_dir / f"gli_boxplot_{approach}.png",
                )
            )
    else:
        labels = [row.get("scale") if exp.name == "scale-sweep" else row["run"] for row in exp.rows]
        labels = [f"{x} {row['hand']}" if "hand" in row else str(x) for x, row in zip(labels, exp.rows)]
        top = "paper Fig. 7 top" if exp.name == "scale-sweep" else "paper Fig. 10"
        written.append(
            save_figure(
                plot_start_counts(
                    labels,
                    [r.start_poses for r in exp.runs],
                    [r.rejected for r in exp.runs],
                    title=f"start poses ({top})",
                ),
                out_dir / "start_counts.png",
            )
        )
        bottom = "paper Fig. 7 bottom" if exp.name == "scale-sweep" else "paper Fig. 10"
        written.append(
            save_figure(
                fig.plot_gli_boxplot(
                    {lab: r.max_gli for lab, r in zip(labels, exp.runs)},
                    title=f"max GLI per hypothesis ({bottom})",
                ),
                out_dir / "gli_boxplot.png",
            )
        )
    verified = [h for r in exp.runs if r.result is not None and r.verification for h in r.result.hypotheses]
    if verified:  # how well GLI predicts the verdicts, all runs of the experiment pooled
        from topo_drake.verify.figures import plot_gli_verdicts

        written.append(
            save_figure(
                plot_gli_verdicts(verified, title=f"{exp.title}: GLI against the verdicts"),
                out_dir / "gli_verdicts.png",
            )
        )
    return written


# ----------------------------------------------------------------------------- output
def report_markdown(exp: ExperimentResult, command: str = "") -> str:
    """report.md: the table, the paper's numbers, notes and the figures."""
    lines = [f"# {exp.title}", ""]
    if command:
        lines += ["```", command, "```", ""]
    lines += [exp.table(), ""]
    lines += [f"- {n}" for n in exp.notes]
    lines += ["", f"Total time {exp.seconds:.0f} s.", ""]
    summary = [f for f in exp.figures if f.startswith(("start_counts", "gli_boxplot"))]
    for f in summary + [f for f in exp.figures if f not in summary]:
        if f.endswith(".png"):
            lines.append(f"![{f}]({f})")
    return "\n".join(lines) + "\n"


def write_experiment(
    exp: ExperimentResult, out_dir: str | Path, command: str = "", folder=None, provenance: dict | None = None
) -> list[Path]:
    """Write ``out_dir/<name>/`` (or ``folder``, a staged one): results.json, table.csv,
    report.md, figures, runs/<label>.json; every JSON file gets ``provenance`` when given."""
    from topo_drake.report import ensure_dir, write_csv, write_json

    d = ensure_dir(Path(folder) if folder is not None else Path(out_dir) / exp.name)
    runs_dir = ensure_dir(d / "runs")
    written = []
    extra = {} if provenance is None else {"provenance": provenance}
    for r in exp.runs:
        if r.result is not None:
            written.append(write_json(runs_dir / f"{_slug(r.label)}.json", {**r.result.to_dict(), **extra}))
    if exp.config.get("figures", True):
        figs = write_figures(exp, d)
        exp.figures = [p.name for p in figs]
        written += figs
    written.append(write_csv(d / "table.csv", exp.rows))
    written.append(write_json(d / "results.json", {**exp.to_dict(), **extra}))
    md = d / "report.md"
    from topo_drake.report import atomic_path

    with atomic_path(md) as tmp:
        tmp.write_text(report_markdown(exp, command))
    written.append(md)
    return written
