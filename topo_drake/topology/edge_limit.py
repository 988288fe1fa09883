"""Automatic edge limit: the edge limit of the filtered Delaunay complex, chosen inside the
longest stretch of stable b1 above the sampling noise, from the H1 persistence pairs (birth b, death d) of the
Delaunay edge-length filtration:

0. Classes with d / b < 1.25 are *instantaneous* (Delaunay artefacts alive over a few per
   cent of limits) and set aside. The others define plateaus: maximal intervals [lo, hi) of
   limits with a constant number of alive classes. The plateau with the most classes is the
   sampling-noise peak; only plateaus above it are candidates. Inside the chosen plateau
   the limit is the geometric middle of its longest window where no instantaneous class is
   alive, so b1 at the limit equals the plateau's count.
1. tier "stable": the longest plateau with loops and hi / lo >= 1.5.
2. tier "tunnel": else the plateaus with loops and hi / lo >= 1.05 (their classes outlive
   every other class by at least 5 %), longest first, at most 2: the first whose loops all
   pass the tunnel test (planarity-weighted mean |loop-plane normal . PCA surface normal|
   over the loop's vertices <= 0.65; sampling gaps lie in the surface, value near 1).
3. tier "none": else b1 = 0, the longest loop-free plateau above the peak.

Measured (2100 points, sigma 3 mm, random rotations, seeds 0-19): torus, double torus, cup,
scissors, chair, toy all tier "stable" with the expected count on 20/20 seeds; sphere and box
"none" (0 loops) on 20/20; ycb_mug the handle (tier "tunnel") on 19/20 (seed 10: the handle
dies within 2.5 % of the last sampling gap). The cup sweep (scales 0.4-1.4, 2100 points
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topo_drake.topology.complex import DelaunayFiltration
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
#: the surface normals in its plane (value near 0). Measured at the last short plateau
#: (2100 points, sigma 3 mm, 30 seeds): ycb_mug handle 0.05-0.61, sphere and box sampling
#: gaps 0.71-0.99.
TUNNEL_MAX_TANGENCY = 0.65
TUNNEL_NEIGHBOURS = 24
#: At most this many short plateaus are tunnel-tested (longest first).
MAX_TUNNEL_CHECKS = 2


@dataclass
class ScaleChoice:
    """The edge limit chosen by ``auto_edge_limit`` and why (metres).

    ``plateau`` (lo, hi): the stretch of constant b1 (non-instantaneous classes) chosen;
    ``window`` (lo, hi): its longest sub-interval where no instantaneous class is alive
    (``limit`` is its geometric middle); ``tier``: "stable", "tunnel" or "none" (see
    ``auto_edge_limit``); ``peak``: the edge limit with the most (sampling-noise) classes.
    """

    limit: float
    plateau: tuple[float, float]
    b1: int
    rule: str
    peak: float
    window: tuple[float, float] = (0.0, 0.0)
    tier: str = ""

    def to_dict(self) -> dict:
        return {
            "limit": self.limit,
            "plateau": list(self.plateau),
            "window": list(self.window),
            "b1": int(self.b1),
            "rule": self.rule,
            "tier": self.tier,
            "noise_peak": self.peak,
        }


@dataclass
class Plateaus:
    """Maximal intervals [lo, hi) of edge limits (m) over which the number of alive
    non-instantaneous H1 classes is constant; ``peak`` indexes the one with the most."""

    lo: np.ndarray
    hi: np.ndarray
    count: np.ndarray
    peak: int
    instant_births: np.ndarray
    instant_deaths: np.ndarray

    @property
    def ratio(self) -> np.ndarray:
        return self.hi / self.lo


def class_plateaus(filtration: DelaunayFiltration) -> Plateaus:
    """Plateaus of the H1 persistence of ``filtration`` (see ``Plateaus``); the last ``hi``
    is the bounding-box diagonal (every class is dead there)."""
    pers = h1_persistence(filtration)
    b, d = pers.births, pers.deaths
    inst = d < INSTANT_RATIO * b
    bk, dk = np.sort(b[~inst]), np.sort(d[~inst])
    ev = np.unique(np.r_[bk, dk, filtration.edge_length.min()])
    cnt = np.searchsorted(bk, ev, side="right") - np.searchsorted(dk, ev, side="right")
    starts = np.r_[0, np.flatnonzero(np.diff(cnt) != 0) + 1]
    diag = float(np.linalg.norm(np.ptp(filtration.points, axis=0)))
    lo = ev[starts]
    hi = np.r_[ev[starts[1:]], max(diag, float(filtration.edge_length.max()) * 1.000001)]
    count = cnt[starts]
    return Plateaus(
        lo=lo, hi=hi, count=count, peak=int(np.argmax(count)), instant_births=b[inst], instant_deaths=d[inst]
    )


def _free_window(lo: float, hi: float, ib: np.ndarray, idd: np.ndarray):
    """Longest (in log) sub-interval of [lo, hi) where no instantaneous class [b, d) is alive."""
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
    """Choose the edge limit from the H1 persistence of the edge-length filtration.

    Rule (see also the module docstring, with measured results):

    0. Classes with death / birth < INSTANT_RATIO (1.25) are instantaneous and set aside.
       The others give *plateaus*: maximal intervals [lo, hi) of constant alive count. The
       plateau with the most classes is the sampling-noise peak; only plateaus above it
       are candidates. Inside a plateau the limit is the geometric middle of its longest
       window free of instantaneous classes, so b1 there equals the plateau's count.
    1. ``stable``: the longest plateau with loops and hi / lo >= STABLE_RATIO (1.5).
    2. ``tunnel``: otherwise, plateaus with loops and hi / lo >= MIN_PLATEAU_RATIO (1.05),
       longest first (at most MAX_TUNNEL_CHECKS = 2): the first whose loops all pass the tunnel
       test (``tangency`` <= TUNNEL_MAX_TANGENCY). A real hole at the size of the largest
       sampling gaps (a real mug's handle at real size) outlives the last gap only briefly.
    3. ``none``: otherwise the longest plateau without loops above the peak (b1 = 0).

    ``evaluate(limit) -> (complex, annotation, loops)`` computes loops at a limit (for the
    tunnel test; the accepted result is returned as the second value, else None).
    """
    pl = class_plateaus(filtration)
    idx = np.arange(len(pl.lo))
    after = idx > pl.peak
    if not after.any():
        after = np.ones(len(idx), dtype=bool)
    r = pl.ratio
    peak = float(pl.lo[pl.peak])

    def choice(i, window, rule, tier):
        return ScaleChoice(
            limit=float(np.sqrt(window[0] * window[1])),
            plateau=(float(pl.lo[i]), float(pl.hi[i])),
            b1=int(pl.count[i]),
            rule=rule,
            peak=peak,
            window=(float(window[0]), float(window[1])),
            tier=tier,
        )

    def ranked(mask):
        sel = np.flatnonzero(mask)
        return sel[np.argsort(-r[sel], kind="stable")].tolist()

    for i in ranked(after & (pl.count > 0) & (r >= STABLE_RATIO)):
        w = _free_window(pl.lo[i], pl.hi[i], pl.instant_births, pl.instant_deaths)
        if w is not None:
            return choice(i, w, "longest stable b1 plateau above the sampling-noise peak", "stable"), None
    if evaluate is not None:
        from scipy.spatial import cKDTree

        tree = None
        checks = 0
        for i in ranked(after & (pl.count > 0) & (r >= MIN_PLATEAU_RATIO)):
            w = _free_window(pl.lo[i], pl.hi[i], pl.instant_births, pl.instant_deaths)
            if w is None:
                continue
            if checks >= MAX_TUNNEL_CHECKS:
                break
            checks += 1
            ch = choice(i, w, "short plateau above the sampling-noise peak whose loops are tunnels", "tunnel")
            evaluated = evaluate(ch.limit)
            loops = evaluated[2]
            tree = tree if tree is not None else cKDTree(filtration.points)
            if len(loops) == ch.b1 and all(
                tangency(filtration.points, lp.vertices, tree) <= TUNNEL_MAX_TANGENCY for lp in loops
            ):
                return ch, evaluated
    for i in ranked(after & (pl.count == 0)) + ranked(pl.count == 0):
        w = _free_window(pl.lo[i], pl.hi[i], pl.instant_births, pl.instant_deaths)
        if w is not None:
            return choice(
                i, w, "no loops above the sampling-noise peak (longest b1 = 0 plateau)", "none"
            ), None
    i = int(np.argmax(r))  # pragma: no cover - every filtration ends in a free b1 = 0 stretch
    return choice(i, (pl.lo[i], pl.hi[i]), "longest plateau", "none"), None
