"""Kernel of the Gauss linking integral: exact solid angles of straight segment pairs.

For each pair of straight segments the Gauss integral is -1/(4 pi) times the signed solid
angle subtended at the origin by the parallelogram {p - q : p on segment a, q on segment b}
(Klenin and Langowski 2000), split into two triangles whose solid angles come from the
Van Oosterom-Strackee formula and are combined in a single arctangent. The kernel works on
tiles of ~3e4 segment pairs laid out so that every operand is a contiguous slice; pair
angles below pi/16 are multiplied in groups of 8 (complex products) before one arctangent.

Two segments closer than ``DEGENERATE_RTOL`` times the diagonal of the bounding box of both
curves raise :class:`topo_drake.errors.GeometryError` (the integral is undefined there).
"""

from __future__ import annotations

import numpy as np

from topo_drake.errors import GeometryError
from topo_drake.invariants.checks import DEGENERATE_RTOL, GROUP, GROUP_TAN

BLOCK = 32768  # segment pairs per tile of the linking kernel (measured: 16k-64k best)
_TILE_A = 512  # segments of curve_a per tile
SMALL_PAIRS = 4096  # segment pairs up to which the plain per-pair evaluation is used


# ------------------------------------------------------------------- Gauss linking: kernel
def normalize(*curves: np.ndarray):
    """Translate/scale all curves into a unit box (the linking integral is invariant)."""
    allp = np.concatenate([c.reshape(-1, 3) for c in curves])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    centre = 0.5 * (lo + hi)
    scale = float(np.linalg.norm(hi - lo))
    if scale == 0.0:
        raise GeometryError("curves touch or intersect (all points coincide); linking undefined")
    return [(c - centre) / scale for c in curves], scale


def block_pairs(P, Q, s, t, r0, r1, c0, c1):
    """Quantities of the segment pairs (i in [r0, r1), j in [c0, c1)), normalized coordinates.

    Returns the corner vectors A, B, C, D as (3, R, C) views, their lengths, N = A.(B x C)
    (= A.(C x D)) and the Van Oosterom-Strackee denominators D1 (triangle A, B, C) and D2
    (triangle A, C, D), each (R, C).
    """
    pb = P[r0 : r1 + 1]
    qb = Q[c0 : c1 + 1]
    R = pb.T[:, :, None] - qb.T[:, None, :]  # (3, R+1, C+1): R[k, l] = P_k - Q_l
    L2 = R[0] * R[0] + R[1] * R[1] + R[2] * R[2]
    L = np.sqrt(L2)
    ss = (s[r0:r1] ** 2).sum(axis=1)[:, None]
    tt = (t[c0:c1] ** 2).sum(axis=1)[None, :]
    V = 0.5 * (L2[:-1] + L2[1:] - ss)  # (R, C+1) R[i,l].R[i+1,l]  (A.B, D.C)
    H = 0.5 * (L2[:, :-1] + L2[:, 1:] - tt)  # (R+1, C) R[k,j].R[k,j+1]  (A.D, B.C)
    A = R[:, :-1, :-1]
    Cv = R[:, 1:, 1:]
    AC = A[0] * Cv[0] + A[1] * Cv[1] + A[2] * Cv[2]
    si, tj = s[r0:r1], t[c0:c1]
    cx = np.outer(si[:, 1], tj[:, 2]) - np.outer(si[:, 2], tj[:, 1])
    cy = np.outer(si[:, 2], tj[:, 0]) - np.outer(si[:, 0], tj[:, 2])
    cz = np.outer(si[:, 0], tj[:, 1]) - np.outer(si[:, 1], tj[:, 0])
    N = -(A[0] * cx + A[1] * cy + A[2] * cz)
    LA, LB, LC, LD = L[:-1, :-1], L[1:, :-1], L[1:, 1:], L[:-1, 1:]
    AB, DC, AD, BC = V[:, :-1], V[:, 1:], H[:-1], H[1:]
    LALC = LA * LC
    D1 = LALC * LB + AB * LC + AC * LB + BC * LA
    D2 = LALC * LD + AC * LD + AD * LC + DC * LA
    return R, L, N, D1, D2


