"""The automatic edge limit: the limit of the filtered Delaunay complex at which its loops are the
holes of the solid object, chosen from the H1 persistence of the Delaunay edge-length filtration.

Regimes. As the edge limit L of a filtered Delaunay complex of surface samples grows, it
passes through three regimes: first sampling noise (many short-lived loops in the gaps
between samples), then a *thickened surface* (a hollow shell: for a mug b1 = 2, the hole
through the handle and the handle bar's meridian, and b2 >= 1 for the enclosed interior),
then the *solid* (the interior filled: b1 = 1, the hole only), before the holes fill too.
A finger can only close around a hole of the solid, never around a meridian.

Surface classes. An H1 class that dies inside a void is a meridian of the thickened
surface: its killing triangle lies in a region of the complement that the complex
encloses, so it is set aside. Whether a region is enclosed comes from the dual graph of the
filtration (the tetrahedra plus the outside, joined by triangles): the tetrahedron X is
connected to the outside at limit L exactly when the path from X to the outside in the
maximum spanning tree of the dual graph (the dual forest of ``homology.forests``) uses only
triangles with values > L. The minimum of those values, ``outside_levels``, is computed for
every tetrahedron at once by one walk down the tree from the outside. A class with death d whose
killing triangle's tetrahedron has an outside level < d dies inside a void. A hole of the
object dies where its spanning disk lies: outside the object, connected to the outside.

The rule, from the H1 persistence pairs (birth b, death d):

0. Classes with d / b < INSTANT_RATIO (1.25) are *instantaneous* (Delaunay artefacts alive
   over a few per cent of limits) and classes that die inside a void are *surface classes*;
   both are set aside. The others (the hole candidates) define plateaus: maximal intervals
   [lo, hi) of limits with a constant number of alive candidates. The plateau with the
   most is the sampling-noise peak; only plateaus above it are considered. Inside a plateau
   the limit is the geometric middle of its longest *solid window*, where no instantaneous
   and no surface class is alive, so b1 at the limit equals the plateau's count and no
   meridian is among the loops.
1. tier "stable": the longest plateau with loops, hi / lo >= STABLE_RATIO (1.5), that has a
   solid window.
2. tier "tunnel": else the plateaus with loops and hi / lo >= MIN_PLATEAU_RATIO (1.05),
   longest first, at most MAX_TUNNEL_CHECKS: the first with a solid window whose loops all
   pass the tunnel test (planarity-weighted mean |loop-plane normal . PCA surface normal|
   over the loop's vertices <= TUNNEL_MAX_TANGENCY; sampling gaps lie in the surface,
   value near 1).
3. tier "none": else the longest loop-free plateau above the peak with a solid window
   (b1 = 0: the object has no hole at this sampling). No loops are certain only where the
   samples close into a surface: some void of the filtration must live for STABLE_RATIO
   (``void_ratio``), as the interior of a sampled solid does; else the regime is "none".

The regime of the chosen limit is "solid" when it lies in a solid window. When a stable
plateau with loops above the peak has no solid window (its candidates die while a surface
class is still alive: the holes fill before the shell becomes solid) or no plateau has a
solid window at all, there is no solid regime: the regime is "surface" (a surface class is
alive at the chosen limit) or "none", and no loops are reported, since they could be
meridians (``SOLID_ADVICE`` says what helps). Late classes, born above LATE_RATIO times the
sampling-noise peak, are bridges across holes that are filling; they are set aside too, and
the limit keeps below the plateau's end by FILL_MARGIN, where a hole's loop is still open.

Failure modes. (a) A bar thicker than the hole it bounds: the hole fills before the bar's
meridian dies, so there is no solid regime (reported as such). (b) Clouds so sparse or
noisy that sampling gaps stay open until the bars fill: the interior is then connected to
the outside through the gaps, the meridian does not die inside a void and counts as a hole
candidate (an extra loop). (c) Open scans (one camera, or a scan with missing patches)
enclose no interior: there are no meridians to set aside, and the plateau rule alone
decides; without loops they give regime "none" (no void certifies the surface). (d) Pockets
that close over a concavity (the recess under a mug's foot) enclose voids that outlive the
shell; they carry no hole, so b2 at a solid limit can stay above 0. (e) Clouds whose
sampling gaps are wider than the object's bars (1,000 points on the chair) show no stable
plateau and no void: regime "none".
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from topo_drake.topology.complex import DelaunayFiltration
from topo_drake.topology.homology import forests
from topo_drake.topology.kernels import root_path_minimum
from topo_drake.topology.persistence import h1_persistence

#: An H1 class whose death / birth is below this ratio is *instantaneous*: a Delaunay
#: artefact that lives over a few per cent of edge limits. It is ignored when plateaus are
#: formed, and the edge limit is placed where none is alive.
INSTANT_RATIO = 1.25
#: A plateau of constant b1 is *stable* when its upper end is at least this factor above
#: its lower end (log-length >= log 1.5).
STABLE_RATIO = 1.5
#: A shorter plateau with loops is a candidate only if its classes outlive every other
#: (non-instantaneous) class by at least this factor (hi / lo >= 1.05).
MIN_PLATEAU_RATIO = 1.05
#: Tunnel test: the mean of |n . nu| over a loop's vertices, n the loop's best-fit plane
#: normal and nu the local surface normal (PCA of the TUNNEL_NEIGHBOURS nearest points),
#: weighted by the planarity (l2 - l3) / l1 of that neighbourhood (eigenvalues l1 >= l2 >= l3):
#: on a thin bar (a handle) the PCA normal is undefined and gets little weight. A sampling
#: gap lies in the surface's tangent plane (value near 1); a loop around a through-hole has
#: the surface normals in its plane (value near 0).
TUNNEL_MAX_TANGENCY = 0.65
TUNNEL_NEIGHBOURS = 24
#: At most this many short plateaus are tunnel-tested (longest first).
MAX_TUNNEL_CHECKS = 2
#: A class born above this factor times the sampling-noise peak is a *late* class: a bridge
#: across a hole or a concavity that is filling (the object's holes are born with the
#: surface around them, at the sampling scale). It is set aside like an instantaneous one.
LATE_RATIO = 2.0
#: A hole's loop is well open only some way below its death: the limit stays below the
#: plateau's upper end divided by this factor when a solid window lies there.
FILL_MARGIN = 1.15
#: What helps when a cloud shows no solid regime.
SOLID_ADVICE = "try more points, --scale to enlarge the object, or a fixed --epsilon"


@dataclass
class ScaleChoice:
    """The edge limit chosen by ``auto_edge_limit`` and why (metres).

    ``plateau`` (lo, hi): the stretch of constant b1 (hole candidates) chosen; ``window``
    (lo, hi): its longest sub-interval where no instantaneous and no surface class is alive
    (``limit`` is its geometric middle); ``tier``: "stable", "tunnel" or "none" (see
    ``auto_edge_limit``); ``peak``: the edge limit with the most (sampling-noise) classes;
    ``regime``: "solid", "surface" or "none" (module docstring); ``surface_classes``: the
    number of surface classes (meridians) set aside.
    """

    limit: float
    plateau: tuple[float, float]
    b1: int
    rule: str
    peak: float
    window: tuple[float, float] = (0.0, 0.0)
    tier: str = ""
    regime: str = "solid"
    surface_classes: int = 0
    classes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64), repr=False)

    def to_dict(self) -> dict:
        return {
            "limit": self.limit,
            "plateau": list(self.plateau),
            "window": list(self.window),
            "b1": int(self.b1),
            "rule": self.rule,
            "tier": self.tier,
            "regime": self.regime,
            "surface_classes": int(self.surface_classes),
            "noise_peak": self.peak,
        }


@dataclass
class Plateaus:
    """Maximal intervals [lo, hi) of edge limits (m) over which the number of alive hole
    candidates (H1 classes neither instantaneous, late nor surface classes) is constant;
    ``peak`` indexes the one with the most. The set-aside classes' [birth, death) intervals
    are kept (``instant_*``: instantaneous and late classes) to place the limit where none is
    alive."""

    lo: np.ndarray
    hi: np.ndarray
    count: np.ndarray
    peak: int
    instant_births: np.ndarray
    instant_deaths: np.ndarray
    surface_births: np.ndarray
    surface_deaths: np.ndarray
    candidate_births: np.ndarray
    candidate_deaths: np.ndarray
    candidate_edges: np.ndarray

    @property
    def ratio(self) -> np.ndarray:
        return self.hi / self.lo

    def solid_window(self, i: int):
        """The window of plateau ``i`` for the limit, or None: its longest (in log) sub-interval
        where no surface class is alive, cut at hi / FILL_MARGIN (uncut when nothing of it
        lies below the cut)."""
        cut = self.hi[i] / FILL_MARGIN
        for top in ((cut,) if cut > self.lo[i] else ()) + (self.hi[i],):
            w = _free_window(self.lo[i], top, self.surface_births, self.surface_deaths)
            if w is not None:
                return w
        return None

    def candidates_alive(self, limit: float) -> np.ndarray:
        """Birth edge ids of the hole candidates alive at ``limit`` (m)."""
        alive = (self.candidate_births <= limit) & (self.candidate_deaths > limit)
        return self.candidate_edges[alive]

    def surface_alive(self, limit: float) -> int:
        """Number of surface classes alive at ``limit`` (m)."""
        return int(np.count_nonzero((self.surface_births <= limit) & (self.surface_deaths > limit)))


def outside_levels(filtration: DelaunayFiltration) -> np.ndarray:
    """(T + 1,) for every tetrahedron (and last, the outside: inf) the largest edge limit L
    (m) up to which it is connected to the outside through the complement of the complex:
    the tetrahedron lies in a void at limit L when its level is < L and its value > L.
    Cached on the filtration."""
    cached = getattr(filtration, "_outside_levels", None)
    if cached is not None:
        return cached
    f = filtration
    t = len(f.tetrahedra)
    e = np.flatnonzero(forests(f).dual_tree)
    v = f.triangle_tets[e, 1]
    level = root_path_minimum(t + 1, t, f.triangle_tets[e, 0], np.where(v < 0, t, v), f.triangle_value[e])
    filtration._outside_levels = level
    return level


def void_ratio(filtration: DelaunayFiltration) -> float:
    """A lower bound of the longest relative life (death / birth) of a void of the filtration:
    the largest value / outside level over the tetrahedra that lie in a void at some limit
    (1.0 if none ever does)."""
    level = outside_levels(filtration)[:-1]
    value = filtration.tetrahedron_value
    inside = level < value
    return float((value[inside] / level[inside]).max()) if inside.any() else 1.0


def surface_classes(filtration: DelaunayFiltration) -> np.ndarray:
    """(K,) bool over the H1 persistence pairs: the class dies inside a void (module docstring)."""
    pers = h1_persistence(filtration)
    if len(pers.deaths) == 0:
        return np.zeros(0, dtype=bool)
    tet = filtration.triangle_tets[pers.death_triangles, 0]
    return outside_levels(filtration)[tet] < pers.deaths


def class_plateaus(filtration: DelaunayFiltration) -> Plateaus:
    """Plateaus of the H1 persistence of ``filtration`` (see ``Plateaus``); the last ``hi``
    is the bounding-box diagonal (every class is dead there)."""
    pers = h1_persistence(filtration)
    b, d = pers.births, pers.deaths
    inst = d < INSTANT_RATIO * b
    surf = surface_classes(filtration) & ~inst
    keep = ~inst & ~surf
    diag = float(np.linalg.norm(np.ptp(filtration.points, axis=0)))
    top = max(diag, float(filtration.edge_length.max()) * 1.000001)
    lo, hi, count = _plateaus(b[keep], d[keep], filtration.edge_length.min(), top)
    late = keep & (b > LATE_RATIO * lo[int(np.argmax(count))])
    if late.any():
        keep &= ~late
        inst |= late
        lo, hi, count = _plateaus(b[keep], d[keep], filtration.edge_length.min(), top)
    return Plateaus(
        lo=lo,
        hi=hi,
        count=count,
        peak=int(np.argmax(count)),
        instant_births=b[inst],
        instant_deaths=d[inst],
        surface_births=b[surf],
        surface_deaths=d[surf],
        candidate_births=b[keep],
        candidate_deaths=d[keep],
        candidate_edges=pers.birth_edges[keep],
    )


def _plateaus(births: np.ndarray, deaths: np.ndarray, start: float, top: float):
    """(lo, hi, count) of the maximal intervals of constant alive count of the classes
    [births, deaths), from ``start`` to ``top`` (m)."""
    bk, dk = np.sort(births), np.sort(deaths)
    ev = np.unique(np.r_[bk, dk, start])
    cnt = np.searchsorted(bk, ev, side="right") - np.searchsorted(dk, ev, side="right")
    starts = np.r_[0, np.flatnonzero(np.diff(cnt) != 0) + 1]
    return ev[starts], np.r_[ev[starts[1:]], top], cnt[starts]


def _free_window(lo: float, hi: float, ib: np.ndarray, idd: np.ndarray):
    """Longest (in log) sub-interval of [lo, hi) where no class [b, d) of ``ib``, ``idd`` is alive."""
    m = (ib < hi) & (idd > lo)
    if not m.any():
        return lo, hi
    segs = sorted(zip(np.maximum(ib[m], lo).tolist(), np.minimum(idd[m], hi).tolist()))
    free, cur = [], lo
    for s, e in segs:
        if s > cur:
            free.append((cur, s))
        cur = max(cur, e)
    if cur < hi:
        free.append((cur, hi))
    if not free:
        return None
    return max(free, key=lambda w: np.log(w[1] / w[0]))


def tangency(points: np.ndarray, vertices: np.ndarray, tree=None, k: int = TUNNEL_NEIGHBOURS) -> float:
    """Planarity-weighted mean |n . nu| over the loop ``vertices`` (s,3) (see
    TUNNEL_MAX_TANGENCY); 0..1. ``tree``: a scipy cKDTree of ``points`` (N,3), built if None."""
    from scipy.spatial import cKDTree

    X = np.asarray(vertices)
    tree = tree if tree is not None else cKDTree(points)
    c = X.mean(axis=0)
    n = np.linalg.svd(X - c)[2][-1]
    _, nb = tree.query(X, k=min(k, len(points)))
    Q = points[nb] - points[nb].mean(axis=1, keepdims=True)
    lam, V = np.linalg.eigh(np.einsum("sni,snj->sij", Q, Q))
    w = (lam[:, 1] - lam[:, 0]) / np.maximum(lam[:, 2], 1e-300)
    t = np.abs(V[:, :, 0] @ n)
    return float((w * t).sum() / w.sum()) if w.sum() > 0 else float(t.mean())


def auto_edge_limit(filtration: DelaunayFiltration, evaluate=None) -> tuple[ScaleChoice, object]:
    """Choose the edge limit from the H1 persistence of the edge-length filtration (the rule,
    the regimes and the failure modes: module docstring).

    ``evaluate(limit, classes) -> (complex, annotation, loops)`` computes the loops at a limit
    that span the classes born at the edges ``classes`` (for the tunnel test; the accepted
    result is returned as the second value, else None). ``ScaleChoice.classes`` holds the
    birth edges of the hole candidates alive at the chosen limit: the loops reported are a
    shortest basis of their span, so instantaneous, late and surface classes alive there
    give no loop. A choice whose regime is not "solid" has ``b1 = 0``: no loops.
    """
    pl = class_plateaus(filtration)
    idx = np.arange(len(pl.lo))
    after = idx > pl.peak
    if not after.any():
        after = np.ones(len(idx), dtype=bool)
    r = pl.ratio
    peak = float(pl.lo[pl.peak])
    n_surface = len(pl.surface_births)

    def choice(i, window, rule, tier, regime="solid"):
        limit = float(np.sqrt(window[0] * window[1]))
        return ScaleChoice(
            limit=limit,
            plateau=(float(pl.lo[i]), float(pl.hi[i])),
            b1=int(pl.count[i]) if regime == "solid" else 0,
            rule=rule,
            peak=peak,
            window=(float(window[0]), float(window[1])),
            tier=tier,
            regime=regime,
            surface_classes=n_surface,
            classes=pl.candidates_alive(limit) if regime == "solid" else np.zeros(0, dtype=np.int64),
        )

    def ranked(mask):
        sel = np.flatnonzero(mask)
        return sel[np.argsort(-r[sel], kind="stable")].tolist()

    hollow = None  # the longest stable plateau with loops that has no solid window
    for i in ranked(after & (pl.count > 0) & (r >= STABLE_RATIO)):
        w = pl.solid_window(i)
        if w is not None:
            return choice(i, w, "longest stable b1 plateau above the sampling-noise peak", "stable"), None
        if hollow is None:
            hollow = i
    if evaluate is not None:
        from scipy.spatial import cKDTree

        tree = None
        checks = 0
        for i in ranked(after & (pl.count > 0) & (r >= MIN_PLATEAU_RATIO)):
            w = pl.solid_window(i)
            if w is None:
                continue
            if checks >= MAX_TUNNEL_CHECKS:
                break
            checks += 1
            ch = choice(i, w, "short plateau above the sampling-noise peak whose loops are tunnels", "tunnel")
            evaluated = evaluate(ch.limit, ch.classes)
            loops = evaluated[2]
            tree = tree if tree is not None else cKDTree(filtration.points)
            if len(loops) == ch.b1 and all(
                tangency(filtration.points, lp.vertices, tree) <= TUNNEL_MAX_TANGENCY for lp in loops
            ):
                return ch, evaluated
    if hollow is not None:
        w = _free_window(pl.lo[hollow], pl.hi[hollow], pl.instant_births, pl.instant_deaths)
        w = w if w is not None else (pl.lo[hollow], pl.hi[hollow])
        rule = "the stable loops above the sampling-noise peak die before the surface becomes solid"
        return choice(hollow, w, rule, "none", regime="surface"), None
    closed = void_ratio(filtration) >= STABLE_RATIO
    for i in ranked(after & (pl.count == 0)) + ranked(pl.count == 0):
        w = pl.solid_window(i)
        if w is not None:
            if closed:
                rule = "no loops above the sampling-noise peak (longest b1 = 0 plateau)"
                return choice(i, w, rule, "none"), None
            rule = "no stable loop, and the samples never close into a surface around a void"
            return choice(i, w, rule, "none", regime="none"), None
    i = int(np.argmax(r))
    rule = "no plateau of the H1 persistence is free of surface classes"
    return choice(i, (pl.lo[i], pl.hi[i]), rule, "none", regime="none"), None
