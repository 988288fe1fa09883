"""Loops of a point cloud: the filtered Delaunay complex at an edge limit (fixed or automatic),
its Betti numbers, a shortest H1 basis and the hand-size filter, with timings.

The regime of the edge limit (``topo_drake.topology.edge_limit``): "solid" when no surface
class (a meridian of the thickened surface) is alive at it, so the loops are the object's
holes; "surface" when one is; "none" when no limit of the cloud gives a solid regime. The
automatic limit reports loops only in the solid regime.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from topo_drake.errors import ParameterError
from topo_drake.topology.basis import Loop, shortest_loops
from topo_drake.topology.complex import DelaunayFiltration, FilteredComplex, check_max_edge
from topo_drake.topology.edge_limit import SOLID_ADVICE, ScaleChoice, auto_edge_limit, class_plateaus
from topo_drake.topology.frames import check_hand_min_diameter, graspable_filter
from topo_drake.topology.homology import betti_numbers, forests
from topo_drake.topology.persistence import Annotation, annotation, h1_persistence

#: The paper's fixed edge limit (m).
PAPER_EPSILON = 0.04


# ----------------------------------------------------------------------------- pipeline
@dataclass
class LoopsResult:
    """Result of ``find_loops`` (``to_dict`` gives the JSON of ``topo-drake loops --json``).

    ``regime``: "solid", "surface" or "none" (module docstring); ``betti`` the Betti numbers
    of the complex at ``epsilon`` (m).
    """

    n_points: int
    epsilon: float
    epsilon_mode: str
    betti: tuple[int, int, int]
    loops: list[Loop]
    seconds: dict
    regime: str = "solid"
    scale: ScaleChoice | None = None
    check_exact: dict | None = None
    complex: FilteredComplex | None = field(default=None, repr=False)
    filtration: DelaunayFiltration | None = field(default=None, repr=False)

    @property
    def rejected(self) -> list[Loop]:
        return [lp for lp in self.loops if not lp.graspable]

    @property
    def graspable_loops(self) -> list[Loop]:
        return [lp for lp in self.loops if lp.graspable]

    def persistence(self):
        """H1 persistence pairs (births, deaths in metres) of the edge-length filtration."""
        return h1_persistence(self.filtration)

    def to_dict(self) -> dict:
        d = {
            "points": int(self.n_points),
            "epsilon": float(self.epsilon),
            "epsilon_mode": self.epsilon_mode,
            "betti": [int(x) for x in self.betti],
            "regime": self.regime,
            "b2": int(self.betti[2]),
            "loops": [lp.to_dict() for lp in self.loops],
            "seconds": {k: float(v) for k, v in self.seconds.items()},
            "rejected": len(self.rejected),
        }
        if self.scale is not None:
            d["scale"] = self.scale.to_dict()
        if self.check_exact is not None:
            d["check_exact"] = self.check_exact
        if self.complex is not None:
            d["complex"] = self.complex.to_dict()
        return d

    def regime_note(self) -> str:
        """One line when the edge limit is not in the solid regime (else empty)."""
        if self.regime == "solid":
            return ""
        if self.epsilon_mode == "fixed":
            return (
                f"edge limit {self.epsilon * 100:.2f} cm is in the surface regime: loops may circle "
                f"bars (meridians), not holes; try --epsilon auto"
            )
        return f"no solid regime: no loops reported, since they could be meridians; {SOLID_ADVICE}"

    def summary_lines(self) -> list[str]:
        """Human-readable summary: points, edge limit, Betti numbers, one line per loop, timings."""
        lines = [f"points: {self.n_points}"]
        lim = f"edge limit: {self.epsilon * 100:.2f} cm ({self.epsilon_mode})"
        if self.scale is not None:
            lo, hi = self.scale.plateau
            lim += f", b1 plateau {lo * 100:.2f}-{hi * 100:.2f} cm"
        lines.append(lim)
        b0, b1, b2 = self.betti
        lines.append(f"betti: b0={b0} b1={b1} b2={b2}, regime: {self.regime}")
        note = self.regime_note()
        if note:
            lines.append(note)
        elif not self.loops:
            lines.append("no loops found")
        for i, lp in enumerate(self.loops):
            status = "graspable" if lp.graspable else f"not graspable: {lp.reason}"
            lines.append(f"loop {i}: length {lp.length * 100:.1f} cm, {lp.vertex_count} vertices, {status}")
        if self.check_exact is not None:
            ce = self.check_exact
            lines.append(
                f"check exact: fast basis {100 * (ce['ratio'] - 1):.2f} % longer than the exact one "
                f"({ce['fast_total']:.4f} m vs {ce['exact_total']:.4f} m)"
            )
        s = self.seconds
        lines.append("seconds: " + ", ".join(f"{k} {v:.3f}" for k, v in s.items()))
        return lines


def _parse_epsilon(epsilon):
    if isinstance(epsilon, str):
        e = epsilon.strip().lower()
        if e == "auto":
            return None
        if e == "paper":
            return PAPER_EPSILON
        try:
            epsilon = float(e)
        except ValueError:
            raise ParameterError(
                f"epsilon must be 'auto' or a positive edge limit in metres, got {epsilon!r}"
            ) from None
    return check_max_edge(epsilon)


def find_loops(
    points,
    epsilon="auto",
    exact: bool = False,
    check_exact: bool = False,
    hand_min_diameter: float = 0.0,
    seed: int = 0,
    n_roots: int = 4,
) -> LoopsResult:
    """Loops of a point cloud (N,3) metres: filtered Delaunay complex at ``epsilon`` (m, or
    "auto"), its Betti numbers, a shortest H1 basis and the graspable filter (loops with an
    inner diameter below ``hand_min_diameter`` m are not graspable; the grasp layer passes the
    hand's ``min_loop_diameter``, the default 0 marks every loop graspable).

    ``seconds`` times the algorithm alone: scipy's modules are imported before the clock starts.
    """
    import scipy.sparse.csgraph  # noqa: F401 - imported before timing (see above)
    import scipy.spatial  # noqa: F401

    t0 = time.perf_counter()
    lim = _parse_epsilon(epsilon)
    hmin = check_hand_min_diameter(hand_min_diameter)
    filt = DelaunayFiltration(points)
    t1 = time.perf_counter()
    forests(filt)
    t_homology = time.perf_counter() - t1
    t_complex = t1 - t0
    t_loops = 0.0

    t_eval = 0.0

    def evaluate(limit, classes=None):
        nonlocal t_complex, t_homology, t_loops, t_eval
        a0 = time.perf_counter()
        cx = filt.complex(limit)
        a1 = time.perf_counter()
        ann = annotation(cx)
        a2 = time.perf_counter()
        basis = shortest_loops(cx, exact=exact, n_roots=n_roots, seed=seed, ann=ann, span_edges=classes)
        loops = graspable_filter(basis, hmin)
        a3 = time.perf_counter()
        t_complex += a1 - a0
        t_homology += a2 - a1
        t_loops += a3 - a2
        t_eval += a3 - a0
        return cx, ann, loops

    scale = None
    mode = "fixed"
    evaluated = None
    if lim is None:
        mode = "auto"
        a = time.perf_counter()
        scale, evaluated = auto_edge_limit(filt, evaluate)
        t_homology += time.perf_counter() - a - t_eval
        lim = scale.limit
        regime = scale.regime
    else:
        a = time.perf_counter()
        regime = "surface" if class_plateaus(filt).surface_alive(lim) else "solid"
        t_homology += time.perf_counter() - a
    if evaluated is None and scale is not None and scale.b1 == 0:
        # no hole candidate at the chosen limit, or not in the solid regime: no loops
        a0 = time.perf_counter()
        cx = filt.complex(lim)
        t_complex += time.perf_counter() - a0
        evaluated = (cx, Annotation(b1=0, words=np.zeros((len(filt.edges), 1), dtype=np.uint64)), [])
    if evaluated is None:
        evaluated = evaluate(lim, None if scale is None else scale.classes)
    cx, ann, loops = evaluated
    betti = betti_numbers(cx)
    ce = None
    if check_exact:
        a = time.perf_counter()
        span = None if scale is None else scale.classes
        ex = loops if exact else shortest_loops(cx, exact=True, ann=ann, span_edges=span)
        ft = float(sum(lp.length for lp in loops))
        et = float(sum(lp.length for lp in ex))
        ce = {
            "fast_total": ft,
            "exact_total": et,
            "ratio": ft / et if et > 0 else 1.0,
            "exact_lengths": [float(lp.length) for lp in ex],
            "seconds": time.perf_counter() - a,
        }
    seconds = {
        "complex": t_complex,
        "homology": t_homology,
        "loops": t_loops,
        "total": time.perf_counter() - t0 - (ce["seconds"] if ce else 0.0),
    }
    return LoopsResult(
        n_points=len(filt.points),
        epsilon=float(lim),
        epsilon_mode=mode,
        betti=betti,
        loops=loops,
        seconds=seconds,
        regime=regime,
        scale=scale,
        check_exact=ce,
        complex=cx,
        filtration=filt,
    )