# s x t = s[A[:3]] t[B[:3]] - s[A[3:]] t[B[3:]] (componentwise), as np.outer pairs
_ROLL_A, _ROLL_B = [1, 2, 0, 2, 0, 1], [2, 0, 1, 1, 2, 0]


def _small_rows(P, Q, s, t, valid_rows=None):
    """Row sums of :func:`block_pairs` + :func:`check_touching` over all pairs at once.

    The same IEEE operations in the same order (so bit-identical: sums over the coordinate
    axis are sequential like the explicit three-term sums, the six outer products of the
    cross product s_i x t_j come from one broadcast product) with about half the numpy
    calls; no division, so no floating-point warnings to silence. (ns,) sums of Omega / 2.
    """
    R = P.T[:, :, None] - Q.T[:, None, :]  # (3, ns+1, nt+1): R[:, k, l] = P_k - Q_l
    L2 = np.add.reduce(R * R, axis=0)
    L = np.sqrt(L2)
    ss = (s**2).sum(axis=1)[:, None]
    tt = (t**2).sum(axis=1)[None, :]
    V = 0.5 * (L2[:-1] + L2[1:] - ss)  # A.B, D.C
    H = 0.5 * (L2[:, :-1] + L2[:, 1:] - tt)  # A.D, B.C
    A = R[:, :-1, :-1]
    AC = np.add.reduce(A * R[:, 1:, 1:], axis=0)
    pr = s[:, _ROLL_A].T[:, :, None] * t[:, _ROLL_B].T[:, None, :]  # (6, ns, nt)
    N = -np.add.reduce(A * (pr[:3] - pr[3:]), axis=0)
    LA, LB, LC, LD = L[:-1, :-1], L[1:, :-1], L[1:, 1:], L[:-1, 1:]
    LALC = LA * LC
    D1 = LALC * LB + V[:, :-1] * LC + AC * LB + H[1:] * LA
    D2 = LALC * LD + AC * LD + H[:-1] * LC + V[:, 1:] * LA
    cand = np.abs(N) <= DEGENERATE_RTOL * np.outer(np.sqrt(ss[:, 0]), np.sqrt(tt[0]))
    if cand.any():
        i, j = np.nonzero(cand)
        _raise_if_touching(P, Q, i, j, valid_rows)
    return (np.arctan2(N, D1) + np.arctan2(N, D2)).sum(axis=1)


def check_touching(P, Q, s, t, r0, r1, c0, c1, N, valid_rows=None):
    """Raise GeometryError if a segment pair of the tile is within the tolerance.

    Cheap necessary test first: two segments at distance d have |N| <= d |s| |t|; only the
    pairs passing it get an exact segment-segment distance.
    """
    sn = np.sqrt((s[r0:r1] ** 2).sum(axis=1))
    tn = np.sqrt((t[c0:c1] ** 2).sum(axis=1))
    cand = np.abs(N) <= DEGENERATE_RTOL * np.outer(sn, tn)
    if cand.any():
        i, j = np.nonzero(cand)
        _raise_if_touching(P, Q, i + r0, j + c0, valid_rows)


def _segment_distance(p0, p1, q0, q1):
    """Distances (m,) between segments p0-p1 and q0-q1 ((m, 3) each); zero lengths allowed."""
    u, v, w = p1 - p0, q1 - q0, p0 - q0
    a = np.einsum("ij,ij->i", u, u)
    b = np.einsum("ij,ij->i", u, v)
    c = np.einsum("ij,ij->i", v, v)
    d = np.einsum("ij,ij->i", u, w)
    e = np.einsum("ij,ij->i", v, w)
    tiny = 1e-300
    den = a * c - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s_free = np.clip((b * e - c * d) / np.maximum(den, tiny), 0, 1)
        sc = np.where(den > 1e-14 * a * c, s_free, 0.0)  # parallel: start at s = 0
        sc = np.where(c > tiny, sc, np.clip(-d / np.maximum(a, tiny), 0, 1))  # v is a point
        sc = np.where(a > tiny, sc, 0.0)  # u is a point
        tc = np.where(c > tiny, (b * sc + e) / np.maximum(c, tiny), 0.0)
        # clamp t and recompute s for the clamped t
        lo, hi = tc < 0.0, tc > 1.0
        tc = np.clip(tc, 0.0, 1.0)
        s_re = np.where(a > tiny, np.clip((tc * b - d) / np.maximum(a, tiny), 0, 1), 0.0)
        sc = np.where(lo | hi, s_re, sc)
    diff = w + sc[:, None] * u - tc[:, None] * v
    return np.sqrt(np.einsum("ij,ij->i", diff, diff))


