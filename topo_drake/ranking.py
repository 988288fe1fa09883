"""Ranking of grasp hypotheses, best first.

A hypothesis's score compares, in this order:

1. the verification verdicts, when they were run (``topo_drake.verify``): caged, then held at
   the grasp friction, then held at the cage friction (a verdict not reached counts as not
   passed, so a verified cage ranks above an unverified hypothesis);
2. the Gauss linking score ``max_gauss_linking`` (higher first);
3. for a hand whose curves are scored closed (a parallel gripper: its integer linking number
   is 1 whether the bar lies deep between the fingers or at the gap across their tips), the
   largest open-curve Gauss linking ``gauss_linking_open`` (higher first: the bar inside the
   fingers and palm; see ``topo_drake.retry.DEEP_LINKING``);
4. the clearance ``min_distance`` (m) between the final hand and the object (higher first:
   a hand touching the surface before one that presses into it).

Ties keep the order given (loop, then segment, as Procedure 1 produces them). The functions
take ``GraspHypothesis`` objects or their dicts (a grasps.json's ``hypotheses``).
"""

from __future__ import annotations

import math

from topo_drake.errors import ParameterError

#: The verification verdicts in ranking order (``topo_drake.verify.summary.verdicts`` keys).
RANKED_VERDICTS = ("caged", "held", "cage_held")


def _get(h, name, default=None):
    return h.get(name, default) if isinstance(h, dict) else getattr(h, name, default)


def _finite(x) -> float:
    x = float(x) if x is not None else math.nan
    return x if math.isfinite(x) else -math.inf


def hypothesis_score(h) -> dict:
    """The score of one hypothesis: {verdict: True/False (None: not verified)} for each of
    ``RANKED_VERDICTS``, "gli" (max Gauss linking), "open_gli" (the largest open-curve Gauss
    linking of a hand whose curves are scored closed, NaN for other hands) and "clearance"
    (min hand-object distance, m)."""
    verification = _get(h, "verification") or {}
    score = dict.fromkeys(RANKED_VERDICTS)
    if verification:
        from topo_drake.verify.summary import verdicts  # a later stage than the grasp's types

        score.update({k: bool(v) for k, v in verdicts(verification).items() if k in score})
    score["gli"] = float(_get(h, "max_gauss_linking", math.nan))
    open_gli = _get(h, "gauss_linking_open") or []
    score["open_gli"] = float(max(open_gli)) if len(open_gli) else math.nan
    score["clearance"] = float(_get(h, "min_distance", math.nan))
    return score


def score_key(score: dict) -> tuple:
    """Sort key of a score, smaller is better (verdicts, then GLI, then the open-curve GLI,
    then clearance)."""
    return (
        *(-int(bool(score[k])) for k in RANKED_VERDICTS),
        -_finite(score["gli"]),
        -_finite(score["open_gli"]),
        -_finite(score["clearance"]),
    )


def rank_hypotheses(hypotheses) -> list:
    """The hypotheses best first (a new list), each given its ``rank`` (1 = best)."""
    ranked = sorted(hypotheses, key=lambda h: score_key(hypothesis_score(h)))
    for n, h in enumerate(ranked, start=1):
        if isinstance(h, dict):
            h["rank"] = n
        else:
            h.rank = n
    return ranked


def best_hypothesis(hypotheses):
    """The best of ``hypotheses`` (the first of equals), None when there is none."""
    return min(hypotheses, key=lambda h: score_key(hypothesis_score(h)), default=None)


def best_summary(h) -> dict:
    """The numbers of one hypothesis that a summary shows: loop, segment, rank, GLI, clearance
    (m) and, when verified, its verdicts."""
    score = hypothesis_score(h)
    out = {
        "loop": _get(h, "loop"),
        "segment": _get(h, "segment"),
        "rank": _get(h, "rank"),
        "max_gauss_linking": score["gli"],
        "min_distance": score["clearance"],
    }
    out.update({k: score[k] for k in RANKED_VERDICTS if score[k] is not None})
    return out


def check_top(top) -> int | None:
    """``top`` (how many of the best hypotheses to keep) as a positive whole number, or None
    for all (ParameterError otherwise)."""
    if top is None:
        return None
    if isinstance(top, bool) or not isinstance(top, int) or top < 1:
        raise ParameterError(f"top must be a positive whole number of hypotheses, got {top!r}")
    return top
