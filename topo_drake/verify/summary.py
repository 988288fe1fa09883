"""Shares of the verdicts and how well the Gauss linking score predicts them (ROC AUC).

A hypothesis is ``caged`` when the escape search found no escape within its budget (a start
in collision is neither caged nor escaped), ``held`` when the hold test at the grasp friction
kept the object, ``cage_held`` when the test at the cage friction did.
"""

from __future__ import annotations

import math

import numpy as np

VERDICTS = ("caged", "held", "cage_held")


def verdicts(verification: dict) -> dict:
    """{verdict: True/False/None} of one hypothesis's ``verification`` dict (None: not run)."""
    esc = verification.get("escape")
    hold = verification.get("hold")
    cage = verification.get("cage_hold")
    return {
        "caged": None if not esc else esc.get("status") == "no escape found",
        "held": None if not hold else bool(hold["held"]),
        "cage_held": None if not cage else bool(cage["held"]),
    }


def roc_auc(scores, labels) -> float:
    """Area under the ROC curve of ``scores`` (n,) for the binary ``labels`` (n,): the
    probability that a positive scores above a negative (ties count one half, the
    Mann-Whitney statistic). nan when either class is empty or a score is not finite."""
    s = np.asarray(scores, dtype=np.float64)
    y = np.asarray(labels, dtype=bool)
    if s.shape != y.shape or s.ndim != 1:
        raise ValueError("scores and labels must be 1-D arrays of the same length")
    keep = np.isfinite(s)
    s, y = s[keep], y[keep]
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    order = np.argsort(s, kind="mergesort")
    ranks = np.empty(len(s))
    sorted_s = s[order]
    i = 0
    while i < len(s):  # average ranks over ties
        j = i
        while j + 1 < len(s) and sorted_s[j + 1] == sorted_s[i]:
            j += 1
        ranks[order[i : j + 1]] = 0.5 * (i + j) + 1.0
        i = j + 1
    u = ranks[y].sum() - n_pos * (n_pos + 1) / 2.0
    return float(u / (n_pos * n_neg))


def roc_curve(scores, labels) -> tuple[np.ndarray, np.ndarray]:
    """(false positive rates (k,), true positive rates (k,)) of thresholds at every distinct
    score, from (0, 0) to (1, 1); empty arrays when either class is empty."""
    s = np.asarray(scores, dtype=np.float64)
    y = np.asarray(labels, dtype=bool)
    keep = np.isfinite(s)
    s, y = s[keep], y[keep]
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return np.zeros(0), np.zeros(0)
    thresholds = np.unique(s)[::-1]
    tpr = [0.0] + [float((y & (s >= t)).sum()) / n_pos for t in thresholds]
    fpr = [0.0] + [float((~y & (s >= t)).sum()) / n_neg for t in thresholds]
    return np.array(fpr), np.array(tpr)


def verification_summary(hypotheses) -> dict:
    """Shares caged / held / cage_held over the verified hypotheses and the ROC AUC of
    ``max_gauss_linking`` against each verdict (None where undefined).

    hypotheses: dicts (or objects with ``verification`` and ``max_gauss_linking``)."""
    rows = []
    for h in hypotheses:
        v = h.get("verification") if isinstance(h, dict) else getattr(h, "verification", None)
        g = h.get("max_gauss_linking") if isinstance(h, dict) else getattr(h, "max_gauss_linking", math.nan)
        if v:
            rows.append((float(g), verdicts(v)))
    out = {"verified": len(rows)}
    for name in VERDICTS:
        known = [(g, v[name]) for g, v in rows if v[name] is not None]
        out[name] = float(np.mean([b for _, b in known])) if known else None
        auc = roc_auc([g for g, _ in known], [b for _, b in known]) if known else float("nan")
        out[f"auc_{name}"] = None if math.isnan(auc) else auc
    return out


def summary_row(summary: dict) -> dict:
    """The printed columns: shares in per cent and the AUCs (3 digits, '-' when undefined)."""

    def pct(x):
        return "-" if x is None else f"{100 * x:.0f} %"

    def auc(x):
        return "-" if x is None else f"{x:.2f}"

    return {
        "verified": summary.get("verified", 0),
        "caged": pct(summary.get("caged")),
        "held": pct(summary.get("held")),
        "cage-held": pct(summary.get("cage_held")),
        "AUC caged": auc(summary.get("auc_caged")),
        "AUC held": auc(summary.get("auc_held")),
        "AUC cage-held": auc(summary.get("auc_cage_held")),
    }