def blocks(n_rows: int, n_cols: int, block: int = 0):
    """(r0, r1, c0, c1) tiles of about ``block`` segment pairs (used by the gradient)."""
    block = block or BLOCK
    cb = min(n_cols, 1024)
    rb = max(1, block // cb)
    for r0 in range(0, n_rows, rb):
        for c0 in range(0, n_cols, cb):
            yield r0, min(r0 + rb, n_rows), c0, min(c0 + cb, n_cols)


class _Workspace:
    """Reusable flat float64 buffers (avoids allocating ~20 temporaries per tile)."""

    def __init__(self, size: int):
        self._size = size
        self._bufs: dict[str, np.ndarray] = {}

    def get(self, name: str, n: int, dtype=np.float64) -> np.ndarray:
        buf = self._bufs.get(name)
        if buf is None:
            buf = self._bufs[name] = np.empty(self._size, dtype=dtype)
        return buf[:n]


def linking_rows(P, Q, valid_rows=None, block: int = 0):
    """S_i = sum_j Omega_ij / 2 over the segments j of Q, for each segment i of P; (na-1,).

    P (na, 3), Q (nb, 3) are polylines in normalized coordinates (:func:`normalize`).
    Omega_ij is the signed solid angle of the parallelogram of segment pair (i, j) with
    corners A = P_i - Q_j, B = P_{i+1} - Q_j, C = P_{i+1} - Q_{j+1}, D = P_i - Q_{j+1};
    the Gauss integral of the pair is -Omega_ij / (4 pi). Omega / 2 = arg((D1 + iN)(D2 + iN))
    with N = A.(B x C) = -A.(s_i x t_j) and the Van Oosterom-Strackee denominators D1
    (triangle ABC) and D2 (triangle ACD); see :func:`block_pairs` for the plain version.
    """
    s = P[1:] - P[:-1]
    t = Q[1:] - Q[:-1]
    ns, nt = len(s), len(t)
    if ns * nt <= SMALL_PAIRS and not block:  # small problems: fewer numpy calls
        return _small_rows(P, Q, s, t, valid_rows)
    block = block or BLOCK
    wa = min(ns, _TILE_A)  # a-segments per tile
    cq = min(nt, max(GROUP, (block // (wa + 1)) // GROUP * GROUP))  # b-segments per tile
    ws = _Workspace((wa + 1) * (cq + 1) + 1)
    Pt, Qt = np.ascontiguousarray(P.T), np.ascontiguousarray(Q.T)
    s2_all = np.einsum("ij,ij->i", s, s)
    t2_all = np.einsum("ij,ij->i", t, t)
    tn_all = np.sqrt(t2_all)
    out = np.zeros(ns)
    with np.errstate(divide="ignore", invalid="ignore", under="ignore", over="ignore"):
        for r0 in range(0, ns, wa):
            r1 = min(r0 + wa, ns)
            npa = r1 - r0
            # per a-segment quantities, padded to W = npa + 1 columns (padding column last)
            c = P[r0]  # local origin of this strip: keeps N's cancellation error at eps |s||t|
            s2 = np.zeros(npa + 1)
            s2[:npa] = s2_all[r0:r1]
            sn = np.zeros(npa + 1)
            sn[:npa] = np.sqrt(s2[:npa]) * DEGENERATE_RTOL
            M6 = np.zeros((6, npa + 1))
            M6[:3, :npa] = _cross(P[r0:r1] - c, s[r0:r1]).T
            M6[3:, :npa] = -s[r0:r1].T
            strip = (s2, sn, M6, c)
            for c0 in range(0, nt, cq):
                c1 = min(c0 + cq, nt)
                out[r0:r1] += _tile_sums(
                    P, Q, Pt, Qt, t, t2_all, tn_all, strip, r0, r1, c0, c1, ws, valid_rows
                )
    return out


def _tile_sums(P, Q, Pt, Qt, t, t2_all, tn_all, strip, r0, r1, c0, c1, ws, valid_rows):
    """sum_j Omega_ij / 2 for i in [r0, r1), j in [c0, c1); (r1 - r0,).

    Layout: the corner vectors live on a flat grid G[l, k] = P_{r0+k} - Q_{c0+l} of
    (nq + 1) x W, W = np_ + 1, so that for the pair at flat index f = j W + i the corners
    are A = G[f], B = G[f + 1], C = G[f + W + 1], D = G[f + W]: every operand is a
    contiguous 1-D slice. Column i = W - 1 is padding (its pairs are ignored). Pair angles
    whose |Omega / 2| < pi/16 are multiplied in groups of 8 rows (complex product, exact
    as the group sum stays in (-pi/2, pi/2)) before one arctangent; every other pair gets
    its own arctan2.
    """
    mul, add, sub = np.multiply, np.add, np.subtract
    npa, nq = r1 - r0, c1 - c0
    W = npa + 1
    n_grid = (nq + 1) * W
    n_pair = nq * W
    qts = Q[c0 : c1 + 1]
    # corner grid, padded by one element so that C = G[f + W + 1] exists for every pair
    G = []
    for k, name in enumerate(("Gx", "Gy", "Gz")):
        g = ws.get(name, n_grid + 1)
        sub(Pt[k, None, r0 : r1 + 1], Qt[k, c0 : c1 + 1, None], out=g[:n_grid].reshape(nq + 1, W))
        g[n_grid] = g[n_grid - 1]
        G.append(g)
    Gx, Gy, Gz = G
    L2, L, T = ws.get("L2", n_grid + 1), ws.get("L", n_grid + 1), ws.get("Tg", n_grid + 1)
    mul(Gx, Gx, out=L2)
    mul(Gy, Gy, out=T)
    L2 += T
    mul(Gz, Gz, out=T)
    L2 += T
    np.sqrt(L2, out=L)
    s2, sn, M6, c = strip
    t2 = t2_all[c0:c1]
    # V[f] = G[f] . G[f+1] (A.B at f, D.C at f + W), by polarization with |s_i|^2
    V = ws.get("V", n_grid)
    add(L2[:n_grid], L2[1 : n_grid + 1], out=V)
    Vm = V.reshape(nq + 1, W)
    Vm -= s2
    V *= 0.5
    # H[f] = G[f] . G[f+W] (A.D at f, B.C at f + 1), by polarization with |t_j|^2
    H = ws.get("H", n_pair + 1)
    add(L2[:n_pair], L2[W : W + n_pair], out=H[:n_pair])
    Hm = H[:n_pair].reshape(nq, W)
    Hm -= t2[:, None]
    H *= 0.5
    H[n_pair] = 0.0
    T1, T2 = ws.get("T1", n_pair), ws.get("T2", n_pair)
    AC = ws.get("AC", n_pair)
    o = W + 1
    mul(Gx[:n_pair], Gx[o : o + n_pair], out=AC)
    mul(Gy[:n_pair], Gy[o : o + n_pair], out=T1)
    AC += T1
    mul(Gz[:n_pair], Gz[o : o + n_pair], out=T1)
    AC += T1
    # N = -A.(s_i x t_j) = -( m_i.t_j - s_i.n_j ), m_i = (P_i - c) x s_i, n_j = t_j x (Q_j - c),
    # one matrix product; c = P_{r0} keeps the cancellation error at eps |s||t| (tile extent)
    tj = t[c0:c1]
    T6 = np.empty((nq, 6))
    T6[:, :3] = tj
    T6[:, 3:] = _cross(tj, qts[:-1] - c)
    N = ws.get("N", n_pair)
    Nm = N.reshape(nq, W)
    np.matmul(T6, M6, out=Nm)
    np.negative(N, out=N)
    LA, LB, LC, LD = L[:n_pair], L[1 : 1 + n_pair], L[o : o + n_pair], L[W : W + n_pair]
    # D1 = LB (LA LC + AC) + AB LC + BC LA;  D2 = LD (LA LC + AC) + AD LC + DC LA
    K = ws.get("K", n_pair)
    mul(LA, LC, out=K)
    K += AC
    D1, D2 = ws.get("D1", n_pair), ws.get("D2", n_pair)
    mul(K, LB, out=D1)
    mul(V[:n_pair], LC, out=T1)
    D1 += T1
    mul(H[1 : n_pair + 1], LA, out=T1)
    D1 += T1
    mul(K, LD, out=D2)
    mul(H[:n_pair], LC, out=T1)
    D2 += T1
    mul(V[W : W + n_pair], LA, out=T1)
    D2 += T1
    # touching test: distance d between segments implies |N| <= d |s| |t|
    M = ws.get("M", n_pair, dtype=bool)
    np.abs(N, out=T1)
    mul(tn_all[c0:c1, None], sn[None, :], out=T2.reshape(nq, W))
    np.less_equal(T1, T2, out=M)
    M[W - 1 :: W] = False
    if M.any():
        j, i = np.divmod(np.flatnonzero(M), W)
        _raise_if_touching(P, Q, i + r0, j + c0, valid_rows)
    X, Y = ws.get("X", n_pair), ws.get("Y", n_pair)
    mul(D1, D2, out=X)
    mul(N, N, out=T1)
    X -= T1
    add(D1, D2, out=Y)
    Y *= N
    X[W - 1 :: W] = 1.0  # padding column contributes arg(1) = 0
    Y[W - 1 :: W] = 0.0
    sums = np.zeros(W)
    # pairs with |Omega/2| >= pi/16 (or X <= 0) get an exact arctan2 of their own
    np.abs(Y, out=T1)
    mul(X, GROUP_TAN, out=T2)
    np.greater_equal(T1, T2, out=M)
    if M.any():
        f = np.flatnonzero(M)
        sums += np.bincount(f % W, weights=np.arctan2(Y[f], X[f]), minlength=W)
        X[f] = 1.0
        Y[f] = 0.0
    rows_g = (nq // GROUP) * GROUP
    if rows_g < nq:
        tail = slice(rows_g * W, n_pair)
        sums += np.arctan2(Y[tail], X[tail]).reshape(-1, W).sum(axis=0)
    if rows_g:
        Xc, Yc, S1, S2 = X[: rows_g * W], Y[: rows_g * W], T1, T2
        n = rows_g * W
        while n > (rows_g // GROUP) * W:
            h = n // 2
            Xa, Xb, Ya, Yb = Xc[:h], Xc[h:n], Yc[:h], Yc[h:n]
            mul(Xa, Xb, out=S1[:h])
            mul(Ya, Yb, out=S2[:h])
            S1[:h] -= S2[:h]
            mul(Xa, Yb, out=S2[:h])
            mul(Xb, Ya, out=Ya)
            S2[:h] += Ya
            Xc, Yc, S1, S2 = S1[:h], S2[:h], Xc, Yc
            n = h
        if np.all(Xc > 0.0) and np.all(np.isfinite(Xc)):
            np.divide(Yc, Xc, out=Yc)
            sums += np.arctan(Yc, out=Yc).reshape(-1, W).sum(axis=0)
        else:  # under/overflow of a product (extreme magnitudes): exact per pair
            head = slice(0, rows_g * W)
            th = np.arctan2(N[head], D1[head]) + np.arctan2(N[head], D2[head])
            th[M[head]] = 0.0  # already added exactly above
            th[W - 1 :: W] = 0.0
            sums += th.reshape(-1, W).sum(axis=0)
    return sums[:npa]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (m, 3) arrays (cheaper than np.cross for small m)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _raise_if_touching(P, Q, i, j, valid_rows=None):
    """Exact distances of candidate segment pairs (P_i P_{i+1}, Q_j Q_{j+1}); raise if touching."""
    if valid_rows is not None:
        keep = valid_rows[i]
        i, j = i[keep], j[keep]
    d = _segment_distance(P[i], P[i + 1], Q[j], Q[j + 1])
    both = np.concatenate([P, Q])
    extent = float(np.linalg.norm(both.max(axis=0) - both.min(axis=0)))  # 1 if normalized
    if np.any(d <= DEGENERATE_RTOL * extent):
        raise GeometryError(
            "curves touch or intersect (two segments closer than "
            f"{DEGENERATE_RTOL:g} x the curves' extent); linking integral undefined"
        )
